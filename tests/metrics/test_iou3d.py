import numpy as np
import pytest

from metrics.iou3d import iou_3d, symmetry_rotations
from nocs.pose import make_RT, rotation_y


def _iou(RT1, s1, RT2, s2, sym=False, variant="reference"):
    return float(iou_3d(RT1[None], np.array([s1]), RT2[None], np.array([s2]), [sym], variant)[0])


def test_identical_boxes_give_one_in_both_variants():
    RT = make_RT(0.3, rotation_y(0.4), [0.1, -0.2, 1.0])
    for variant in ("reference", "per-axis"):
        assert _iou(RT, [0.5, 0.7, 0.3], RT, [0.5, 0.7, 0.3], variant=variant) == pytest.approx(1.0)


def test_per_axis_iou_of_shifted_cubes():
    # cubes of side 2 at z = 3 and z = 4: overlap 2 x 2 x 1 = 4, union 8 + 8 - 4 = 12
    a, b = make_RT(1.0, np.eye(3), [0, 0, 3]), make_RT(1.0, np.eye(3), [0, 0, 4])
    assert _iou(a, [2, 2, 2], b, [2, 2, 2], variant="per-axis") == pytest.approx(1 / 3)


def test_reference_quirk_of_shifted_cubes_hand_worked():
    # Min/max over x, y, z of each corner (reference order: +y face first, x, then z).
    # Box A (z in [2, 4]) per-corner ranges: 3 1 5 3 5 3 5 3 -> "volume" 10125;
    # box B (z in [3, 5]): 4 2 6 4 6 4 6 4 -> 110592; the overlaps equal A's ranges -> 10125.
    a, b = make_RT(1.0, np.eye(3), [0, 0, 3]), make_RT(1.0, np.eye(3), [0, 0, 4])
    assert _iou(a, [2, 2, 2], b, [2, 2, 2]) == pytest.approx(10125 / 110592, rel=1e-12)


def test_disjoint_boxes_give_zero():
    a, b = make_RT(1.0, np.eye(3), [0, 0, 3]), make_RT(1.0, np.eye(3), [5, 0, 3])
    assert _iou(a, [1, 1, 1], b, [1, 1, 1], variant="per-axis") == 0.0


def test_symmetric_instances_take_the_best_rotation_about_y():
    gt = make_RT(1.0, np.eye(3), [0, 0, 2])
    pred = make_RT(1.0, rotation_y(np.pi / 2), [0, 0, 2])
    ext = [0.5, 1.0, 0.3]
    # turned by 90 degrees about y the extents swap x and z: 0.3 x 1 x 0.3 / (0.15 + 0.15 - 0.09)
    assert _iou(pred, ext, gt, ext, sym=False, variant="per-axis") == pytest.approx(3 / 7)
    assert _iou(pred, ext, gt, ext, sym=True, variant="per-axis") == pytest.approx(1.0)
    assert _iou(pred, ext, gt, ext, sym=True) == pytest.approx(1.0)


def test_symmetry_rotations_are_twenty_steps_about_y():
    R = symmetry_rotations()
    assert R.shape == (20, 3, 3)
    np.testing.assert_allclose(R[5], rotation_y(np.pi / 2), atol=1e-15)
    np.testing.assert_allclose(R @ np.array([0, 1, 0]), np.tile([0, 1, 0], (20, 1)), atol=1e-15)


def test_unknown_variant_is_refused():
    RT = np.eye(4)
    with pytest.raises(ValueError, match="variant"):
        _iou(RT, [1, 1, 1], RT, [1, 1, 1], variant="corners")
