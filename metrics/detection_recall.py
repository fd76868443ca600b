"""Detection counts in 2D: the recall of visible objects and the false detections per view.

A visible object (a ground-truth instance of the result) is found when a detection of its class,
scored at least `min_score`, overlaps its 2D box with IoU >= `min_iou` (0.3); each detection finds
at most one object, detections taken by descending score (score_order's ties), each taking the
unfound object of its class it overlaps most. A detection that finds none is a false detection.
Boxes are NOCS's [y1 x1 y2 x2] in pixels (y2, x2 exclusive, as the labels' boxes).

A score threshold keeps a prefix of each view's score order, so what a kept detection finds does
not depend on the threshold: `f1_best_threshold` reads the whole precision / recall curve over
thresholds from one matching.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from metrics.ap import score_order
from nocs.type_aliases import Array, ArrayLike

MIN_BOX_IOU = 0.3


def box_iou_2d(a: ArrayLike, b: ArrayLike) -> Array:
    """(N, 4) and (M, 4) boxes [y1 x1 y2 x2] -> (N, M) float64 IoU of their areas (0 where a box
    has no area)."""
    a, b = np.asarray(a, np.float64).reshape(-1, 4), np.asarray(b, np.float64).reshape(-1, 4)
    top, left = np.maximum(a[:, None, 0], b[None, :, 0]), np.maximum(a[:, None, 1], b[None, :, 1])
    bottom, right = np.minimum(a[:, None, 2], b[None, :, 2]), np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(bottom - top, 0, None) * np.clip(right - left, 0, None)
    area_a = np.clip(a[:, 2] - a[:, 0], 0, None) * np.clip(a[:, 3] - a[:, 1], 0, None)
    area_b = np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


@dataclass(frozen=True)
class DetectionCounts:
    """Counts over some views: visible objects, those found, detections, false detections."""

    views: int
    visible: int
    found: int
    detections: int
    false: int

    def __add__(self, other: DetectionCounts) -> DetectionCounts:
        return DetectionCounts(self.views + other.views, self.visible + other.visible,
                               self.found + other.found, self.detections + other.detections,
                               self.false + other.false)

    @property
    def recall(self) -> float:
        """found / visible (NaN without visible objects)."""
        return self.found / self.visible if self.visible else float("nan")

    @property
    def detections_per_view(self) -> float:
        return self.detections / self.views if self.views else float("nan")

    @property
    def false_per_view(self) -> float:
        return self.false / self.views if self.views else float("nan")


def detection_hits(gt_class_ids: ArrayLike, gt_bboxes: ArrayLike, pred_class_ids: ArrayLike,
                   pred_scores: ArrayLike, pred_bboxes: ArrayLike, min_iou: float = MIN_BOX_IOU) -> Array:
    """(M,) bool of one view: whether each detection finds a visible object (the module's
    matching); gt_class_ids (N,), gt_bboxes (N, 4); pred_class_ids (M,), pred_scores (M,),
    pred_bboxes (M, 4)."""
    gt_cls = np.asarray(gt_class_ids).reshape(-1)
    pred_cls, scores = np.asarray(pred_class_ids).reshape(-1), np.asarray(pred_scores, np.float64).reshape(-1)
    iou = box_iou_2d(np.asarray(pred_bboxes).reshape(-1, 4), gt_bboxes)       # (M, N)
    iou = np.where(pred_cls[:, None] == gt_cls[None, :], iou, -1.0)
    found = np.zeros(len(gt_cls), bool)
    hits = np.zeros(len(scores), bool)
    for p in score_order(scores):
        candidates = np.where(found, -1.0, iou[p])
        best = int(np.argmax(candidates)) if len(gt_cls) else -1
        if best >= 0 and candidates[best] >= min_iou:
            found[best] = hits[p] = True
    return hits


def view_detection_counts(gt_class_ids: ArrayLike, gt_bboxes: ArrayLike, pred_class_ids: ArrayLike,
                          pred_scores: ArrayLike, pred_bboxes: ArrayLike, min_score: float = 0.0,
                          min_iou: float = MIN_BOX_IOU) -> DetectionCounts:
    """DetectionCounts of one view: gt_class_ids (N,), gt_bboxes (N, 4); pred_class_ids (M,),
    pred_scores (M,), pred_bboxes (M, 4); detections below min_score are left out."""
    scores = np.asarray(pred_scores, np.float64).reshape(-1)
    keep = scores >= min_score
    hits = detection_hits(gt_class_ids, gt_bboxes, np.asarray(pred_class_ids).reshape(-1)[keep], scores[keep],
                          np.asarray(pred_bboxes).reshape(-1, 4)[keep], min_iou)
    n_gt = len(np.asarray(gt_class_ids).reshape(-1))
    return DetectionCounts(1, n_gt, int(hits.sum()), len(hits), int((~hits).sum()))


def detection_counts(results: Iterable[Mapping[str, Any]], min_score: float = 0.0,
                     min_iou: float = MIN_BOX_IOU) -> DetectionCounts:
    """DetectionCounts summed over NOCS result dicts (nocs.results_io), one view each."""
    total = DetectionCounts(0, 0, 0, 0, 0)
    for r in results:
        total = total + view_detection_counts(r["gt_class_ids"], r["gt_bboxes"], r["pred_class_ids"],
                                              r["pred_scores"], r["pred_bboxes"], min_score, min_iou)
    return total


@dataclass(frozen=True)
class ScoreThreshold:
    """A score threshold and what the detections it keeps (score >= threshold) give over some
    views: F1, precision, recall (fractions), detections kept, objects found and visible."""

    threshold: float
    f1: float
    precision: float
    recall: float
    detections: int
    found: int
    visible: int
    views: int


def f1_best_threshold(results: Iterable[Mapping[str, Any]],
                      min_iou: float = MIN_BOX_IOU) -> ScoreThreshold | None:
    """The F1-best score threshold over NOCS result dicts (one view each): of the thresholds that
    keep the detections scored at least one detection's score, the one whose kept detections have
    the highest F1 = 2 precision recall / (precision + recall) (the maximum of the F1-confidence
    curve); on ties the highest such threshold (fewest detections). None where no detection finds
    an object (or there is none)."""
    scores, hits, visible, views = [], [], 0, 0
    for r in results:
        views += 1
        visible += len(np.asarray(r["gt_class_ids"]).reshape(-1))
        scores.append(np.asarray(r["pred_scores"], np.float64).reshape(-1))
        hits.append(detection_hits(r["gt_class_ids"], r["gt_bboxes"], r["pred_class_ids"], r["pred_scores"],
                                   r["pred_bboxes"], min_iou))
    all_scores = np.concatenate(scores) if scores else np.zeros(0)
    all_hits = np.concatenate(hits) if hits else np.zeros(0, bool)
    if not all_hits.any():
        return None
    order = score_order(all_scores)
    s, found = all_scores[order], np.cumsum(all_hits[order])
    ends = np.nonzero(np.r_[s[1:] != s[:-1], True])[0]      # cut after the last of equal scores
    kept = ends + 1
    f1 = 2.0 * found[ends] / (visible + kept)
    best = int(np.argmax(f1))                                # first maximum: the highest threshold
    n, k = int(kept[best]), int(found[ends[best]])
    return ScoreThreshold(float(s[ends[best]]), float(f1[best]), k / n, k / visible, n, k, visible, views)
