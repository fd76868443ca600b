"""The dominant support plane of an RGB-D frame (the fit itself: nocs/plane.py), the region where
it is seen, and the camera's pose in its frame."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np

from nocs.plane import Plane, fit_support_plane, plane_distance_map
from nocs.pose import backproject_pixels
from nocs.type_aliases import Array, ArrayLike

FIT_STEP_PX = 3                     # the fit uses every 3rd pixel of every 3rd row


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
