"""3D IoU of posed boxes, as in NOCS evaluation, vectorised over pairs.

A box of NOCS-unit extents `scales` (3,) is centred at the origin and mapped to the camera frame by
RT = [[sR, t], [0 0 0 1]]; the IoU is that of the axis-aligned camera-frame boxes around the two
sets of 8 corners.

Two variants:
- "reference" (default): the NOCS code takes min and max of its [3 x 8] corner array over axis 0,
  i.e. over the x, y, z of each corner, which gives 8 "extents" per box instead of 3; the "volume"
  is the product of those 8 numbers, and corners are paired by their index. The corner order
  therefore matters and is the reference's (`CORNER_SIGNS`). Kept for comparability with
  published NOCS numbers.
- "per-axis": the corrected IoU, min and max over the corners for each of x, y, z.

Symmetric instances (bottle, bowl, can; mug with the handle hidden) take the best IoU over the
prediction right-multiplied by rotations about the object's y axis by 2 pi i / 20, i = 0..19.
"""

from __future__ import annotations

from typing import Any
import numpy as np
from nocs.type_aliases import Array

VARIANTS = ("reference", "per-axis")
_CHUNK_PAIRS = 8192
N_SYMMETRY_ROTATIONS = 20

# The reference's corner order (+y face first; x, then z): it matters for the "reference" variant.
CORNER_SIGNS = np.array([[sx, sy, sz] for sy in (1, -1) for sx in (1, -1) for sz in (1, -1)],
                        dtype=np.float64)


def symmetry_rotations(n: int = N_SYMMETRY_ROTATIONS) -> Array:
    """(n, 3, 3) rotations about +y by 2 pi i / n, i = 0..n-1 (angles computed as the reference)."""
    angles = np.array([2 * np.pi * i / float(n) for i in range(n)])
    c, s = np.cos(angles), np.sin(angles)
    R = np.zeros((n, 3, 3))
    R[:, 0, 0], R[:, 0, 2], R[:, 1, 1], R[:, 2, 0], R[:, 2, 2] = c, s, 1.0, -s, c
    return R


def box_corners_camera(RTs: Array, scales: Array) -> Array:
    """(..., 4, 4) RTs and (..., 3) extents -> (..., 3, 8) camera-frame corners (reference order)."""
    RTs = np.asarray(RTs, dtype=np.float64)
    local = 0.5 * CORNER_SIGNS[None] * np.asarray(scales, dtype=np.float64)[..., None, :]  # (..., 8, 3)
    return np.einsum("...ij,...kj->...ik", RTs[..., :3, :3], local) + RTs[..., :3, 3:4]


def box_bounds(corners: Array, variant: Any = "reference") -> tuple[Array, Array]:
    """(..., 3, 8) corners -> (lo, hi): (..., 8) each for "reference", (..., 3) for "per-axis"."""
    if variant == "reference":
        return corners.min(axis=-2), corners.max(axis=-2)
    if variant == "per-axis":
        return corners.min(axis=-1), corners.max(axis=-1)
    raise ValueError(f"unknown 3D IoU variant {variant!r} (known: {', '.join(VARIANTS)})")


def iou_from_bounds(lo1: Array, hi1: Array, lo2: Array, hi2: Array) -> Array:
    """IoU of boxes given as bounds (..., D) (D = 3, or 8 for the reference quirk) -> (...).

    Intersection is 0 where any overlap extent is negative; a zero union gives IoU 0.
    """
    ext = np.minimum(hi1, hi2) - np.maximum(lo1, lo2)
    inter = np.where(np.all(ext >= 0, axis=-1), np.prod(ext, axis=-1), 0.0)
    union = np.prod(hi1 - lo1, axis=-1) + np.prod(hi2 - lo2, axis=-1) - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def _best_over_turns(RT_pred: Array, scales_pred: Array, lo_g: Array, hi_g: Array, turns: Array,
                     variant: Any) -> Array:
    """(S,) best IoU over the prediction turned by each of `turns` (n, 3, 3) about its y axis."""
    rot = np.tile(np.eye(4), (len(turns), 1, 1))
    rot[:, :3, :3] = turns
    RT_rot = RT_pred[:, None] @ rot[None]                                       # (S, n, 4, 4)
    lo_p, hi_p = box_bounds(box_corners_camera(RT_rot, scales_pred[:, None, :]), variant)
    ious = iou_from_bounds(lo_p, hi_p, lo_g[:, None], hi_g[:, None])            # (S, n)
    return np.maximum(ious.max(axis=1), 0.0)


def iou_3d(RT_pred: Array, scales_pred: Array, RT_gt: Array, scales_gt: Array, symmetric: Array,
           variant: Any = "reference", folds: Array | None = None) -> Array:
    """3D IoU of N (prediction, GT) pairs.

    RT_pred, RT_gt: (N, 4, 4); scales_pred, scales_gt: (N, 3) NOCS-unit extents; symmetric: (N,)
    bool (by class, the mug handle rule applied by the caller): the best IoU over the prediction
    turned about its y axis by 2 pi i / 20; folds: (N,) int >= 1 or None, N-fold symmetry where
    not `symmetric`: the best over the N turns 2 pi k / N (1 = none). Returns (N,) float64 in [0, 1].
    """
    RT_pred = np.asarray(RT_pred, dtype=np.float64).reshape(-1, 4, 4)
    RT_gt = np.asarray(RT_gt, dtype=np.float64).reshape(-1, 4, 4)
    scales_pred = np.asarray(scales_pred, dtype=np.float64).reshape(-1, 3)
    scales_gt = np.asarray(scales_gt, dtype=np.float64).reshape(-1, 3)
    symmetric = np.asarray(symmetric, dtype=bool).reshape(-1)
    lo_g, hi_g = box_bounds(box_corners_camera(RT_gt, scales_gt), variant)
    out = np.empty(len(RT_pred))
    folds = np.ones(len(RT_pred), np.int64) if folds is None else np.asarray(folds, np.int64).reshape(-1)
    plain = ~symmetric & (folds < 2)
    for n in np.unique(folds[~symmetric & (folds >= 2)]):
        rows = np.nonzero(~symmetric & (folds == n))[0]
        for a in range(0, len(rows), _CHUNK_PAIRS):       # bounded temporaries
            i = rows[a:a + _CHUNK_PAIRS]
            out[i] = _best_over_turns(RT_pred[i], scales_pred[i], lo_g[i], hi_g[i],
                                      symmetry_rotations(int(n)), variant)
    if plain.any():
        lo_p, hi_p = box_bounds(box_corners_camera(RT_pred[plain], scales_pred[plain]), variant)
        out[plain] = iou_from_bounds(lo_p, hi_p, lo_g[plain], hi_g[plain])
    sym_idx = np.nonzero(symmetric)[0]
    for a in range(0, len(sym_idx), _CHUNK_PAIRS):          # bounded temporaries
        i = sym_idx[a:a + _CHUNK_PAIRS]
        out[i] = _best_over_turns(RT_pred[i], scales_pred[i], lo_g[i], hi_g[i], symmetry_rotations(),
                                  variant)
    return out
