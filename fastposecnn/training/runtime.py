"""Where a training run executes: torchrun's process group, the device, autocast."""

from __future__ import annotations

import contextlib
import os
from typing import Any

import torch
import torch.distributed as dist

from nocs.errors import ConfigError
from fastposecnn.device import device_line, resolve_device


def distributed_context() -> tuple[int, int, int]:
    """(rank, world, local_rank) from torchrun's environment; initialises the process group."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1, 0
    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), world, int(os.environ.get("LOCAL_RANK", "0"))


def end_distributed(world: int) -> None:
    if world > 1 and dist.is_initialized():
        dist.destroy_process_group()


def select_device(name: str, local_rank: int = 0, world: int = 1, announce: bool = False) -> torch.device:
    """The device of a run's `device` key (fastposecnn.device.resolve_device; ConfigError when
    it is not served here); announce: print the line saying which device it is."""
    try:
        device = resolve_device(name, local_rank, world)
    except ValueError as err:
        raise ConfigError(f"device = {name!r}: {err}") from None
    if announce:
        print(f"fpc-train: {device_line(name, device)}", flush=True)
    return device


def autocast(device: torch.device, amp: str) -> contextlib.AbstractContextManager[Any]:
    """Autocast to bf16/fp16 on CUDA (amp 'bf16' | 'fp16'); a no-op on the CPU or with 'none'."""
    if device.type != "cuda" or amp == "none":
        return contextlib.nullcontext()
    return torch.autocast("cuda", dtype=torch.bfloat16 if amp == "bf16" else torch.float16)
