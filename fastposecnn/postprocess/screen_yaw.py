"""A laptop's yaw from the depth: its hinge (the NOCS x axis) lies both in the table's plane and
in the screen's, so x = normal_table x normal_screen, whatever side of the screen is seen.

For a detection snapped onto the support plane (postprocess/support_plane.py) of a class named
"laptop": its depth pixels (eroded mask, as depth_pose) higher above the table than
SCREEN_HEIGHT_FRAC of its predicted height are the screen's; a plane is fitted to them (RANSAC +
least squares, nocs/plane.py) and x taken from the two normals. The screen stands at the
laptop's back (-z of the NOCS frame: datagen/meshes/laptop.py, as NOCS's laptops): of the two
signs of x, the one that puts the screen's points behind the depth-derived centre is kept. The
up axis stays the table's normal; where the screen has too few points, or lies nearly flat (a
closed laptop), the network's yaw is kept. Pure numpy.

Chosen as the RGB-D default on 30 default renders of each of two seeds (5151, 6262; the
shipped checkpoint, after the snap): laptop 3D50 / 5°5cm / 10°10cm from 66.5 / 1.1 / 10.3 to
71.6 / 48.6 / 100 and from 49.4 / 2.9 / 32.5 to 63.8 / 32.8 / 83.8; the mean over the six
classes from 59.6 / 43.0 / 48.5 to 60.4 / 51.0 / 63.4 and from 47.2 / 32.8 / 43.9 to 49.6 /
37.8 / 52.4. Held-out figures: RESULTS.md "RGB-D mode".
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from fastposecnn.postprocess.depth_pose import eroded_mask, upsampled_mask
from nocs.plane import fit_support_plane
from nocs.pose import backproject_pixels
from nocs.type_aliases import Array

SCREEN_HEIGHT_FRAC = 0.3     # points higher above the table than this share of the box height
MIN_SCREEN_POINTS = 30       # fewer screen points: the network's yaw is kept
MAX_POINTS = 1000            # screen points the fit uses (evenly strided)
SCREEN_INLIER_M = 0.008      # the screen fit's inlier distance (metres)
SCREEN_ITERATIONS = 60       # its RANSAC hypotheses
MIN_SIN = 0.3                # |n_table x n_screen| below this (screen within ~17° of flat): kept
ERODE_PX = 2                 # mask erosion, input pixels (mixed pixels at the edges)


def instance_points(mask: Array, depth_m: Array, K: Array) -> Array:
    """(N, 3) camera points (metres) of the valid depth pixels under a processed-size mask (h, w)
    bool, upsampled to depth_m's (H, W) and eroded by ERODE_PX; K (3, 3) at (H, W)."""
    H, W = depth_m.shape
    window = upsampled_mask(mask, (W, H), ERODE_PX + 1)
    if window is None:
        return np.zeros((0, 3))
    (y1, x1, y2, x2), crop = window
    inner = eroded_mask(crop, ERODE_PX)
    z = depth_m[y1:y2, x1:x2]
    v, u = np.nonzero(inner & (z > 0))
    return backproject_pixels(K, (u + x1).astype(np.float64), (v + y1).astype(np.float64),
                              z[v, u].astype(np.float64))


def screen_rotation(R: Array, t: Array, height_m: float, points_m: Array, normal: Array, offset: float,
                    rng: np.random.Generator) -> Array | None:
    """A laptop's rotation from its points, or None (the network's to be kept).

    R (3, 3) its snapped rotation (R[:, 1] = normal); t (3,) its centre (metres, camera frame);
    height_m its predicted height; points_m (N, 3) its camera points; normal (3,) unit and offset
    (metres) the table plane (n . p + offset = height above it); rng: RANSAC's draws."""
    screen = points_m[points_m @ normal + offset > SCREEN_HEIGHT_FRAC * height_m]
    if len(screen) < MIN_SCREEN_POINTS:
        return None
    screen = screen[::int(np.ceil(len(screen) / MAX_POINTS))]
    fit = fit_support_plane(screen, rng, SCREEN_INLIER_M, SCREEN_ITERATIONS, 180.0, scored_points=MAX_POINTS)
    if fit is None or fit[1].sum() < MIN_SCREEN_POINTS:
        return None
    x = np.cross(normal, fit[0].normal)
    if np.linalg.norm(x) < MIN_SIN:
        return None
    x /= np.linalg.norm(x)
    z = np.cross(x, normal)
    if (screen[fit[1]].mean(axis=0) - t) @ z > 0:      # the screen belongs behind the centre (-z)
        x, z = -x, -z
    return np.stack([x, normal, z], axis=1)


def apply_screen_yaw(det: Mapping[str, Array], masks: Array, depth_m: Array, K: Array,
                     laptop_ids: Sequence[int], rng: np.random.Generator) -> dict[str, Array]:
    """One image's detections after the support-plane prior (its support, support_normal and
    support_offset keys; the plane from the depth) with each snapped laptop's yaw from its screen
    -> a new dict: rotations and RTs replaced, screen_yaw (M,) bool: whose yaw the screen set.
    masks (M, h, w) bool processed size; depth_m (H, W) metres at the input size, K (3, 3) there;
    laptop_ids: the class ids of laptops."""
    out = dict(det)
    M = len(det["class_ids"])
    done = np.zeros(M, bool)
    normal, offset = det["support_normal"], float(det["support_offset"])
    if str(det["support_source"]) == "depth" and M:
        R_all, RTs = det["rotations"].copy(), det["RTs"].copy()
        for i in range(M):
            if int(det["class_ids"][i]) not in laptop_ids or not det["support"][i]:
                continue
            R = screen_rotation(R_all[i], det["translations"][i], float(det["sizes_m"][i][1]),
                                instance_points(masks[i], depth_m, K), normal, offset, rng)
            if R is not None:
                R_all[i], done[i] = R, True
                RTs[i, :3, :3] = R * np.linalg.norm(RTs[i, :3, 0])
        out.update(rotations=R_all, RTs=RTs)
    out["screen_yaw"] = done
    return out
