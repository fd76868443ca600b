"""metrics.detection_recall on hand-made views: class, IoU >= 0.3, one object per detection,
score threshold, false detections."""

import numpy as np
import pytest

from metrics.detection_recall import box_iou_2d, detection_counts, f1_best_threshold, view_detection_counts


def test_box_iou_of_hand_made_boxes():
    a = [[0, 0, 10, 10]]
    np.testing.assert_allclose(box_iou_2d(a, [[0, 0, 10, 10], [0, 5, 10, 15], [20, 20, 30, 30], [0, 0, 0, 5]]),
                               [[1.0, 50 / 150, 0.0, 0.0]])


def test_right_class_and_enough_overlap_find_an_object():
    gt_cls, gt_box = [1, 2], [[0, 0, 10, 10], [50, 50, 60, 60]]
    # a bottle on the bottle (IoU 1/3 >= 0.3), a bowl on the bottle (wrong class), a bowl off the bowl (IoU 0.14)
    c = view_detection_counts(gt_cls, gt_box, [1, 2, 2], [0.9, 0.8, 0.7],
                              [[0, 0, 10, 30], [0, 0, 10, 10], [50, 57.5, 60, 67.5]])
    assert (c.views, c.visible, c.found, c.detections, c.false) == (1, 2, 1, 3, 2)
    assert c.recall == 0.5 and c.false_per_view == 2


def test_iou_just_below_the_threshold_does_not_count():
    c = view_detection_counts([1], [[0, 0, 10, 10]], [1], [0.9], [[0, 0, 10, 36]])
    assert box_iou_2d([[0, 0, 10, 10]], [[0, 0, 10, 36]])[0, 0] < 0.3
    assert c.found == 0 and c.false == 1


def test_one_detection_finds_one_object_and_duplicates_are_false():
    gt = [[0, 0, 10, 10], [0, 2, 10, 12]]                    # two mugs side by side
    c = view_detection_counts([6, 6], gt, [6, 6, 6], [0.9, 0.8, 0.7],
                              [[0, 1, 10, 11], [0, 1, 10, 11], [0, 1, 10, 11]])
    assert (c.found, c.false) == (2, 1)                      # the third is a duplicate


def test_the_score_threshold_leaves_low_scored_detections_out():
    args = ([3], [[0, 0, 10, 10]], [3, 3], [0.5, 0.9], [[0, 0, 10, 10], [40, 40, 50, 50]])
    at_zero, at_07 = view_detection_counts(*args, min_score=0.0), view_detection_counts(*args, min_score=0.7)
    assert (at_zero.found, at_zero.false, at_zero.detections) == (1, 1, 2)
    assert (at_07.found, at_07.false, at_07.detections) == (0, 1, 1)


def test_counts_add_over_views_and_empty_views_count():
    empty = {"gt_class_ids": np.zeros(0, int), "gt_bboxes": np.zeros((0, 4)), "pred_class_ids": np.array([2]),
             "pred_scores": np.array([0.8]), "pred_bboxes": np.array([[0, 0, 5, 5]])}
    hit = {"gt_class_ids": np.array([2]), "gt_bboxes": np.array([[0, 0, 5, 5]]), "pred_class_ids": np.zeros(0, int),
           "pred_scores": np.zeros(0), "pred_bboxes": np.zeros((0, 4))}
    total = detection_counts([empty, hit])
    assert (total.views, total.visible, total.found, total.detections, total.false) == (2, 1, 0, 1, 1)
    assert total.detections_per_view == 0.5 and total.recall == 0.0
    assert np.isnan(detection_counts([empty]).recall)
    with pytest.raises(KeyError):
        detection_counts([{"gt_class_ids": [1]}])


def _view(gt_cls, gt_boxes, preds):
    """A result dict of one view; preds: [(class, score, box)]."""
    return {"gt_class_ids": np.array(gt_cls, int), "gt_bboxes": np.array(gt_boxes, float).reshape(-1, 4),
            "pred_class_ids": np.array([p[0] for p in preds], int),
            "pred_scores": np.array([p[1] for p in preds], float),
            "pred_bboxes": np.array([p[2] for p in preds], float).reshape(-1, 4)}


A, B, C, OFF = [0, 0, 10, 10], [20, 20, 30, 30], [40, 40, 50, 50], [70, 70, 80, 80]


def test_the_f1_best_threshold_is_the_cut_of_highest_f1():
    """Descending: .9 finds A, .8 false, .6 finds B, .5 false, .3 false (3 objects): F1 at the cuts
    .5 .4 .667 .571 .5 -> threshold .6 (2 of 3 kept detections find 2 of 3 objects); the counts
    at that threshold agree."""
    results = [_view([1, 1], [A, B], [(1, 0.9, A), (1, 0.8, OFF), (1, 0.6, B)]),
               _view([2], [C], [(2, 0.5, OFF), (2, 0.3, OFF)])]
    best = f1_best_threshold(results)
    assert (best.threshold, best.detections, best.found, best.visible, best.views) == (0.6, 3, 2, 3, 2)
    assert best.f1 == pytest.approx(2 / 3) and best.precision == pytest.approx(2 / 3) and best.recall == pytest.approx(2 / 3)
    at = detection_counts(results, best.threshold)
    assert (at.detections, at.found) == (best.detections, best.found)
    # a hit low down wins once it lifts F1 above: .3 now finds C -> F1 .75 at .3
    results[1]["pred_bboxes"][1] = C
    assert f1_best_threshold(results).threshold == 0.3 and f1_best_threshold(results).recall == 1.0


def test_f1_ties_take_the_highest_threshold_and_equal_scores_are_cut_together():
    tie = [_view([1, 1], [A, B], [(1, 0.9, A), (1, 0.8, OFF), (1, 0.7, OFF), (1, 0.6, B)])]
    best = f1_best_threshold(tie)                  # F1 2/3 at .9 and at .6
    assert best.threshold == 0.9 and best.detections == 1
    equal = [_view([1], [A], [(1, 0.8, OFF), (1, 0.8, A)])]   # one cut keeps both or neither
    best = f1_best_threshold(equal)
    assert (best.threshold, best.detections, best.found) == (0.8, 2, 1)


def test_no_detection_finding_an_object_gives_no_threshold():
    assert f1_best_threshold([_view([1], [A], [(2, 0.9, A), (1, 0.8, OFF)])]) is None
    assert f1_best_threshold([_view([], [], [(1, 0.9, A)])]) is None
    assert f1_best_threshold([]) is None
