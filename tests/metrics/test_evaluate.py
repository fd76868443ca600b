import numpy as np
import pytest

from metrics.iou3d import iou_3d
from metrics.evaluate import (DEFAULT_DEGREE_THRESHOLDS, DEFAULT_IOU_THRESHOLDS,
                              DEFAULT_SHIFT_THRESHOLDS, evaluate)
from nocs.errors import DataError
from nocs.pose import make_RT, rotation_x, rotation_y
from nocs.results_io import validate_result
from metrics.testing import random_results as fixtures
from metrics.testing import loop_oracle as oracle


def _check_against_oracle(results, variant, mode):
    res = evaluate(results, iou_variant=variant, pose_mode=mode)
    oi, op = oracle.evaluate(results, DEFAULT_IOU_THRESHOLDS, DEFAULT_DEGREE_THRESHOLDS,
                             DEFAULT_SHIFT_THRESHOLDS, variant=variant, pose_only=mode == "pose-only")
    assert res.iou_aps.shape == (8, 101) and res.pose_aps.shape == (8, 62, 32)
    np.testing.assert_array_equal(np.isnan(res.iou_aps), np.isnan(oi))
    np.testing.assert_array_equal(np.isnan(res.pose_aps), np.isnan(op))
    assert np.nanmax(np.abs(res.iou_aps - oi)) <= 1e-9
    assert np.nanmax(np.abs(res.pose_aps - op)) <= 1e-9


def test_fast_path_equals_the_oracle_on_300_random_images():
    rng = np.random.default_rng(11)
    results = [validate_result(r, "x") for r in fixtures.random_results(rng, 300)]
    _check_against_oracle(results, "reference", "pose-only")


@pytest.mark.parametrize("variant,mode", [("per-axis", "pose-only"), ("reference", "with-detection"),
                                          ("per-axis", "with-detection")])
def test_fast_path_equals_the_oracle_other_settings(variant, mode):
    rng = np.random.default_rng(12)
    results = [validate_result(r, "x") for r in fixtures.random_results(rng, 80)]
    _check_against_oracle(results, variant, mode)


def _image(gt, pred):
    """gt: [(cls, RT, extents, hv)], pred: [(cls, RT, extents, score)] -> result dict."""
    return {
        "image_id": 0, "image_path": "x",
        "gt_class_ids": np.array([g[0] for g in gt], dtype=int),
        "gt_bboxes": np.zeros((len(gt), 4)), "gt_RTs": np.array([g[1] for g in gt]).reshape(-1, 4, 4),
        "gt_scales": np.array([g[2] for g in gt], dtype=float).reshape(-1, 3),
        "gt_handle_visibility": np.array([g[3] for g in gt], dtype=int),
        "pred_class_ids": np.array([p[0] for p in pred], dtype=int),
        "pred_bboxes": np.zeros((len(pred), 4)),
        "pred_RTs": np.array([p[1] for p in pred]).reshape(-1, 4, 4),
        "pred_scales": np.array([p[2] for p in pred], dtype=float).reshape(-1, 3),
        "pred_scores": np.array([p[3] for p in pred], dtype=float),
    }


EXT = [0.4, 0.8, 0.45]
RT_A = make_RT(0.2, rotation_x(0.3), [0.0, 0.0, 1.0])
RT_B = make_RT(0.2, np.eye(3), [0.3, 0.1, 1.2])


def test_perfect_predictions_score_one():
    img = _image([(1, RT_A, EXT, 1), (3, RT_B, EXT, 1)], [(1, RT_A, EXT, 0.9), (3, RT_B, EXT, 0.8)])
    res = evaluate([img])
    assert res.headline("3D50", 1) == pytest.approx(1.0) and res.headline("3D75", 3) == pytest.approx(1.0)
    assert res.headline("5°2cm", 1) == pytest.approx(1.0)
    # classes without GT and predictions give 0, so the mean over six classes is 2/6
    assert res.headline("3D50") == pytest.approx(2 / 6)


def test_empty_images_change_nothing_and_only_gt_or_only_pred_images_count():
    img = _image([(1, RT_A, EXT, 1)], [(1, RT_A, EXT, 0.9)])
    empty = _image([], [])
    base = evaluate([img])
    np.testing.assert_array_equal(evaluate([img, empty]).iou_aps, base.iou_aps)
    only_gt = evaluate([img, _image([(1, RT_B, EXT, 1)], [])])
    assert only_gt.headline("3D50", 1) == pytest.approx(0.5)
    only_pred = evaluate([_image([], [(1, RT_B, EXT, 0.95)]), img])
    assert only_pred.headline("3D50", 1) == pytest.approx(0.5)      # an FP ranked first


def test_iou_prefilter_of_pose_only_versus_with_detection():
    far = make_RT(0.2, rotation_x(0.3), [0.0, 0.0, 3.5])                # 2.5 m away
    img = _image([(1, RT_A, EXT, 1), (1, RT_B, EXT, 1)],
                 [(1, RT_A, EXT, 0.9), (1, far, EXT, 0.8)])
    pose_only = evaluate([img])
    assert pose_only.counts.loc["bottle", "n_gt_pose"] == 1
    assert pose_only.pose_aps[1, -1, -1] == pytest.approx(1.0)
    detection = evaluate([img], pose_mode="with-detection")
    assert detection.pose_aps[1, -1, -1] == pytest.approx(0.5)


def test_mug_handle_rule():
    turned = make_RT(0.2, rotation_x(0.3) @ rotation_y(np.pi / 2), [0.0, 0.0, 1.0])
    for hv, expect in ((0, 1.0), (1, 0.0)):
        res = evaluate([_image([(6, RT_A, EXT, hv)], [(6, turned, EXT, 0.9)])])
        assert res.headline("5°5cm", 6) == pytest.approx(expect)
        assert res.iou_aps[6, 90] == pytest.approx(expect)


def test_wrong_class_is_a_false_positive_and_a_miss():
    res = evaluate([_image([(1, RT_A, EXT, 1)], [(4, RT_A, EXT, 0.9)])])
    assert res.headline("3D25", 1) == 0.0
    assert np.isnan(res.headline("3D25", 4))     # predictions but no GT: NaN (reference)
    assert np.isnan(res.headline("3D25"))        # and so is the mean


def test_class_selection():
    img = _image([(1, RT_A, EXT, 1), (3, RT_B, EXT, 1)], [(1, RT_A, EXT, 0.9)])
    res = evaluate([img], classes=["bottle", 3])
    assert res.classes == (1, 3)
    assert np.isnan(res.iou_aps[2]).all()
    assert res.headline("3D50") == pytest.approx(0.5)
    assert list(res.summary().index) == ["bottle", "camera", "mean"]
    with pytest.raises(ValueError, match="unknown"):
        evaluate([img], classes=["teapot"])


def test_summary_is_in_percent_with_the_headline_columns():
    img = _image([(1, RT_A, EXT, 1)], [(1, RT_A, EXT, 0.9)])
    s = evaluate([img]).summary()
    assert list(s.columns) == ["3D25", "3D50", "3D75", "5°2cm", "5°5cm", "5°10cm", "10°2cm",
                               "10°5cm", "10°10cm", "5°", "10°", "2cm", "10cm"]
    assert s.loc["bottle", "10°10cm"] == pytest.approx(100.0)


def test_rotation_only_and_translation_only_headlines():
    """'10°' ignores translation (up to the appended 100 cm), '10cm' ignores rotation."""
    R = rotation_x(0.3)
    far = make_RT(0.2, R @ rotation_x(np.deg2rad(7)), [0.0, 0.0, 1.3])         # 7°, 30 cm
    turned = make_RT(0.2, R @ rotation_x(np.deg2rad(90)), [0.03, 0.0, 1.0])    # 90°, 3 cm
    res = evaluate([_image([(3, RT_A, EXT, 1)], [(3, far, EXT, 0.9)]),
                    _image([(5, RT_A, EXT, 1)], [(5, turned, EXT, 0.9)])], pose_mode="with-detection")
    camera, laptop = 3, 5
    assert res.headline("10°", camera) == 1.0 and res.headline("5°", camera) == 0.0
    assert res.headline("10°10cm", camera) == 0.0 and res.headline("10cm", camera) == 0.0
    assert res.headline("10cm", laptop) == 1.0 and res.headline("2cm", laptop) == 0.0
    assert res.headline("10°", laptop) == 0.0
    assert res.headline("10°", camera) == res.pose_aps[camera, 10, -1]
    no_rot = evaluate([_image([(3, RT_A, EXT, 1)], [(3, far, EXT, 0.9)])], degree_thresholds=[5])
    assert np.isnan(no_rot.headline("10°")) and "10°" not in no_rot.summary().columns


def test_bad_and_empty_input(tmp_path):
    img = _image([(1, RT_A, EXT, 1)], [(1, RT_A, EXT, 0.9)])
    bad = dict(img, pred_scores=np.array([0.1, 0.2]))
    with pytest.raises(DataError, match=r"results\[1\].*pred_scores"):
        evaluate([img, bad])
    res = evaluate([img, bad], skip_bad=True)
    assert res.n_images == 1 and len(res.skipped) == 1
    with pytest.raises(DataError, match="no result files"):
        evaluate([])
    with pytest.raises(DataError, match="not found"):
        evaluate([tmp_path / "missing.pkl"])


def _scaled_pred_with_iou_in(lo, hi):
    """A camera (class 3, not symmetric) prediction: RT_A scaled by k so that its float64 3D IoU
    with the GT RT_A lies in (lo, hi] (bisection on k; the IoU falls as k grows) -> (RT, IoU)."""
    k_lo, k_hi = 1.0, 3.0
    for _ in range(200):
        k = (k_lo + k_hi) / 2
        RT = make_RT(0.2 * k, rotation_x(0.3), [0.0, 0.0, 1.0])
        iou = iou_3d(RT[None], [EXT], RT_A[None], [EXT], [False])[0]
        if lo < iou <= hi:
            return RT, iou
        k_lo, k_hi = (k, k_hi) if iou > hi else (k_lo, k)
    raise AssertionError(f"no scale gives an IoU in ({lo}, {hi}]")


def test_ious_are_rounded_to_float32_before_matching_as_the_reference_does():
    # The reference stores IoUs in a float32 array and matches at IoU > threshold (float64
    # thresholds). Just above 0.5, a float64 IoU that rounds to float32 0.5 is not a match ...
    thr = DEFAULT_IOU_THRESHOLDS
    assert thr[50] == 0.5 and thr[60] == 0.6 and float(np.float32(0.6)) > 0.6
    RT, iou = _scaled_pred_with_iou_in(0.5, 0.5 + 2.0 ** -26)
    assert iou > 0.5 and float(np.float32(iou)) == 0.5
    res = evaluate([_image([(3, RT_A, EXT, 1)], [(3, RT, EXT, 0.9)])])
    assert res.iou_aps[3, 49] == 1.0 and res.iou_aps[3, 50] == 0.0
    # ... and just at or below 0.6, one that rounds up to float32(0.6) > 0.6 is one.
    RT, iou = _scaled_pred_with_iou_in(float(np.float32(0.6)) - 2.0 ** -25, 0.6)
    assert iou <= 0.6 and float(np.float32(iou)) > 0.6
    res = evaluate([_image([(3, RT_A, EXT, 1)], [(3, RT, EXT, 0.9)])])
    assert res.iou_aps[3, 60] == 1.0 and res.iou_aps[3, 61] == 0.0
