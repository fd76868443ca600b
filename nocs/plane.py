"""A plane in a camera frame and its robust fit to 3D points: RANSAC of 3-point hypotheses,
least-squares refits on the inliers (numpy). Shared by datagen's RGB-D frames
(datagen/rgbd/plane_fit.py) and fpc-infer's support-plane prior
(fastposecnn/postprocess/support_plane.py).

Camera frame (OpenCV, metres). A plane is n . p + offset = 0 with n a unit normal pointing to the
camera's side (offset > 0). Hypotheses whose normal is more than `max_tilt_deg` from the image's
up direction (-y) are never considered, so a wall facing the camera cannot win over the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nocs.type_aliases import Array, ArrayLike

UP_CV = np.array([0.0, -1.0, 0.0])  # "up" in an OpenCV camera frame (image rows grow downwards)
RANSAC_SAMPLE_POINTS = 3000         # points scored per hypothesis (a fixed random subset)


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
                 max_tilt_deg: float, scored_points: int = RANSAC_SAMPLE_POINTS) -> Plane | None:
    """The plane with most inliers among `iterations` 3-point hypotheses (vectorised), or None.

    Only hypotheses within max_tilt_deg of the camera's up direction count; each is scored on
    the same random subset of at most scored_points points.
    """
    n = len(points_m)
    if n < 3:
        return None
    scored = points_m[rng.choice(n, size=min(n, scored_points), replace=False)]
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
                      max_tilt_deg: float, refits: int = 2,
                      scored_points: int = RANSAC_SAMPLE_POINTS) -> tuple[Plane, Array] | None:
    """RANSAC then least-squares refits on the inliers -> (Plane, inlier mask (N,)) or None."""
    plane = ransac_plane(points_m, rng, inlier_m, iterations, max_tilt_deg, scored_points)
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
