"""N-fold symmetry about y (a category table's integer symmetry) against brute-force references,
and the evaluation of results that carry their own category table."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from metrics.evaluate import evaluate
from metrics.iou3d import iou_3d
from metrics.pose_errors import pose_errors
from metrics.testing.random_results import random_extents, random_rotation
from nocs import categories
from nocs.errors import DataError
from nocs.pose import make_RT, rotation_y
from nocs.results_io import gt_fields, result_record

OWN = categories.table_from_entries([{"name": "box", "symmetry": 2},
                                     {"name": "cup", "symmetry": "continuous", "handle": True},
                                     {"name": "drill", "symmetry": "none"},
                                     {"name": "nut", "symmetry": 6}], "test")


def _pairs(rng, n):
    """n (pred, gt) RT pairs: the GT random, the prediction near a random turn about y of it."""
    RT_gt, RT_pred = [], []
    for _ in range(n):
        R = random_rotation(rng)
        t = rng.uniform(-0.2, 0.2, 3) + [0, 0, 1]
        RT_gt.append(make_RT(rng.uniform(0.1, 0.3), R, t))
        turn = rotation_y(rng.uniform(0, 2 * np.pi)) @ Rotation.from_rotvec(rng.normal(0, 0.2, 3)).as_matrix()
        RT_pred.append(make_RT(rng.uniform(0.1, 0.3), R @ turn, t + rng.normal(0, 0.02, 3)))
    return np.array(RT_pred), np.array(RT_gt)


def _brute_force_deg(RT_pred, RT_gt, n_fold):
    """Smallest geodesic angle (scipy) between the prediction and the GT turned by each of its
    n_fold symmetries about its y axis, pair by pair."""
    out = []
    for P, G in zip(RT_pred, RT_gt):
        R1 = P[:3, :3] / np.cbrt(np.linalg.det(P[:3, :3]))
        R2 = G[:3, :3] / np.cbrt(np.linalg.det(G[:3, :3]))
        turns = [Rotation.from_rotvec([0, 2 * np.pi * k / n_fold, 0]).as_matrix() for k in range(n_fold)]
        out.append(min(np.rad2deg(Rotation.from_matrix(R1 @ (R2 @ S).T).magnitude()) for S in turns))
    return np.array(out)


@pytest.mark.parametrize("n_fold", [2, 3, 4, 6])
def test_n_fold_rotation_error_equals_brute_force(n_fold):
    RT_pred, RT_gt = _pairs(np.random.default_rng(n_fold), 200)
    deg, cm = pose_errors(RT_pred, RT_gt, np.zeros(200, bool), np.full(200, n_fold))
    np.testing.assert_allclose(deg, _brute_force_deg(RT_pred, RT_gt, n_fold), atol=1e-6)
    plain, plain_cm = pose_errors(RT_pred, RT_gt, np.zeros(200, bool))
    assert np.all(deg <= plain + 1e-9) and np.any(deg < plain - 1)   # the symmetry helps somewhere
    np.testing.assert_array_equal(cm, plain_cm)


def test_mixed_folds_and_continuous_in_one_call():
    RT_pred, RT_gt = _pairs(np.random.default_rng(7), 90)
    folds = np.repeat([1, 2, 4], 30)
    symmetric = np.zeros(90, bool)
    symmetric[::7] = True                                   # continuous wins over a fold
    deg, _ = pose_errors(RT_pred, RT_gt, symmetric, folds)
    for n in (1, 2, 4):
        rows = (folds == n) & ~symmetric
        np.testing.assert_allclose(deg[rows], _brute_force_deg(RT_pred[rows], RT_gt[rows], n), atol=1e-6)
    np.testing.assert_allclose(deg[symmetric], pose_errors(RT_pred[symmetric], RT_gt[symmetric],
                                                          np.ones(symmetric.sum(), bool))[0])


@pytest.mark.parametrize("variant", ["reference", "per-axis"])
def test_n_fold_iou_is_the_best_over_the_turns_of_the_prediction(variant):
    rng = np.random.default_rng(11)
    RT_pred, RT_gt = _pairs(rng, 120)
    s_pred = np.array([random_extents(rng) for _ in range(120)])
    s_gt = s_pred * rng.uniform(0.9, 1.1, (120, 3))
    no = np.zeros(120, bool)
    for n_fold in (2, 4):
        got = iou_3d(RT_pred, s_pred, RT_gt, s_gt, no, variant, np.full(120, n_fold))
        turned = [iou_3d(RT_pred @ np.diag([1, 1, 1, 1.0]) @ _turn4(2 * np.pi * k / n_fold), s_pred, RT_gt, s_gt,
                         no, variant) for k in range(n_fold)]
        np.testing.assert_allclose(got, np.max(turned, axis=0), atol=1e-12)
        assert np.all(got >= turned[0] - 1e-12)


def _turn4(angle):
    T = np.eye(4)
    T[:3, :3] = rotation_y(angle)
    return T


def _box_image(table, class_id, turn_rad, handle_visible=1):
    """One image: one GT of class_id, one prediction = the GT turned about its y axis."""
    R = random_rotation(np.random.default_rng(class_id))
    t = np.array([0.0, 0.0, 1.0])
    gt = gt_fields([class_id], [[0, 0, 10, 10]], [0.2], [R], [t], [[0.6, 0.3, 0.74]], [handle_visible])
    pred = {"class_ids": [class_id], "bboxes": [[0, 0, 10, 10]], "scores": [0.9],
            "RTs": [make_RT(0.2, R @ rotation_y(turn_rad), t)], "extents": [[0.6, 0.3, 0.74]]}
    return result_record(f"img{class_id}", "x.png", gt, pred, table)


def test_evaluation_takes_the_symmetries_of_the_table_the_results_carry():
    half = np.pi                                            # a half turn about y
    results = [_box_image(OWN, 1, half), _box_image(OWN, 2, np.pi / 2, handle_visible=0),
               _box_image(OWN, 3, half), _box_image(OWN, 4, np.pi / 3)]
    ev = evaluate(results)
    table = ev.summary()
    assert list(table.index) == ["box", "cup", "drill", "nut", "mean"]
    assert table.loc["box", "5°5cm"] == 100                 # 2-fold: a half turn is no error
    assert table.loc["cup", "5°5cm"] == 100                 # handle hidden: continuous
    assert table.loc["drill", "5°5cm"] == 0                 # no symmetry: 180 degrees off
    assert table.loc["nut", "5°5cm"] == 100                 # 6-fold: 60 degrees is a symmetry
    assert table.loc["box", "3D50"] == 100                  # the turned prediction's box is kept
    assert ev.iou_aps.shape[0] == OWN.num_classes + 2
    shown = evaluate([_box_image(OWN, 2, np.pi / 2, handle_visible=1)]).summary()
    assert shown.loc["cup", "10°"] == 0                     # handle visible: no symmetry
    assert evaluate(results, classes=["drill"]).summary().index.tolist() == ["drill", "mean"]


def test_results_of_two_tables_are_refused():
    with pytest.raises(DataError, match="two category tables"):
        evaluate([_box_image(OWN, 1, 0.0), _box_image(categories.NOCS, 1, 0.0)])


def test_nocs_results_carry_no_table_and_an_unknown_id_of_the_table_is_refused():
    assert "categories" not in _box_image(categories.NOCS, 6, 0.0)
    bad = _box_image(OWN, 4, 0.0)
    bad["pred_class_ids"] = np.array([5])
    with pytest.raises(DataError, match="unknown class id 5"):
        evaluate([bad])
