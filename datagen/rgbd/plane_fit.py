"""The dominant support plane of an RGB-D frame: RANSAC on back-projected depth, least-squares refit.

Camera frame (OpenCV, metres). A plane is n . p + offset = 0 with n a unit normal pointing to the
camera's side (offset > 0). Hypotheses whose normal is more than `max_tilt_deg` from the image's
up direction (-y) are never considered, so a wall facing the camera cannot win over the table.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from nocs.pose import backproject_pixels
from nocs.type_aliases import Array, ArrayLike

UP_CV = np.array([0.0, -1.0, 0.0])  # "up" in an OpenCV camera frame (image rows grow downwards)
RANSAC_SAMPLE_POINTS = 3000         # points scored per hypothesis (a fixed random subset)
FIT_STEP_PX = 3                     # the fit uses every 3rd pixel of every 3rd row


@dataclass(frozen=True)
class Plane:
    normal: np.ndarray   # (3,) unit, towards the camera
    offset_m: float      # n . p + offset_m = 0; the camera's distance to the plane

    def distance_m(self, points_m: Array) -> Array:
        """Signed distances (..., ) of (..., 3) points (positive on the camera's side)."""
        return points_m @ self.normal + self.offset_m


def _oriented(normal: Array, point: Array) -> tuple[Array, float]:
    """(unit normal towards the camera, offset) of the plane through `point` with that normal."""
    normal = normal / np.linalg.norm(normal)
    offset = -float(normal @ point)
    return (normal, offset) if offset > 0 else (-normal, -offset)


def least_squares_plane(points_m: Array) -> Plane:
    """Plane through (N, 3) points minimising squared orthogonal distances (N >= 3)."""
    centroid = points_m.mean(axis=0)
    centred = points_m - centroid
    _, vectors = np.linalg.eigh(centred.T @ centred)
    normal, offset = _oriented(vectors[:, 0], centroid)
    return Plane(normal, offset)


def ransac_plane(points_m: Array, rng: np.random.Generator, inlier_m: float, iterations: int,
                 max_tilt_deg: float) -> Plane | None:
    """The plane with most inliers among `iterations` 3-point hypotheses (vectorised), or None.

    Only hypotheses within max_tilt_deg of the camera's up direction count.
    """
    n = len(points_m)
    if n < 3:
        return None
    scored = points_m[rng.choice(n, size=min(n, RANSAC_SAMPLE_POINTS), replace=False)]
    triples = points_m[rng.integers(0, n, size=(iterations, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    length = np.linalg.norm(normals, axis=1)
    ok = length > 1e-9
    normals = normals[ok] / length[ok, None]
    offsets = -np.einsum("ij,ij->i", normals, triples[ok, 0])
    flip = offsets < 0
    normals[flip], offsets[flip] = -normals[flip], -offsets[flip]
    upright = normals @ UP_CV >= np.cos(np.deg2rad(max_tilt_deg))
    if not upright.any():
        return None
    normals, offsets = normals[upright], offsets[upright]
    counts = (np.abs(scored @ normals.T + offsets) < inlier_m).sum(axis=0)
    best = int(np.argmax(counts))
    return Plane(normals[best], float(offsets[best]))


def fit_support_plane(points_m: Array, rng: np.random.Generator, inlier_m: float, iterations: int,
                      max_tilt_deg: float, refits: int = 2) -> tuple[Plane, Array] | None:
    """RANSAC then least-squares refits on the inliers -> (Plane, inlier mask (N,)) or None."""
    plane = ransac_plane(points_m, rng, inlier_m, iterations, max_tilt_deg)
    if plane is None:
        return None
    for _ in range(refits):
        inliers = np.abs(plane.distance_m(points_m)) < inlier_m
        if inliers.sum() < 3:
            return None
        plane = least_squares_plane(points_m[inliers])
    return plane, np.abs(plane.distance_m(points_m)) < inlier_m


def plane_distance_map(plane: Plane, depth_m: Array, K: ArrayLike) -> Array:
    """(H, W) float32 signed distance (metres) of every pixel's back-projected point to the plane:
    z (n . K^-1 [u, v, 1]) + offset, with n . K^-1 [u, v, 1] affine in u and v."""
    K = np.asarray(K, dtype=np.float64)
    h, w = depth_m.shape
    n = plane.normal
    cols = (n[0] * (np.arange(w) - K[0, 2]) / K[0, 0]).astype(np.float32)
    rows = (n[1] * (np.arange(h) - K[1, 2]) / K[1, 1] + n[2]).astype(np.float32)
    return depth_m * (rows[:, None] + cols[None, :]) + np.float32(plane.offset_m)


def plane_surface(region: Array, plane: Plane, depth_m: Array, K: ArrayLike, inlier_m: float) -> Array:
    """(H, W) bool: where the plane is seen, holes included: the region closed over sensor holes
    and speckle (9 x 9), minus pixels whose valid depth lies off the plane (real objects)."""
    closed = cv2.morphologyEx(region.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((9, 9), np.uint8))
    off_plane = (depth_m > 0) & (np.abs(plane_distance_map(plane, depth_m, K)) >= 3 * inlier_m)
    return closed.astype(bool) & ~off_plane


def frame_support_plane(depth_m: Array, K: Array, cfg_rgbd: Mapping[str, Any],
                        seed: int = 0) -> tuple[Plane, Array] | tuple[None, str]:
    """Fit the support plane of one frame -> (Plane, region (H, W) bool) or (None, reason).

    depth_m (H, W) metres (0 = hole); K (3, 3). The fit uses every FIT_STEP_PX-th pixel; the region
    is the plane's visible pixels at full resolution (inliers, opened to drop speckle, components
    under 1 % of the region dropped). The random draws use a fixed seed, so a frame's plane
    depends on its pixels only.
    """
    valid = (depth_m > 0) & (depth_m < cfg_rgbd["max_depth_m"])
    n_valid = int(valid.sum())
    if n_valid < 500:
        return None, f"only {n_valid} pixels with depth"
    step = FIT_STEP_PX
    v, u = np.nonzero(valid[::step, ::step])
    v, u = v * step, u * step
    points = backproject_pixels(K, u.astype(np.float64), v.astype(np.float64),
                                depth_m[v, u].astype(np.float64))
    fit = fit_support_plane(points, np.random.default_rng(seed), cfg_rgbd["plane_inlier_m"],
                            int(cfg_rgbd["plane_iterations"]), cfg_rgbd["plane_max_tilt_deg"])
    if fit is None:
        return None, (f"no plane within {cfg_rgbd['plane_max_tilt_deg']:g} deg of the image's up "
                      "direction")
    plane, _ = fit
    region = valid & (np.abs(plane_distance_map(plane, depth_m, K)) < cfg_rgbd["plane_inlier_m"])
    region = cv2.morphologyEx(region.astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(region, connectivity=4)
    keep = np.zeros(count, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= 0.01 * max(int(stats[1:, cv2.CC_STAT_AREA].sum()), 1)
    region = keep[labels]
    share = region.sum() / n_valid
    if share < cfg_rgbd["plane_min_inlier_fraction"]:
        return None, (f"the best plane holds {100 * share:.0f} % of the depth pixels (needs "
                      f"{100 * cfg_rgbd['plane_min_inlier_fraction']:.0f} %)")
    return plane, region


def plane_frame_cam2world(plane: Plane, region_points_m: Array) -> Array:
    """(4, 4) OpenCV camera-to-world pose of the camera in the plane's frame.

    World: origin at the centroid of the region's points dropped onto the plane, +y the plane
    normal (up, towards the camera), +x the camera's x axis projected on the plane, z = x cross y.
    """
    y = plane.normal
    x = np.array([1.0, 0.0, 0.0]) - y[0] * y
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 0.0, 1.0]) - y[2] * y
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    centre = region_points_m.mean(axis=0)
    origin = centre - plane.distance_m(centre) * y
    plane2cam = np.eye(4)
    plane2cam[:3, :3] = np.stack([x, y, z], axis=1)
    plane2cam[:3, 3] = origin
    return np.linalg.inv(plane2cam)
