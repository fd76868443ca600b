"""The support-plane prior of decoding (decode setting support_plane): category objects stand upright
on a table (yaw about its normal only), so a predicted up axis (+y of the NOCS frame, R[:, 1])
near the plane normal is snapped onto it.

numpy (and an OpenCV dilation). Camera frame OpenCV, metres; rotations R_obj2cam (3, 3); planes
nocs.plane.Plane (unit normal towards the camera, n . p + offset = 0).

- RGB-D mode: the plane is fitted to the depth image (nocs.plane.fit_support_plane: RANSAC on
  back-projected depth pixels outside the detected instances' masks, an evenly strided subset of
  at most PLANE_POINTS), its normal towards the camera; where no plane is found, the RGB mode's.
- RGB mode: the up axis is the consensus of the detections' predicted up axes (consensus_up:
  score-weighted mean, those beyond max_snap_deg of it dropped until none is; at least 2).
- snap: each instance whose up axis lies within max_snap_deg of the normal is turned by the
  minimal rotation that takes its up axis onto the normal (its yaw about the normal kept);
  others (not upright, flying) keep their rotation.

Chosen with benchmarks/bench_rgbd.py (shipped checkpoint, 30 default renders of seed 5151, a shared
2-core machine): RGB-D 3D50 / 5°5cm / 10°10cm 55.8 / 8.0 / 39.5 without, 59.6 / 43.0 / 48.5 with
the snap (the RGB-D default); max_snap_deg 15 gives 58.1 / 41.9 / 45.6, 45 and 60 the same as 30.
Contact with the plane (a snapped instance whose base lay within 3 cm of the plane moved along its
ray to rest on it at its predicted height) gave 56.5 / 39.4 / 50.1 (6 cm: 56.8 / 39.4 / 48.6; 1 cm:
the snap's figures): it does not beat the depth offset's translation and is not kept. The RGB
consensus snap gave 21.9 / 1.5 / 16.3 against 20.8 / 1.8 / 17.8 (the translation limits RGB):
off by default. Seeds 5151 and 6262 (mean): RGB-D 51.0 / 7.8 / 35.5 without, 53.4 / 37.9 / 46.2
with the snap; RGB 17.6 / 1.5 / 19.9 without, 18.5 / 1.6 / 20.0 with the consensus snap.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from fastposecnn.config import DECODE
from nocs.plane import Plane, fit_support_plane
from nocs.pose import backproject_pixels
from nocs.type_aliases import Array

PLANE_POINTS = 2000          # depth pixels (at most, evenly strided) the plane is fitted to
PLANE_ITERATIONS = 100       # RANSAC hypotheses
PLANE_SCORED_POINTS = 1000   # of them, the random subset each hypothesis is scored on (the
                             # least-squares refits use all): ~1 ms a 640x480 image
PLANE_INLIER_M = 0.01        # RANSAC inlier distance
PLANE_MAX_TILT_DEG = 90.0    # plane normals on the camera's up side (-y) only: a wall facing the
                             # camera, a floor seen from below never win
PLANE_MIN_INLIERS = 0.2      # share of the fitted points the plane must hold
MASK_MARGIN_PX = 2           # instance masks grown by this (processed pixels) before exclusion
SOURCES = ("depth", "consensus", "none")   # where an image's plane normal came from
SUPPORT_STATES = ("free", "snapped")   # an instance's: snap()'s support values


@dataclass(frozen=True)
class SupportPlaneSettings:
    """mode: fastposecnn.config.SUPPORT_PLANE ("none", "snap"); max_snap_deg: the largest angle
    (degrees) between an instance's up axis and the normal that is snapped (and the consensus'
    outlier angle)."""

    mode: str = "none"
    max_snap_deg: float = DECODE["max_snap_deg"]

    @staticmethod
    def of(decode_kwargs: Mapping[str, Any]) -> SupportPlaneSettings:
        """The settings of resolved decode settings (fastposecnn.config.DECODE keys; an absent
        max_snap_deg at DECODE's value, support_plane at none)."""
        return SupportPlaneSettings(decode_kwargs.get("support_plane") or "none",
                                    float(decode_kwargs.get("max_snap_deg", DECODE["max_snap_deg"])))


def _angles_deg(vectors: Array, direction: Array) -> Array:
    """(M,) angles (degrees) between (M, 3) unit vectors and a (3,) unit direction."""
    return np.rad2deg(np.arccos(np.clip(vectors @ direction, -1.0, 1.0)))


def plane_points(depth_m: Array, K: Array, exclude: Array | None = None,
                 max_points: int = PLANE_POINTS) -> Array:
    """(N, 3) camera points (metres) of an evenly strided grid of valid (> 0) depth pixels, at most
    about max_points, outside `exclude`.

    depth_m (H, W) metres, 0 = hole; K (3, 3) at that size; exclude (h, w) bool at any size
    (each grid pixel looks up the exclude pixel whose area holds it: processed-size masks)."""
    H, W = depth_m.shape
    step = max(1, int(np.ceil(np.sqrt(H * W / max_points))))
    v, u = np.mgrid[step // 2:H:step, step // 2:W:step]
    v, u = v.ravel(), u.ravel()
    keep = depth_m[v, u] > 0
    if exclude is not None and exclude.any():
        h, w = exclude.shape
        ey = np.minimum(((v + 0.5) * h / H).astype(np.int64), h - 1)
        ex = np.minimum(((u + 0.5) * w / W).astype(np.int64), w - 1)
        keep &= ~exclude[ey, ex]
    v, u = v[keep], u[keep]
    return backproject_pixels(K, u.astype(np.float64), v.astype(np.float64), depth_m[v, u].astype(np.float64))


def grown_union(masks: Array, margin_px: int = MASK_MARGIN_PX) -> Array:
    """(M, h, w) bool instance masks -> (h, w) bool: their union grown by margin_px pixels
    (a square neighbourhood: mixed pixels and mask-edge error)."""
    union = np.asarray(masks.any(axis=0), np.uint8)
    kernel = np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8)
    return cv2.dilate(union, kernel).astype(bool)


def depth_support_plane(depth_m: Array, K: Array, masks: Array | None, rng: np.random.Generator) -> Plane | None:
    """The support plane of a depth image outside the instances' masks, or None (too few points,
    no plane on the camera's up side holding PLANE_MIN_INLIERS of them).

    depth_m (H, W) metres, 0 = hole; K (3, 3) at that size; masks (M, h, w) bool (any size) or
    None; rng: the RANSAC draws."""
    exclude = grown_union(masks) if masks is not None and len(masks) else None
    points = plane_points(depth_m, K, exclude)
    if len(points) < 50:
        return None
    fit = fit_support_plane(points, rng, PLANE_INLIER_M, PLANE_ITERATIONS, PLANE_MAX_TILT_DEG,
                            scored_points=PLANE_SCORED_POINTS)
    if fit is None or fit[1].mean() < PLANE_MIN_INLIERS:
        return None
    return fit[0]


def consensus_up(ups: Array, weights: Array, max_deg: float, min_count: int = 2,
                 max_rounds: int = 10) -> Array | None:
    """The shared up direction of (M, 3) unit up axes with (M,) weights (scores) -> (3,) unit, or
    None (fewer than min_count agree). The weighted mean, then repeatedly the weighted mean of
    those within max_deg of it, until that set no longer changes."""
    ups = np.asarray(ups, np.float64)
    weights = np.asarray(weights, np.float64)
    keep = np.ones(len(ups), bool)
    for _ in range(max_rounds):
        if keep.sum() < min_count:
            return None
        mean = (weights[keep, None] * ups[keep]).sum(axis=0)
        norm = np.linalg.norm(mean)
        if norm < 1e-9:
            return None
        mean /= norm
        within = _angles_deg(ups, mean) <= max_deg
        if np.array_equal(within, keep):
            break
        keep = within
    return mean if keep.sum() >= min_count else None


def snap_rotation(R: Array, normal: Array) -> Array:
    """(3, 3) R_obj2cam -> the (3, 3) rotation whose up axis (column 1) is the unit `normal` (3,):
    R turned by the minimal rotation taking R[:, 1] onto normal (its yaw about the normal kept)."""
    up = R[:, 1] / np.linalg.norm(R[:, 1])
    v = np.cross(up, normal)
    c = float(up @ normal)
    if c < -1 + 1e-9:          # opposite: snap() never asks (beyond max_snap_deg)
        raise ValueError("up axis opposite to the normal: no unique minimal rotation")
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    turn = np.eye(3) + vx + vx @ vx / (1.0 + c)
    return turn @ R


def snap(det: Mapping[str, Array], normal: Array | None, settings: SupportPlaneSettings) -> dict[str, Array]:
    """Detections of one image (numpy, fastposecnn.postprocess.decode.Detections.numpy keys) with
    their up axes snapped onto `normal` (3,) unit (None: nothing snapped) -> a new dict:
    rotations and RTs replaced, support (M,) int8: 0 free (kept), 1 snapped (SUPPORT_STATES)."""
    out = dict(det)
    M = len(det["class_ids"])
    support = np.zeros(M, np.int8)
    if normal is None or M == 0:
        out["support"] = support
        return out
    R_all, RTs = det["rotations"].copy(), det["RTs"].copy()
    ups = R_all[:, :, 1] / np.linalg.norm(R_all[:, :, 1], axis=1, keepdims=True)
    for i in np.nonzero(_angles_deg(ups, normal) <= settings.max_snap_deg)[0]:
        R_all[i] = snap_rotation(R_all[i], normal)
        support[i] = 1
        RTs[i, :3, :3] = R_all[i] * np.linalg.norm(RTs[i, :3, 0])
    out.update(rotations=R_all, RTs=RTs, support=support)
    return out


def apply_support_plane(det: Mapping[str, Array], settings: SupportPlaneSettings, K: Array,
                        depth_m: Array | None = None, masks: Array | None = None,
                        rng: np.random.Generator | None = None) -> dict[str, Array]:
    """One image's detections (numpy, input pixels) with the prior -> snap()'s dict plus
    support_normal (3,) the normal used (NaN: none), support_offset (0-d, metres: the fitted
    plane's Plane.offset_m, NaN without one) and support_source (a 0-d str array: SOURCES).
    depth_m (H, W) metres with K (3, 3) at that size (RGB-D mode; None: RGB); masks (M, h, w)
    bool the instances' (excluded from the plane fit); rng: RANSAC's draws."""
    plane = None
    if depth_m is not None:
        plane = depth_support_plane(depth_m, K, masks, rng if rng is not None else np.random.default_rng(0))
    normal, source = (plane.normal, "depth") if plane is not None else (None, "none")
    offset = plane.offset_m if plane is not None else np.nan
    if plane is None and len(det["class_ids"]) >= 2:
        R = det["rotations"]
        normal = consensus_up(R[:, :, 1] / np.linalg.norm(R[:, :, 1], axis=1, keepdims=True), det["scores"],
                              settings.max_snap_deg)
        source = "consensus" if normal is not None else "none"
    out = snap(det, normal, settings)
    out["support_normal"] = np.full(3, np.nan) if normal is None else np.asarray(normal, np.float64)
    out["support_offset"] = np.asarray(offset, np.float64)
    out["support_source"] = np.asarray(source)
    return out


def support_record(det: Mapping[str, Array]) -> dict[str, Any]:
    """JSON-ready record of an image's support plane (apply_support_plane's keys): its source
    and normal (camera frame; None where there was none)."""
    normal = det["support_normal"]
    return {"source": str(det["support_source"]),
            "normal": None if np.isnan(normal).any() else np.round(normal, 6).tolist()}
