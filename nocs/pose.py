"""Pose and NOCS-frame maths (numpy, pure functions).

Conventions: p_cam = s * R_obj2cam @ (nocs - 0.5) + t_obj2cam, camera frame OpenCV (x right,
y down, z forward), metres; quaternions are (w, x, y, z) with w >= 0.
"""

from __future__ import annotations

import numpy as np
from nocs.type_aliases import Array, ArrayLike


def nocs_to_camera(nocs: Array, scale_m: float | Array, R_obj2cam: Array, t_obj2cam_m: ArrayLike) -> Array:
    """(N, 3) NOCS coordinates in [0, 1] -> (N, 3) camera points in metres."""
    return scale_m * (np.asarray(nocs) - 0.5) @ np.asarray(R_obj2cam).T + np.asarray(t_obj2cam_m)


def camera_to_nocs(p_cam_m: Array, scale_m: float | Array, R_obj2cam: Array,
                   t_obj2cam_m: ArrayLike) -> Array:
    """(N, 3) camera points in metres -> (N, 3) NOCS coordinates (inverse of nocs_to_camera)."""
    return (np.asarray(p_cam_m) - np.asarray(t_obj2cam_m)) @ np.asarray(R_obj2cam) / scale_m + 0.5


def make_RT(scale_m: float | Array, R_obj2cam: Array, t_obj2cam_m: ArrayLike) -> Array:
    """(4, 4) evaluation matrix [[s R, t], [0 0 0 1]]."""
    RT = np.eye(4)
    RT[:3, :3] = scale_m * np.asarray(R_obj2cam)
    RT[:3, 3] = t_obj2cam_m
    return RT


def split_RT(RT: Array) -> tuple[float, Array, Array]:
    """(4, 4) [[s R, t], [0, 1]] -> (s, (3, 3) R, (3,) t); s is the cube root of det(sR)."""
    RT = np.asarray(RT, dtype=np.float64)
    s = np.cbrt(np.linalg.det(RT[:3, :3]))
    return s, RT[:3, :3] / s, RT[:3, 3].copy()


def project(K: Array, p_cam_m: Array) -> Array:
    """(N, 3) camera points -> (N, 2) pixel coordinates (u, v), pixel centres at integers."""
    p = np.asarray(p_cam_m, dtype=np.float64) @ np.asarray(K).T
    return p[:, :2] / p[:, 2:3]


def backproject_pixels(K: Array, u: Array, v: Array, z_m: Array) -> Array:
    """Pixel coordinates u, v (any equal shapes) and depths z_m (metres) -> (..., 3) camera
    points K^-1 [u, v, 1]^T * z."""
    K = np.asarray(K, dtype=np.float64)
    return np.stack([(u - K[0, 2]) / K[0, 0] * z_m, (v - K[1, 2]) / K[1, 1] * z_m, z_m], axis=-1)


def backproject(K: Array, depth_m: Array) -> Array:
    """(H, W) depth in metres -> (H, W, 3) camera points: K^-1 [u, v, 1]^T * z."""
    h, w = depth_m.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    return backproject_pixels(K, u, v, depth_m)


def box_corners(extents: ArrayLike) -> Array:
    """(3,) box extents -> (8, 3) corners of the axis box centred at the origin."""
    signs = np.array([[sx, sy, sz] for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)], float)
    return 0.5 * signs * np.asarray(extents, dtype=np.float64)


def rotation_y(angle_rad: float) -> Array:
    """(3, 3) rotation about +y by angle_rad (right-handed)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_x(angle_rad: float) -> Array:
    """(3, 3) rotation about +x by angle_rad (right-handed)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_z(angle_rad: float) -> Array:
    """(3, 3) rotation about +z by angle_rad (right-handed)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quaternion_from_matrix(R: Array) -> Array:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions (w, x, y, z), w >= 0."""
    R = np.asarray(R, dtype=np.float64)
    m = R.reshape(-1, 3, 3)
    # Symmetric 4x4 matrix whose top eigenvector is the quaternion (robust for every rotation).
    k = np.empty((m.shape[0], 4, 4))
    k[:, 0, 0] = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    k[:, 1, 1] = m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2]
    k[:, 2, 2] = m[:, 1, 1] - m[:, 0, 0] - m[:, 2, 2]
    k[:, 3, 3] = m[:, 2, 2] - m[:, 0, 0] - m[:, 1, 1]
    k[:, 0, 1] = k[:, 1, 0] = m[:, 2, 1] - m[:, 1, 2]
    k[:, 0, 2] = k[:, 2, 0] = m[:, 0, 2] - m[:, 2, 0]
    k[:, 0, 3] = k[:, 3, 0] = m[:, 1, 0] - m[:, 0, 1]
    k[:, 1, 2] = k[:, 2, 1] = m[:, 1, 0] + m[:, 0, 1]
    k[:, 1, 3] = k[:, 3, 1] = m[:, 0, 2] + m[:, 2, 0]
    k[:, 2, 3] = k[:, 3, 2] = m[:, 2, 1] + m[:, 1, 2]
    _, vecs = np.linalg.eigh(k / 3.0)
    q = vecs[:, :, -1]
    q = np.where(q[:, :1] < 0, -q, q)
    return q.reshape(R.shape[:-2] + (4,))


def matrix_from_quaternion(q: Array) -> Array:
    """(..., 4) quaternions (w, x, y, z), any norm > 0 -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def bbox_from_mask(mask: Array) -> Array:
    """(H, W) bool -> [y1, x1, y2, x2] int32 in pixels; y2, x2 exclusive (one past the last row
    and column), as NOCS's and its follow-ups' label code computes them. Empty mask -> zeros."""
    rows, cols = np.any(mask, axis=1), np.any(mask, axis=0)
    if not rows.any():
        return np.zeros(4, dtype=np.int32)
    y = np.flatnonzero(rows)
    x = np.flatnonzero(cols)
    return np.array([y[0], x[0], y[-1] + 1, x[-1] + 1], dtype=np.int32)


def umeyama_similarity(source: Array, target: Array) -> tuple[float, Array, Array]:
    """Least-squares similarity (s, R, t) with target ~ s R source + t (Umeyama 1991, "Least-squares
    estimation of transformation parameters between two point patterns", eqs. 38-42; as NOCS's
    `estimateSimilarityUmeyama`). source, target: (N, 3), N >= 3 -> (s, (3, 3) R with det +1, (3,) t);
    s = 0 when the source points coincide."""
    src, dst = np.asarray(source, dtype=np.float64), np.asarray(target, dtype=np.float64)
    mu_src, mu_dst = src.mean(axis=0), dst.mean(axis=0)
    src_c, dst_c = src - mu_src, dst - mu_dst
    U, D, Vt = np.linalg.svd(dst_c.T @ src_c / len(src))
    sign = np.ones(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        sign[2] = -1.0
    R = (U * sign) @ Vt
    var_src = float((src_c ** 2).sum() / len(src))
    s = float((D * sign).sum() / var_src) if var_src > 0 else 0.0
    return s, R, mu_dst - s * R @ mu_src


def extents_from_nocs(points: Array) -> Array:
    """NOCS-unit box extents (3,) of NOCS coordinates (N, 3) in [0, 1] of one object: twice the
    largest |coordinate - 0.5| per axis, rescaled to unit diagonal (a lower bound of the true box
    where parts are hidden, exact where all faces show); a cube's for no points."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return np.full(3, 1 / np.sqrt(3))
    ext = 2 * np.abs(pts - 0.5).max(axis=0) + 1e-6
    return ext / np.linalg.norm(ext)
