"""Checkpoints that describe the model that made them: config + class table + weights.

A checkpoint is a torch-saved dict: format, version, model_config (FastPoseCNN config),
class_names (of the category table it was trained with, background first), `categories` (that
table's entries, nocs.categories.table_entries; absent = the NOCS six), state_dict, and an
optional `extra` dict (training state: epoch, metrics, optimiser...). Floating weights may be
stored in half precision (`save_checkpoint(..., half=True)`, for shipping); they load as float32.
Loading rebuilds the model and refuses a checkpoint whose class names, table and class count
disagree, with non-finite weights, or with a stored setting its config rule refuses
(fastposecnn.config.CHECKPOINT_RULES: the score threshold, training size, model config).
"""

from __future__ import annotations

import hashlib
import io
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from nocs import categories
from nocs.atomic import atomic_write_bytes
from nocs.errors import ConfigError, DataError
from fastposecnn.config import check_checkpoint_settings, model_kwargs
from fastposecnn.model.fastposecnn import FastPoseCNN
from fastposecnn.torch_files import load_torch_bytes, read_file_bytes
from nocs.type_aliases import StrPath

FORMAT = "fastposecnn-checkpoint"
VERSION = 1


NUMPY_FLOATS = (torch.float16, torch.float32, torch.float64)


def all_finite(t: torch.Tensor) -> bool:
    """True when the floating tensor `t` holds no NaN or infinity. CPU tensors are checked in
    numpy: over the shipped checkpoint's 464 tensors on 2 cores, 10 ms against torch's 18 ms,
    and 6 ms against 0.7 s beside a busy process (torch hands each small call to its threads)."""
    t = t.detach()
    if t.device.type == "cpu" and t.dtype in NUMPY_FLOATS:
        return bool(np.isfinite(t.numpy()).all())
    return bool(torch.isfinite(t).all())


def non_finite_parameters(model: torch.nn.Module) -> list[str]:
    """Names of the parameters and buffers of `model` holding NaN or infinity."""
    return [name for name, t in model.state_dict().items()
            if t.is_floating_point() and not all_finite(t)]


def checkpoint_dict(model: FastPoseCNN, extra: dict[str, Any] | None = None, half: bool = False,
                    table: categories.CategoryTable = categories.NOCS) -> dict[str, Any]:
    """Model (+ extra) of category table `table` -> the checkpoint dict (tensors moved to the
    CPU; float weights as float16 when half)."""
    def stored(t: torch.Tensor) -> torch.Tensor:
        t = t.detach().cpu()
        return t.half() if half and t.is_floating_point() else t

    entries = categories.table_entries(table)
    carried = {} if entries is None else {"categories": entries}
    return {"format": FORMAT, "version": VERSION, "model_config": dict(model.config),
            "class_names": list(table.class_names), **carried,
            "state_dict": {k: stored(v) for k, v in model.state_dict().items()},
            "extra": extra or {}}


def checkpoint_bytes(path: StrPath, model: FastPoseCNN, extra: dict[str, Any] | None = None, half: bool = False,
                     table: categories.CategoryTable = categories.NOCS) -> bytes:
    """The bytes of the checkpoint file `path` of `model` (a FastPoseCNN) and `extra` (picklable
    by torch's weights-only loader: dicts, lists, numbers, strings, tensors), with its category
    table. Refuses (ValueError) a model with non-finite weights or of another class count."""
    bad = non_finite_parameters(model)
    if bad:
        raise ValueError(f"{path}: not saved, non-finite values in {bad[0]}")
    if model.num_classes != table.num_classes + 1:
        raise ValueError(f"{path}: not saved, a model of {model.num_classes - 1} classes with a "
                         f"table of {table.num_classes}")
    buf = io.BytesIO()
    torch.save(checkpoint_dict(model, extra, half, table), buf)
    return buf.getvalue()


def save_checkpoint(path: StrPath, model: FastPoseCNN, extra: dict[str, Any] | None = None, half: bool = False,
                    table: categories.CategoryTable = categories.NOCS) -> None:
    """Write the checkpoint of checkpoint_bytes atomically to `path`."""
    atomic_write_bytes(path, checkpoint_bytes(path, model, extra, half, table))


def read_checkpoint(path: StrPath, data: bytes | None = None) -> dict[str, Any]:
    """Read and check a checkpoint file -> its dict (DataError on anything wrong). data: the
    file's bytes when the caller has read them already."""
    if data is None:
        data = read_file_bytes(path, "checkpoint file", missing="checkpoint not found")
    ckpt = load_torch_bytes(data, path, "checkpoint file")
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise DataError(path, f"not a {FORMAT} file")
    if ckpt.get("version") != VERSION:
        raise DataError(path, f"checkpoint version {ckpt.get('version')}, this build reads {VERSION}")
    table = checkpoint_table(ckpt, path)
    names = tuple(ckpt.get("class_names", ()))
    if names != table.class_names:
        raise DataError(path, f"checkpoint made for classes {', '.join(map(str, names))}; "
                              f"its category table has {', '.join(table.class_names)}")
    check_checkpoint_settings(ckpt, path)
    return ckpt


def checkpoint_table(ckpt: Mapping[str, Any], path: StrPath = "<checkpoint>") -> categories.CategoryTable:
    """The category table of a checkpoint dict (its `categories`; absent: the NOCS six)."""
    try:
        return categories.carried_table(ckpt.get("categories"), path)
    except ConfigError as err:
        raise DataError(path, f"bad category table ({err})") from None


def checkpoint_provenance(ckpt: Mapping[str, Any], path: StrPath, data: bytes) -> dict[str, Any]:
    """What a run made with the checkpoint `ckpt` (file `path`, bytes `data`) records of it ->
    {"path", "sha256", "training_data": [{"path", "kind"}] as fpc-train recorded them (None for a
    checkpoint made before it did), "train_paths": its recipe's data.train (None if absent)}."""
    extra = ckpt.get("extra") or {}
    train = ((extra.get("train_config") or {}).get("data") or {}).get("train")
    return {"path": os.path.abspath(path), "sha256": hashlib.sha256(data).hexdigest(),
            "training_data": extra.get("training_data"), "train_paths": train}


def load_checkpoint(path: StrPath, device: torch.device | str = "cpu",
                    data: bytes | None = None) -> tuple[FastPoseCNN, dict[str, Any]]:
    """Rebuild the model of a checkpoint -> (FastPoseCNN in eval mode on `device`, checkpoint dict).
    data: the file's bytes when the caller has read them already."""
    ckpt = read_checkpoint(path, data)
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


def init_from_checkpoint(model: FastPoseCNN, path: StrPath) -> dict[str, Any]:
    """Start `model` from the weights of the checkpoint at `path`, which must have been made with
    the same model config, except that `model` may add the NOCS head (model.nocs_head) to a
    checkpoint without one (that decoder and head keep their fresh start) -> {"file": base name,
    "sha256": hex, "step", "backbone_start" (the checkpoint's own record of its encoder's start,
    or None), "training_data" (its record, or None), "added_heads": the decoders it lacked}."""
    data = read_file_bytes(path, "checkpoint file", missing="checkpoint not found")
    source, ckpt = load_checkpoint(path, data=data)
    mine, theirs = model.config, model_kwargs(ckpt["model_config"])
    added = ["nocs"] if mine["nocs_head"] and not theirs["nocs_head"] else []
    differ = sorted(k for k in mine if mine[k] != theirs.get(k) and not (k == "nocs_head" and added))
    if differ:
        key = differ[0]
        raise DataError(path, f"made with another model config (model.{key}: {theirs.get(key)!r} "
                              f"there, {mine[key]!r} here)")
    missing, unexpected = model.load_state_dict(source.state_dict(), strict=not added)
    assert not unexpected and all(k.split(".")[1] in added for k in missing), (missing, unexpected)
    sha = hashlib.sha256(data).hexdigest()
    extra = ckpt.get("extra") or {}
    return {"file": os.path.basename(path), "sha256": sha, "step": extra.get("step"),
            "backbone_start": extra.get("backbone_start"), "training_data": extra.get("training_data"),
            "added_heads": added}
