"""Poses from geometry (decode.pose_from: nocs): each detection's pose fitted to its predicted NOCS
map (a checkpoint with model.nocs_head) instead of read from the rotation and depth heads.

- RGB-D (fpc-infer --depth), the NOCS method: the instance's NOCS points (centred at 0.5)
  against its back-projected depth points, Umeyama's similarity inside RANSAC
  (nocs.align.similarity_ransac): scale s, rotation, translation; the size is the NOCS points'
  extents (nocs.pose.extents_from_nocs of the inliers) times s.
- RGB: the NOCS points scaled by the size head's metric diagonal against their pixels, PnP
  inside RANSAC (nocs.align.pnp_known_scale, OpenCV); the size stays the size head's.
A detection whose fit fails (too few points, no consensus, a scale or depth no object has)
keeps the pose it came with (the heads', with --depth the depth-refined one). Pure numpy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from nocs.align import pnp_known_scale, similarity_ransac
from nocs.pose import extents_from_nocs
from nocs.type_aliases import Array, ArrayLike

MIN_POINTS = 12                # NOCS points (with depth, in RGB-D) an instance needs for a fit
MIN_INLIER_FRACTION = 0.25     # a fit explaining fewer of them is not taken
MAX_SCALE_RATIO = 4.0          # RGB-D: a scale beyond 4x (or under 1/4) the size head's is not taken
PNP_INLIER_PX = 2.0            # RGB: reprojection error of a PnP inlier, in processed pixels


@dataclass(frozen=True)
class NocsFit:
    """One instance's geometric pose: rotation (3, 3) R_obj2cam, translation_m (3,), size_m (3,)
    metric box size, extents (3,) NOCS units (norm 1)."""

    rotation: np.ndarray
    translation_m: np.ndarray
    size_m: np.ndarray
    extents: np.ndarray


def correspondences(mask: Array, nocs_map: Array, input_wh: Sequence[int]) -> tuple[Array, Array]:
    """One instance's NOCS points and where they are seen.

    mask (h, w) bool and nocs_map (3, h, w) at the processed size; input_wh (W, H) -> (nocs
    (N, 3) in [0, 1], uv (N, 2) the processed pixels' centres in input pixels)."""
    v, u = np.nonzero(mask)
    h, w = mask.shape
    sx, sy = input_wh[0] / w, input_wh[1] / h
    uv = np.stack([(u + 0.5) * sx - 0.5, (v + 0.5) * sy - 0.5], 1)
    return nocs_map[:, v, u].T.astype(np.float64), uv


def back_project(uv: Array, depth_m: Array, K: Array) -> tuple[Array, Array]:
    """Camera points of pixels: uv (N, 2) input pixels, depth_m (H, W) metres (0 = hole), K (3, 3)
    -> (valid (N,) bool, points (N, 3) metres: each pixel's ray at the depth of the nearest depth
    pixel)."""
    H, W = depth_m.shape
    ui = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, W - 1)
    vi = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, H - 1)
    z = depth_m[vi, ui].astype(np.float64)
    rays = np.column_stack([uv, np.ones(len(uv))]) @ np.linalg.inv(K).T
    return z > 0, rays * z[:, None]


def fit_rgbd(nocs: Array, points_m: Array, size_head_m: ArrayLike, rng: np.random.Generator) -> NocsFit | None:
    """NocsFit of NOCS points (N, 3) against camera points (N, 3) (Umeyama + RANSAC), or None;
    size_head_m (3,): the size head's metric size (a bound on the scale)."""
    if len(nocs) < MIN_POINTS:
        return None
    fit = similarity_ransac(nocs, points_m, rng)
    diagonal = float(np.linalg.norm(size_head_m))
    if not (np.isfinite(fit.scale_m) and np.all(np.isfinite(fit.t_m)) and fit.t_m[2] > 0
            and fit.inlier_fraction >= MIN_INLIER_FRACTION
            and diagonal / MAX_SCALE_RATIO < fit.scale_m < diagonal * MAX_SCALE_RATIO):
        return None
    extents = extents_from_nocs(nocs[fit.inliers])
    return NocsFit(fit.R, fit.t_m, fit.scale_m * extents, extents)


def fit_rgb(nocs: Array, uv: Array, K: Array, size_head_m: ArrayLike, extents: ArrayLike,
            inlier_px: float) -> NocsFit | None:
    """NocsFit of NOCS points (N, 3) seen at pixels uv (N, 2) with K (3, 3), the object's size the
    size head's size_head_m (3,) (extents (3,) its NOCS-unit shape), PnP + RANSAC; or None."""
    if len(nocs) < MIN_POINTS:
        return None
    fit = pnp_known_scale(nocs, uv, K, float(np.linalg.norm(size_head_m)), inlier_px)
    if not (np.all(np.isfinite(fit.t_m)) and fit.t_m[2] > 0 and fit.inlier_fraction >= MIN_INLIER_FRACTION):
        return None
    return NocsFit(fit.R, fit.t_m, np.asarray(size_head_m, np.float64), np.asarray(extents, np.float64))


def poses_from_nocs(det: Mapping[str, Array], masks: Array, nocs_map: Array, K: Array, input_wh: Sequence[int],
                    depth_m: Array | None = None, rng: np.random.Generator | None = None) -> dict[str, Array]:
    """Detections of one image with their poses fitted to the NOCS map where a fit succeeds.

    det: numpy detections in input pixels (rotations, translations, sizes_m, extents, RTs (M, ...);
    already depth-refined in RGB-D mode); masks (M, h, w) bool and nocs_map (3, h, w) at the
    processed size; K (3, 3) the input's intrinsics, input_wh (W, H) its size; depth_m (H, W)
    metres at the input size (RGB-D) or None (RGB: PnP); rng: numpy Generator (RANSAC) -> a new
    dict without masks and nocs_map, with those fields replaced and nocs_pose (M,) bool: which
    poses came from a fit."""
    out = {k: v for k, v in det.items() if k not in ("masks", "nocs_map")}
    rng = np.random.default_rng(0) if rng is None else rng
    M = len(det["class_ids"])
    rotations, translations = det["rotations"].copy(), det["translations"].copy()
    sizes, extents, RTs = det["sizes_m"].copy(), det["extents"].copy(), det["RTs"].copy()
    fitted = np.zeros(M, bool)
    inlier_px = PNP_INLIER_PX * input_wh[0] / masks.shape[2] if M else PNP_INLIER_PX
    for i in range(M):
        nocs, uv = correspondences(masks[i], nocs_map, input_wh)
        if depth_m is not None:
            valid, points = back_project(uv, depth_m, K)
            fit = fit_rgbd(nocs[valid], points[valid], det["sizes_m"][i], rng)
        else:
            fit = fit_rgb(nocs, uv, K, det["sizes_m"][i], det["extents"][i], inlier_px)
        if fit is None:
            continue
        fitted[i] = True
        rotations[i], translations[i], sizes[i], extents[i] = fit.rotation, fit.translation_m, fit.size_m, fit.extents
        RTs[i, :3, :3] = fit.rotation * np.linalg.norm(fit.size_m)
        RTs[i, :3, 3] = fit.translation_m
    out.update(rotations=rotations, translations=translations, sizes_m=sizes, extents=extents, RTs=RTs,
               nocs_pose=fitted)
    return out
