"""The alignment maths: Umeyama's similarity inside RANSAC (outliers rejected, bad fits judged),
PnP with a known size."""

import numpy as np

from nocs.align import fit_problem, pnp_known_scale, similarity_ransac
from nocs.pose import nocs_to_camera, project, rotation_x, rotation_y

K = np.array([[577.5, 0, 319.5], [0, 577.5, 239.5], [0, 0, 1]])
R_TRUE = rotation_y(0.7) @ rotation_x(-0.9)
T_TRUE = np.array([0.05, -0.02, 0.8])


def nocs_points(n, rng):
    return rng.random((n, 3)) * [0.6, 0.7, 0.4] + [0.2, 0.15, 0.3]


def test_ransac_rejects_outliers_and_a_bad_fit_is_named():
    rng = np.random.default_rng(1)
    nocs = nocs_points(2000, rng)
    points = nocs_to_camera(nocs, 0.2, R_TRUE, T_TRUE)
    bad = rng.random(len(points)) < 0.3
    points[bad] += rng.normal(scale=0.1, size=(bad.sum(), 3))
    fit = similarity_ransac(nocs, points, np.random.default_rng(2))
    assert fit_problem(fit) is None
    assert abs(fit.scale_m - 0.2) < 1e-3 and np.allclose(fit.R, R_TRUE, atol=1e-3)
    assert np.allclose(fit.t_m, T_TRUE, atol=1e-4) and 0.65 < fit.inlier_fraction < 0.8
    scrambled = similarity_ransac(nocs, rng.permutation(points), np.random.default_rng(3))
    assert fit_problem(scrambled).startswith("bad fit")


def test_pnp_with_the_known_size():
    rng = np.random.default_rng(4)
    nocs = nocs_points(1500, rng)
    uv = project(K, nocs_to_camera(nocs, 0.15, R_TRUE, T_TRUE))
    fit = pnp_known_scale(np.round(nocs * 255) / 255, uv, K, 0.15)   # 8-bit NOCS map values
    assert fit_problem(fit) is None
    assert np.allclose(fit.R, R_TRUE, atol=5e-3) and np.linalg.norm(fit.t_m - T_TRUE) < 2e-3
    noisy = pnp_known_scale(nocs, uv + rng.normal(scale=6, size=uv.shape), K, 0.15)
    assert fit_problem(noisy).startswith("bad fit")
