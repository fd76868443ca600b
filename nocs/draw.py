"""Drawing 3D boxes and object axes of NOCS poses onto images (OpenCV)."""

from __future__ import annotations

from typing import Any
import cv2
import numpy as np

from nocs.pose import box_corners
from nocs.type_aliases import Array, ArrayLike

# Corner pairs of nocs.pose.box_corners' ordering (x, y, z signs +/- in that nesting order).
_BOX_EDGES = ((0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7),
              (0, 4), (1, 5), (2, 6), (3, 7))
_AXIS_COLORS = ((255, 0, 0), (0, 255, 0), (0, 0, 255))  # x red, y green, z blue (RGB)


def _project_homogeneous(K: Array, RT: Array, points: Array) -> tuple[Array, Array]:
    p = np.c_[points, np.ones(len(points))] @ np.asarray(RT, float).T
    z = p[:, 2:3]
    return (p[:, :3] @ np.asarray(K, float).T)[:, :2] / np.where(np.abs(z) < 1e-9, 1e-9, z), z[:, 0]


_MAX_COORD_PX = 2 ** 30   # OpenCV draws int32 coordinates; farther points are not drawn


def _line(img: Array, a: Any, b: Any, color: tuple[int, int, int], thickness: int) -> None:
    """Draw the segment a-b (pixels) unless an end is non-finite or beyond int32 drawing range."""
    ends = np.array([a, b], dtype=float)
    if np.isfinite(ends).all() and (np.abs(ends) < _MAX_COORD_PX).all():
        cv2.line(img, tuple(np.round(ends[0]).astype(int)), tuple(np.round(ends[1]).astype(int)),
                 color, thickness, cv2.LINE_AA)


def draw_pose(image_rgb: Array, K: Array, RT: Array, extents: ArrayLike,
              color: tuple[int, int, int] = (255, 255, 0), thickness: int = 2) -> Array:
    """Return a copy of `image_rgb` (H, W, 3) uint8 with the posed 3D box and axes drawn.

    RT (4, 4) is [[sR, t], [0, 1]] with t in metres; extents (3,) are NOCS-unit box extents;
    the axes are drawn from the box centre, half an extent long. Points behind the camera (or
    projected out of drawing range) are skipped.
    """
    img = np.ascontiguousarray(image_rgb.copy())
    extents = np.asarray(extents, float)
    corners, z = _project_homogeneous(K, RT, box_corners(extents))
    for a, b in _BOX_EDGES:
        if z[a] > 0 and z[b] > 0:
            _line(img, corners[a], corners[b], color, thickness)
    axes = np.vstack([np.zeros(3), np.diag(extents / 2)])
    pts, z = _project_homogeneous(K, RT, axes)
    for i in range(3):
        if z[0] > 0 and z[i + 1] > 0:
            _line(img, pts[0], pts[i + 1], _AXIS_COLORS[i], thickness)
    return img
