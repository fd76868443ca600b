import numpy as np
import pytest

from metrics.pose_errors import pose_errors, rotations_of
from nocs.pose import make_RT, matrix_from_quaternion, rotation_x, rotation_y, rotation_z


def _err(RT1, RT2, sym):
    d, c = pose_errors(RT1[None], RT2[None], [sym])
    return float(d[0]), float(c[0])


def test_known_rotations_non_symmetric():
    gt = make_RT(0.2, np.eye(3), [0, 0, 1])
    for R, deg in ((rotation_z(np.deg2rad(30)), 30), (rotation_y(np.deg2rad(50)), 50),
                   (rotation_x(np.deg2rad(170)), 170), (rotation_x(np.pi), 180)):
        assert _err(make_RT(0.2, R, [0, 0, 1]), gt, False)[0] == pytest.approx(deg, abs=1e-6)


def test_symmetric_error_ignores_rotation_about_y():
    gt = make_RT(0.2, rotation_x(0.3), [0, 0, 1])
    pred = make_RT(0.2, rotation_x(0.3) @ rotation_y(1.2), [0, 0, 1])
    assert _err(pred, gt, True)[0] == pytest.approx(0.0, abs=1e-6)
    assert _err(pred, gt, False)[0] == pytest.approx(np.rad2deg(1.2), abs=1e-6)
    tilted = make_RT(0.2, rotation_x(0.3) @ rotation_z(np.deg2rad(25)), [0, 0, 1])
    assert _err(tilted, gt, True)[0] == pytest.approx(25, abs=1e-6)


def test_scale_is_divided_out_and_translation_in_cm():
    gt = make_RT(0.1, rotation_z(0.2), [0.0, 0.0, 1.0])
    pred = make_RT(0.4, rotation_z(0.2), [0.03, 0.04, 1.0])
    deg, cm = _err(pred, gt, False)
    assert deg == pytest.approx(0.0, abs=1e-5)
    assert cm == pytest.approx(5.0)


def test_empty_input():
    d, c = pose_errors(np.zeros((0, 4, 4)), np.zeros((0, 4, 4)), np.zeros(0, bool))
    assert d.shape == c.shape == (0,)


def test_half_turn_rounding_past_minus_one_is_180_degrees_not_nan():
    # a half turn about (-1, -1, 0) (scale 0.5, the GT 0.2) rounds (trace(R1 R2^T) - 1) / 2 to just
    # below -1: the clip must give 180 degrees (NaN would pass every threshold, as in the reference)
    axis = np.array([-3.0, -3.0, 0.0]) / np.linalg.norm([-3.0, -3.0, 0.0])
    pred = make_RT(0.5, matrix_from_quaternion(np.r_[0.0, axis]), [0, 0, 1])
    gt = make_RT(0.2, np.eye(3), [0, 0, 1])
    R1, R2 = rotations_of(pred[None]), rotations_of(gt[None])
    assert (np.einsum("nij,nij->n", R1, R2)[0] - 1) / 2 < -1     # the rounding this test is about
    assert _err(pred, gt, False)[0] == 180.0
