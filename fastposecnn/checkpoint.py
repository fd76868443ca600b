"""Checkpoints that describe the model that made them: config + class table + weights.

A checkpoint is a torch-saved dict: format, version, model_config (FastPoseCNN config),
class_names (the category table it was trained with, background first), state_dict, and an
optional `extra` dict (training state: epoch, metrics, optimiser...). Loading rebuilds the model
and refuses a checkpoint of another class table.
"""

import io

import torch

from nocs import categories
from nocs.atomic import atomic_write_bytes
from nocs.errors import DataError
from fastposecnn.model.fastposecnn import FastPoseCNN, model_config

FORMAT = "fastposecnn-checkpoint"
VERSION = 1


def checkpoint_dict(model, extra=None):
    """Model (+ extra) -> the checkpoint dict (tensors moved to the CPU)."""
    return {"format": FORMAT, "version": VERSION, "model_config": dict(model.config),
            "class_names": list(categories.CLASS_NAMES),
            "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
            "extra": extra or {}}


def save_checkpoint(path, model, extra=None):
    """Write `model` (a FastPoseCNN) and `extra` (picklable by torch's weights-only loader:
    dicts, lists, numbers, strings, tensors) atomically to `path`."""
    buf = io.BytesIO()
    torch.save(checkpoint_dict(model, extra), buf)
    atomic_write_bytes(path, buf.getvalue())


def read_checkpoint(path):
    """Read and check a checkpoint file -> its dict (DataError on anything wrong)."""
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise DataError(path, "checkpoint not found") from None
    except IsADirectoryError:
        raise DataError(path, "is a directory, not a checkpoint file") from None
    except Exception as err:  # torch raises many types for a corrupt or foreign file
        raise DataError(path, f"unreadable checkpoint ({type(err).__name__})") from None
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
        cfg = model_config(ckpt["model_config"])
        model = FastPoseCNN(cfg)
        model.load_state_dict(ckpt["state_dict"], strict=True)
    except (KeyError, ValueError, RuntimeError, TypeError) as err:
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise DataError(path, f"checkpoint does not rebuild its model ({msg})") from None
    return model.to(device).eval(), ckpt
