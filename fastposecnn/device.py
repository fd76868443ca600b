"""Where fpc-train and fpc-infer run: a device name of fastposecnn.config.device_name (auto | cpu |
cuda | cuda:N, from --device or the `device` key) -> the torch.device, refused when it is not
served here, and the one line that says what `auto` chose."""

from __future__ import annotations

import torch

from fastposecnn.config import device_name


def resolve_device(name: str, local_rank: int = 0, world: int = 1) -> torch.device:
    """-> torch.device of a device name; ValueError (its problem, one line) when the name is bad
    or its device absent. auto: cuda where torch sees one, else cpu; cuda: cuda:local_rank (each
    torchrun rank its own GPU; made current); cuda:N: that GPU (one process only)."""
    name = device_name(name)
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cpu":
        return torch.device("cpu")
    if not torch.cuda.is_available():
        raise ValueError(f"{name}: torch sees no CUDA device here (use cpu)")
    dev = torch.device(name) if ":" in name else torch.device("cuda", local_rank)
    if ":" in name and world > 1:
        raise ValueError(f"{name}: names one GPU for {world} processes (under torchrun give cuda: "
                         "each rank takes cuda:LOCAL_RANK)")
    if dev.index >= torch.cuda.device_count():
        raise ValueError(f"{name}: only {torch.cuda.device_count()} CUDA device(s) here")
    torch.cuda.set_device(dev)
    return dev


def device_line(name: str, device: torch.device | str) -> str:
    """The line stating the device a run uses, e.g. 'device cpu (auto; CUDA available: no)'."""
    how = "auto; " if name == "auto" else ""
    return f"device {device} ({how}CUDA available: {'yes' if torch.cuda.is_available() else 'no'})"
