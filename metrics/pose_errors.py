"""Rotation (degrees) and translation (cm) errors between posed instances, as in NOCS evaluation.

Each 3x3 block of RT = [[sR, t], [0 0 0 1]] is divided by the cube root of its determinant. For
instances symmetric about the object's y axis (by the GT's class: bottle, bowl, can, and mug with
the handle hidden) the error is the angle between the two rotated y axes; otherwise it is the
geodesic angle arccos((trace(R1 R2^T) - 1) / 2). For an N-fold symmetric instance (a category
table's integer symmetry) it is the smallest geodesic angle between R1 and R2 Ry(2 pi k / N),
k = 0..N-1, the GT turned by each of its N symmetries about its y axis (the minimum over the
symmetry group, as BOP's symmetric pose errors take it). The translation error is ||t1 - t2|| x 100.

Arguments of arccos are clipped to [-1, 1] (the reference lets rounding push them past 1 and gets
NaN, which then passes every threshold; clipping gives 0 degrees instead, which also passes every
threshold >= 0).
"""

import numpy as np


def rotations_of(RTs):
    """(N, 4, 4) RTs -> (N, 3, 3) rotations: the 3x3 block over the cube root of its determinant."""
    A = np.asarray(RTs, dtype=np.float64)[:, :3, :3]
    return A / np.cbrt(np.linalg.det(A))[:, None, None]


def rotation_about_y(angles_rad):
    """(K,) angles -> (K, 3, 3) rotations about +y."""
    c, s = np.cos(angles_rad), np.sin(angles_rad)
    R = np.zeros((len(c), 3, 3))
    R[:, 0, 0], R[:, 0, 2], R[:, 1, 1], R[:, 2, 0], R[:, 2, 2] = c, s, 1.0, -s, c
    return R


def pose_errors(RT_pred, RT_gt, symmetric, folds=None):
    """Errors of N pairs: RT_pred, RT_gt (N, 4, 4), symmetric (N,) bool (continuous about y),
    folds (N,) int >= 1 or None (N-fold about y where not `symmetric`; 1 = none)
    -> (deg (N,), cm (N,))."""
    RT_pred = np.asarray(RT_pred, dtype=np.float64).reshape(-1, 4, 4)
    RT_gt = np.asarray(RT_gt, dtype=np.float64).reshape(-1, 4, 4)
    symmetric = np.asarray(symmetric, dtype=bool).reshape(-1)
    if len(RT_pred) == 0:
        return np.zeros(0), np.zeros(0)
    R1, R2 = rotations_of(RT_pred), rotations_of(RT_gt)
    y1, y2 = R1[:, :, 1], R2[:, :, 1]
    cos_y = np.sum(y1 * y2, axis=1) / (np.linalg.norm(y1, axis=1) * np.linalg.norm(y2, axis=1))
    cos_full = (np.einsum("nij,nij->n", R1, R2) - 1) / 2
    if folds is not None:
        folds = np.asarray(folds, dtype=np.int64).reshape(-1)
        for n in np.unique(folds[(folds >= 2) & ~symmetric]):
            rows = np.nonzero((folds == n) & ~symmetric)[0]
            S = rotation_about_y(2 * np.pi * np.arange(n) / n)                     # (n, 3, 3)
            turned = R2[rows][:, None] @ S[None]                                     # (r, n, 3, 3)
            cos_full[rows] = ((np.einsum("rij,rkij->rk", R1[rows], turned) - 1) / 2).max(axis=1)
    theta = np.arccos(np.clip(np.where(symmetric, cos_y, cos_full), -1.0, 1.0))
    deg = theta * (180 / np.pi)
    cm = np.linalg.norm(RT_pred[:, :3, 3] - RT_gt[:, :3, 3], axis=1) * 100
    return deg, cm
