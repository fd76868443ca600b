"""Dense per-pixel training targets of FastPoseCNN, built from an instance mask and a label.

Per pixel of instance i (class k in 1..K): the class, the instance's unit quaternion of
R_obj2cam (w, x, y, z), the unit vector to its projected centre, log t_z and its metric size
(the fields of fastposecnn.model.outputs, without the per-class blocks); with a NOCS map, the
pixel's NOCS coordinates (the "nocs" field's target).
Pixels of distractors, of unlabelled ids and of the background are class 0 with zero targets.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nocs import pose
from nocs.dataset_io import BACKGROUND_MASK_VALUE
from nocs.type_aliases import Array


def instance_list(mask: Array, label: dict[str, Any], K: Array) -> dict[str, Array]:
    """Instances of `label` that have pixels in `mask` (H, W) uint8 -> dict of (N, ...) arrays.

    class_ids (N,) int64, masks (N, H, W) bool, rotations (N, 3, 3) R_obj2cam, translations_m
    (N, 3), diagonals_m (N,) the label's `scales` (box diagonal), extents (N, 3) the label's
    `sizes` (NOCS units, norm 1), centroids_px (N, 2) (u, v) projections of t,
    handle_visibility (N,), symmetry_orders (N,), bboxes (N, 4) [y1 x1 y2 x2]
    (nocs.pose.bbox_from_mask).
    """
    keep = [i for i, inst in enumerate(label["instance_ids"])
            if inst != BACKGROUND_MASK_VALUE and np.any(mask == inst)]
    ids = np.asarray(label["instance_ids"], dtype=np.int64)[keep]
    masks = mask[None, :, :] == ids[:, None, None].astype(mask.dtype)
    t = np.asarray(label["translations"], dtype=np.float64)[keep].reshape(-1, 3)
    centroids = pose.project(K, t) if len(keep) else np.zeros((0, 2))
    return {
        "class_ids": np.asarray(label["class_ids"], dtype=np.int64)[keep],
        "masks": masks,
        "rotations": np.asarray(label["rotations"], dtype=np.float64)[keep].reshape(-1, 3, 3),
        "translations_m": t,
        "diagonals_m": np.asarray(label["scales"], dtype=np.float64)[keep],
        "extents": np.asarray(label["sizes"], dtype=np.float64)[keep].reshape(-1, 3),
        "centroids_px": centroids,
        "handle_visibility": np.asarray(label["handle_visibility"], dtype=np.int64)[keep],
        "symmetry_orders": np.asarray(label["symmetry_orders"], dtype=np.int64)[keep],
        "bboxes": np.array([pose.bbox_from_mask(m) for m in masks], dtype=np.int64).reshape(-1, 4),
    }


def build_targets(mask: Array, label: dict[str, Any], K: Array, coord: Array | None = None) -> dict[str, Any]:
    """(H, W) uint8 instance ids (255 = background), validated label dict, (3, 3) K, optional
    (H, W, 3) NOCS map in [0, 1] (nocs.dataset_io.read_coord) -> dict.

    class_map (H, W) int64 0..K; instance_map (H, W) int64 (0 = none, i + 1 = instance i of
    "instances"); quaternion (4, H, W); xy (2, H, W) unit vectors (du, dv) to the projected
    centre (zero at that pixel and off-object); log_z (1, H, W) log t_z [log m]; sizes_m
    (3, H, W) diagonal * extents [m]; nocs (3, H, W) float32, only with `coord`: its values at
    the instances' pixels, 0 elsewhere; instances: see `instance_list`.
    """
    mask = np.asarray(mask)
    h, w = mask.shape
    inst = instance_list(mask, label, K)
    class_map = np.zeros((h, w), np.int64)
    instance_map = np.zeros((h, w), np.int64)
    quaternion = np.zeros((4, h, w), np.float32)
    xy = np.zeros((2, h, w), np.float32)
    log_z = np.zeros((1, h, w), np.float32)
    sizes_m = np.zeros((3, h, w), np.float32)
    quats: Array | list = pose.quaternion_from_matrix(inst["rotations"]) if len(inst["class_ids"]) else []
    for i, m in enumerate(inst["masks"]):
        vs, us = np.nonzero(m)
        class_map[vs, us] = inst["class_ids"][i]
        instance_map[vs, us] = i + 1
        quaternion[:, vs, us] = quats[i][:, None]
        d = inst["centroids_px"][i][:, None] - np.stack([us, vs]).astype(np.float64)
        norm = np.linalg.norm(d, axis=0)
        xy[:, vs, us] = np.where(norm > 1e-9, d / np.maximum(norm, 1e-9), 0.0)
        log_z[0, vs, us] = np.log(inst["translations_m"][i, 2])
        sizes_m[:, vs, us] = (inst["diagonals_m"][i] * inst["extents"][i])[:, None]
    out = {"class_map": class_map, "instance_map": instance_map, "quaternion": quaternion,
           "xy": xy, "log_z": log_z, "sizes_m": sizes_m, "instances": inst}
    if coord is not None:
        out["nocs"] = np.where(instance_map[None] > 0, np.moveaxis(coord, -1, 0), 0).astype(np.float32)
    return out
