"""Per-view label pickles `<view>_label.pkl`: the keys of the NOCS follow-up convention plus ours.

Keys (N instances): class_ids (list int, 1..6), instance_ids (list int, mask values),
bboxes (N, 4) int32 [y1, x1, y2, x2] px (y2, x2 exclusive), scales (N,) float32 s = box diagonal in metres,
rotations (N, 3, 3) float32 R_obj2cam, translations (N, 3) float32 t_obj2cam in metres,
model_list (list str); this project adds sizes (N, 3) float32 NOCS-unit extents,
handle_visibility (N,) int, symmetry_axes (N, 3) float32 (object frame) and
symmetry_orders (N,) int (0 = continuous, 1 = none, n = n-fold); and writes SPD's evaluation
keys poses (N, 4, 4) float32 [[s R, t], [0 0 0 1]] and size (N, 3) float32 (SPD: twice the
largest |coordinate| of the centred model = the NOCS-unit extents, so equal to sizes here).

SPD-style labels (object-deformnet's `size` instead of `sizes`, `poses` beside or instead of
scales / rotations / translations) are normalised on load: every reader sees `sizes` and the
three pose keys. `load_view_label` is the one reader of a dataset view's label, for training and
scoring alike: where a label has no `sizes` (SPD's training labels), they are estimated from the
view's NOCS map `<view>_coord.png`.
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Iterable
from typing import Any

import numpy as np

from nocs import categories, dataset_io, pose
from nocs.atomic import atomic_write_bytes
from nocs.errors import DataError
from nocs.safe_pickle import read_pickle
from nocs.type_aliases import StrPath, Array

REQUIRED_KEYS = ("class_ids", "instance_ids", "bboxes", "scales", "rotations", "translations",
                 "model_list")
POSE_KEYS = ("scales", "rotations", "translations")

_SHAPES = {"bboxes": (4,), "scales": (), "rotations": (3, 3), "translations": (3,),
           "sizes": (3,), "handle_visibility": (), "symmetry_axes": (3,), "symmetry_orders": (),
           "size": (3,), "poses": (4, 4)}


def from_spd_keys(label: dict[str, Any], path: StrPath) -> dict[str, Any]:
    """A copy of `label` with SPD's keys mapped onto ours: `size` -> `sizes` (when absent), and
    `poses` (N, 4, 4) [[s R, t]] -> scales, rotations, translations (when all three are absent)."""
    out = dict(label)
    if "sizes" not in out and "size" in out:
        out["sizes"] = out["size"]
    if "poses" in out and not any(k in out for k in POSE_KEYS):
        poses = np.asarray(out["poses"], dtype=np.float64)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise DataError(path, f"poses has shape {poses.shape}, expected (N, 4, 4)")
        with np.errstate(invalid="ignore"):
            scales = np.cbrt(np.linalg.det(poses[:, :3, :3])) if len(poses) else np.zeros(0)
        if np.any(~np.isfinite(scales) | (scales <= 0)):
            raise DataError(path, "poses: scale (cube root of det) is zero, negative or not finite")
        out["scales"] = scales.astype(np.float32)
        out["rotations"] = (poses[:, :3, :3] / scales.reshape(-1, 1, 1)).astype(np.float32)
        out["translations"] = poses[:, :3, 3].astype(np.float32)
    return out


def validate_label(label: dict[str, Any], path: StrPath,
                   table: categories.CategoryTable = categories.NOCS) -> dict[str, Any]:
    """Check keys, lengths, shapes, finiteness and class ids; return a normalised copy.

    Missing optional keys are filled: sizes from nothing cannot be derived, so they stay absent;
    handle_visibility defaults to ones; symmetry from the category table `table` (class ids
    are its ids, 1..K).
    """
    if not isinstance(label, dict):
        raise DataError(path, f"label must be a dict, got {type(label).__name__}")
    label = from_spd_keys(label, path)
    missing = [k for k in REQUIRED_KEYS if k not in label]
    if missing:
        raise DataError(path, f"missing key(s) {', '.join(missing)}")
    out = dict(label)
    n = len(out["class_ids"])
    out["class_ids"] = [int(c) for c in out["class_ids"]]
    out["instance_ids"] = [int(i) for i in out["instance_ids"]]
    out["model_list"] = [str(m) for m in out["model_list"]]
    for cid in out["class_ids"]:
        if not 1 <= cid <= table.num_classes:
            raise DataError(path, f"unknown class id {cid} (the category table has 1..{table.num_classes})")
    out.setdefault("handle_visibility", np.ones(n, dtype=np.int64))
    if "symmetry_orders" not in out:
        out["symmetry_orders"] = np.array([table.by_id(c).symmetry_order(bool(h)) for c, h in
                                           zip(out["class_ids"], out["handle_visibility"])])
        out["symmetry_axes"] = np.tile(categories.SYMMETRY_AXIS, (n, 1)).astype(np.float32)
    for key in ("instance_ids", "model_list"):
        if len(out[key]) != n:
            raise DataError(path, f"{key} has {len(out[key])} entries, class_ids has {n}")
    for key, shape in _SHAPES.items():
        if key not in out:
            continue
        arr = np.asarray(out[key])
        if arr.shape != (n,) + shape:
            raise DataError(path, f"{key} has shape {arr.shape}, expected {(n,) + shape}")
        if not np.all(np.isfinite(arr)):
            raise DataError(path, f"{key} holds non-finite values")
        out[key] = arr
    if np.any(out["scales"] <= 0):
        raise DataError(path, "scales must be positive")
    return out


def load_label(path: StrPath, table: categories.CategoryTable = categories.NOCS) -> dict[str, Any]:
    """Read (nocs.safe_pickle: restricted, latin-1 for Python 2 files) and validate a
    `_label.pkl` of a dataset with category table `table` -> dict (see module docstring)."""
    return validate_label(read_pickle(path), path, table)


LABEL_HINT = ("per-view label pickles are needed: <view>_label.pkl beside <view>_color.png and "
              "<view>_mask.png, with class_ids, instance_ids, bboxes, scales, rotations, "
              "translations, model_list (and sizes, or a <view>_coord.png to estimate them); "
              "real CAMERA/REAL275 releases ship only _meta.txt, so make the labels first")


def sizes_from_coord(coord: Array, mask: Array, instance_ids: Iterable[int]) -> Array:
    """Estimate NOCS extents (N, 3) from a NOCS map (H, W, 3) in [0, 1] and a mask (H, W).

    nocs.pose.extents_from_nocs of each instance's pixels that hold coordinates.
    """
    out = []
    for inst in instance_ids:
        pts = coord[mask == inst]
        out.append(pose.extents_from_nocs(pts[np.any(pts > 0, axis=1)]))
    return np.array(out, dtype=np.float64).reshape(-1, 3)


def load_view_label(prefix: str, mask: Array | None = None,
                    table: categories.CategoryTable = categories.NOCS) -> dict[str, Any]:
    """The validated label `<prefix>_label.pkl` of a view of a dataset with category table
    `table` (class ids 1..K, symmetry from it), always with `sizes`.

    Where the label has none they are estimated (sizes_from_coord) from `<prefix>_coord.png` and
    the view's mask (H, W) uint8: `mask` when given, else read from `<prefix>_mask.png`. When the
    mask is at hand (given, or read for the estimate), an instance visible in it must have
    t_z > 0. DataError naming the file when any of this cannot be done.
    """
    path = prefix + "_label.pkl"
    if not os.path.lexists(path):   # anything else there (a folder, a FIFO) is named by read_pickle
        raise DataError(path, "file not found; " + LABEL_HINT)
    label = load_label(path, table)
    if "sizes" not in label:
        coord_path = prefix + "_coord.png"
        if not os.path.lexists(coord_path):
            raise DataError(path, f"no 'sizes' and no {os.path.basename(coord_path)} to estimate them")
        if mask is None:
            mask = dataset_io.read_mask(prefix + "_mask.png")
        label["sizes"] = sizes_from_coord(dataset_io.read_coord(coord_path, (mask.shape[1], mask.shape[0])),
                                          mask, label["instance_ids"])
    if mask is not None:
        visible = [i for i, inst in enumerate(label["instance_ids"]) if np.any(mask == inst)]
        if np.any(np.asarray(label["translations"])[visible, 2] <= 0):
            raise DataError(path, "an instance visible in the mask has t_z <= 0")
    return label


def encode_label(label: dict[str, Any]) -> bytes:
    """Label dict -> pickle bytes with the conventional dtypes."""
    out = dict(label)
    out["class_ids"] = [int(c) for c in label["class_ids"]]
    out["instance_ids"] = [int(i) for i in label["instance_ids"]]
    out["model_list"] = [str(m) for m in label["model_list"]]
    out["bboxes"] = np.asarray(label["bboxes"], dtype=np.int32).reshape(-1, 4)
    for key in ("scales", "rotations", "translations", "sizes", "symmetry_axes", "size", "poses"):
        if key in label:
            out[key] = np.asarray(label[key], dtype=np.float32)
    for key in ("handle_visibility", "symmetry_orders"):
        if key in label:
            out[key] = np.asarray(label[key], dtype=np.int64)
    return pickle.dumps(out, protocol=4)


def save_label(path: StrPath, label: dict[str, Any]) -> None:
    """Write a label dict atomically."""
    atomic_write_bytes(path, encode_label(label))
