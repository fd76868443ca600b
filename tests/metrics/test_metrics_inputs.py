"""fpc-metrics eval inputs: a result file reached twice is refused (it would be counted twice),
threshold lists that would exhaust memory are refused before any work, and a class without ground
truth is scored exactly as the NOCS reference scores it (and said so in a warning)."""

import os
import pickle

import numpy as np
import pytest

from clitools import assert_one_line_error, run_cli, snapshot
from metrics.evaluate import evaluate
from metrics.testing import random_results as fixtures


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    folder = tmp_path_factory.mktemp("inputs") / "results"
    folder.mkdir()
    for r in fixtures.random_results(np.random.default_rng(3), 6):
        with open(folder / f"results_{r['image_id']:04d}.pkl", "wb") as f:
            pickle.dump(r, f)
    return folder


def test_the_same_results_twice_are_refused_however_they_are_reached(results, tmp_path):
    os.symlink(results, tmp_path / "again")
    before = snapshot(results)
    first = sorted(os.listdir(results))[0]
    for second in (results, tmp_path / "again", results / first, str(results) + "/./"):
        proc = run_cli("fpc-metrics", "eval", results, second, "--out", tmp_path / "o", "--no-plots")
        assert_one_line_error(proc, first, "the same file as", "counted twice")
        assert not (tmp_path / "o").exists() and snapshot(results) == before


def test_threshold_lists_that_would_exhaust_memory_are_refused_first(results, tmp_path):
    for flag, text in (("--shifts", "0:1e9:1e-9"), ("--degrees", "0:100000:1"), ("--iou-thresholds", "0:1:1e-12")):
        proc = run_cli("fpc-metrics", "eval", results, "--out", tmp_path / "o", flag, text)
        assert_one_line_error(proc, flag, text, "at most 10,000")
    assert not (tmp_path / "o").exists()


def _without_gt_of(results, class_id):
    out = []
    for r in results:
        keep = np.asarray(r["gt_class_ids"]) != class_id
        out.append({k: (np.asarray(v)[keep] if k.startswith("gt_") else v) for k, v in r.items()})
    return out


def test_a_class_without_ground_truth_is_scored_as_the_reference_does():
    """NOCS_CVPR2019 utils.compute_degree_cm_mAP: a class with predictions and no GT has 3D AP
    0/0 = NaN, so the np.mean over the six rows is NaN; its pose-only predictions are all dropped by
    the IoU-0.1 pre-filter, AP 0, and the pose mean is the six-class mean with that 0."""
    results = _without_gt_of(fixtures.random_results(np.random.default_rng(0), 30), 6)
    assert sum((np.asarray(r["pred_class_ids"]) == 6).sum() for r in results) > 0
    res = evaluate(results)
    assert np.isnan(res.iou_aps[6]).all() and np.isnan(res.iou_aps[-1]).all()
    assert (res.pose_aps[6] == 0).all()
    np.testing.assert_array_equal(res.pose_aps[-1], np.mean(res.pose_aps[1:7], axis=0))
    assert res.counts.loc["mug", "n_gt"] == 0
    detect = evaluate(results, pose_mode="with-detection")
    assert np.isnan(detect.pose_aps[6]).all() and np.isnan(detect.pose_aps[-1]).all()
    # the other classes' rows do not move; --classes without it gives the means over the others
    full = evaluate(fixtures.random_results(np.random.default_rng(0), 30))
    np.testing.assert_array_equal(res.iou_aps[1:6], full.iou_aps[1:6])
    five = evaluate(results, classes=[1, 2, 3, 4, 5])
    np.testing.assert_array_equal(five.iou_aps[-1], np.mean(res.iou_aps[1:6], axis=0))


def test_eval_says_which_class_has_no_ground_truth(tmp_path):
    folder = tmp_path / "r"
    folder.mkdir()
    for r in _without_gt_of(fixtures.random_results(np.random.default_rng(0), 8), 6):
        with open(folder / f"results_{r['image_id']:04d}.pkl", "wb") as f:
            pickle.dump(r, f)
    proc = run_cli("fpc-metrics", "eval", folder, "--out", tmp_path / "o", "--no-plots")
    assert proc.returncode == 0, proc.stderr[-2000:]
    warnings = [l for l in proc.stderr.splitlines() if l.startswith("warning: class")]
    assert len(warnings) == 1 and "mug has no ground truth" in warnings[0] and "NOCS reference" in warnings[0]
