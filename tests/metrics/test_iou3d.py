import numpy as np
import pytest

from metrics import iou3d
from metrics.iou3d import iou_3d, symmetry_rotations
from metrics.testing.random_results import random_extents, random_rotation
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


def test_per_axis_iou_of_cubes_shifted_along_each_axis():
    # the box is centred on its origin along every axis: a shift of half the side along x, y or z
    # leaves overlap 2 x 2 x 1 of union 12
    for shift in np.eye(3):
        a, b = make_RT(1.0, np.eye(3), [0, 0, 3]), make_RT(1.0, np.eye(3), [0, 0, 3] + shift)
        assert _iou(a, [2, 2, 2], b, [2, 2, 2], variant="per-axis") == pytest.approx(1 / 3)


def test_boxes_of_no_volume_give_zero_not_nan():
    # (per-axis: the reference's 8 "extents" of a point are its coordinates' spreads, not 0)
    RT = make_RT(1.0, np.eye(3), [0, 0, 3])
    assert _iou(RT, [0, 0, 0], RT, [0, 0, 0], variant="per-axis") == 0.0
    assert _iou(RT, [0.5, 0, 0.5], RT, [0.5, 0, 0.5], variant="per-axis") == 0.0


def test_reference_quirk_of_shifted_cubes_hand_worked():
    # Min/max over x, y, z of each corner (reference order: +y face first, x, then z).
    # Box A (z in [2, 4]) per-corner ranges: 3 1 5 3 5 3 5 3 -> "volume" 10125;
    # box B (z in [3, 5]): 4 2 6 4 6 4 6 4 -> 110592; the overlaps equal A's ranges -> 10125.
    a, b = make_RT(1.0, np.eye(3), [0, 0, 3]), make_RT(1.0, np.eye(3), [0, 0, 4])
    assert _iou(a, [2, 2, 2], b, [2, 2, 2]) == pytest.approx(10125 / 110592, rel=1e-12)
    # a variant name made at run time (from a command line or a file: not the interned literal)
    assert _iou(a, [2, 2, 2], b, [2, 2, 2], variant="".join(["refer", "ence"])) == _iou(a, [2, 2, 2], b, [2, 2, 2])


def test_disjoint_boxes_give_zero():
    for x in (5.0, 1.1):                                   # far apart, and 0.1 apart along x
        a, b = make_RT(1.0, np.eye(3), [0, 0, 3]), make_RT(1.0, np.eye(3), [x, 0, 3])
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
    for name in ("corners", "volumetric"):            # before and after "per-axis" in order
        with pytest.raises(ValueError, match="variant"):
            _iou(RT, [1, 1, 1], RT, [1, 1, 1], variant=name)


@pytest.mark.parametrize("variant", ["reference", "per-axis"])
def test_mixed_symmetries_in_blocks_equal_one_pair_at_a_time(monkeypatch, variant):
    # plain, continuous and 2-, 3- and 4-fold pairs in one call, taken in blocks of 2 pairs: each
    # pair gets the IoU it gets alone
    rng = np.random.default_rng(4)
    n = 14
    RT_gt = np.array([make_RT(rng.uniform(0.1, 0.3), random_rotation(rng), rng.uniform(-0.1, 0.1, 3) + [0, 0, 1])
                      for _ in range(n)])
    RT_pred = np.array([make_RT(rng.uniform(0.1, 0.3), random_rotation(rng), RT[:3, 3] + rng.normal(0, 0.02, 3))
                        for RT in RT_gt])
    s_pred = np.array([random_extents(rng) for _ in range(n)])
    s_gt = s_pred * rng.uniform(0.8, 1.2, (n, 3))
    folds = np.array([1, 2, 3, 2, 4, 1, 3, 2, 4, 3, 2, 1, 4, 3])
    symmetric = np.zeros(n, bool)
    symmetric[[1, 5, 9, 11]] = True
    alone = [iou_3d(RT_pred[i:i + 1], s_pred[i:i + 1], RT_gt[i:i + 1], s_gt[i:i + 1], symmetric[i:i + 1],
                    variant, folds[i:i + 1])[0] for i in range(n)]
    monkeypatch.setattr(iou3d, "_CHUNK_PAIRS", 2)
    got = iou_3d(RT_pred, s_pred, RT_gt, s_gt, symmetric, variant, folds)
    np.testing.assert_array_equal(got, alone)
    assert len(set(np.round(alone, 9))) > n // 2 and min(alone) > 0      # pairs that differ
