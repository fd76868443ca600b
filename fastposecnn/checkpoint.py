"""Checkpoints that describe the model that made them: config + class table + weights.

A checkpoint is a torch-saved dict: format, version, model_config (FastPoseCNN config),
class_names (the category table it was trained with, background first), state_dict, and an
optional `extra` dict (training state: epoch, metrics, optimiser...). Floating weights may be
stored in half precision (`save_checkpoint(..., half=True)`, for shipping); they load as float32.
Loading rebuilds the model and refuses a checkpoint of another class table or with non-finite
weights.
"""

import io

import torch

from nocs import categories
from nocs.atomic import atomic_write_bytes
from nocs.errors import DataError
from fastposecnn.config import model_kwargs
from fastposecnn.model.fastposecnn import FastPoseCNN
from fastposecnn.torch_files import load_torch_file

FORMAT = "fastposecnn-checkpoint"
VERSION = 1


def non_finite_parameters(model):
    """Names of the parameters and buffers of `model` holding NaN or infinity."""
    return [name for name, t in model.state_dict().items()
            if t.is_floating_point() and not bool(torch.isfinite(t).all())]


def checkpoint_dict(model, extra=None, half=False):
    """Model (+ extra) -> the checkpoint dict (tensors moved to the CPU; float weights as
    float16 when half)."""
    def stored(t):
        t = t.detach().cpu()
        return t.half() if half and t.is_floating_point() else t

    return {"format": FORMAT, "version": VERSION, "model_config": dict(model.config),
            "class_names": list(categories.CLASS_NAMES),
            "state_dict": {k: stored(v) for k, v in model.state_dict().items()},
            "extra": extra or {}}


def save_checkpoint(path, model, extra=None, half=False):
    """Write `model` (a FastPoseCNN) and `extra` (picklable by torch's weights-only loader:
    dicts, lists, numbers, strings, tensors) atomically to `path`. Refuses (ValueError) a model
    with non-finite weights."""
    bad = non_finite_parameters(model)
    if bad:
        raise ValueError(f"{path}: not saved, non-finite values in {bad[0]}")
    buf = io.BytesIO()
    torch.save(checkpoint_dict(model, extra, half), buf)
    atomic_write_bytes(path, buf.getvalue())


def read_checkpoint(path):
    """Read and check a checkpoint file -> its dict (DataError on anything wrong)."""
    ckpt = load_torch_file(path, "checkpoint file", missing="checkpoint not found")
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise DataError(path, f"not a {FORMAT} file")
    if ckpt.get("version") != VERSION:
        raise DataError(path, f"checkpoint version {ckpt.get('version')}, this build reads {VERSION}")
    names = tuple(ckpt.get("class_names", ()))
    if names != tuple(categories.CLASS_NAMES):
        raise DataError(path, f"checkpoint made for classes {', '.join(map(str, names))}; "
                              f"this build has {', '.join(categories.CLASS_NAMES)}")
    return ckpt


def load_checkpoint(path, device="cpu"):
    """Rebuild the model of a checkpoint -> (FastPoseCNN in eval mode on `device`, checkpoint dict)."""
    ckpt = read_checkpoint(path)
    try:
        model = FastPoseCNN(**model_kwargs(ckpt["model_config"]))
        state = {k: v.float() if v.dtype == torch.float16 else v for k, v in ckpt["state_dict"].items()}
        model.load_state_dict(state, strict=True)
    except (KeyError, ValueError, RuntimeError, TypeError) as err:
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise DataError(path, f"checkpoint does not rebuild its model ({msg})") from None
    bad = non_finite_parameters(model)
    if bad:
        raise DataError(path, f"checkpoint holds non-finite weights ({bad[0]}): a diverged run; "
                              "use an earlier checkpoint")
    return model.to(device).eval(), ckpt
