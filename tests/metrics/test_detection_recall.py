"""metrics.detection_recall on hand-made views: class, IoU >= 0.3, one object per detection,
score threshold, false detections."""

import numpy as np
import pytest

from metrics.detection_recall import box_iou_2d, detection_counts, view_detection_counts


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
