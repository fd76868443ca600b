"""The default score threshold a checkpoint carries: `extra.min_score` (fpc-infer drops detections
scored below it where `--set min_score` is not given, except in scored `--dataset` runs:
fastposecnn.config.checkpoint_decode), and `extra.min_score_source`, one line saying where it
came from.

fpc-train chooses it at each validation of the pose stage: the F1-best threshold on the
validation set (data.val; metrics.detection_recall.f1_best_threshold: each detection finds at
most one visible object of its class at 2D box IoU >= 0.3; the threshold whose kept detections
have the highest F1 of precision and recall, the maximum of the F1-confidence curve that
detection tool kits such as Ultralytics YOLO report). Its checkpoints carry the latest
validation's choice. Without one (no validation set, no validation of the pose stage yet, or no
detection that finds an object) they carry SAFE_MIN_SCORE, and the source says why.
scripts/ship_checkpoint.py --min-score sets it by hand (benchmarks/bench_photos.py).
"""

from __future__ import annotations

from typing import Any

SAFE_MIN_SCORE = 0.5
"""Without a validation choice: a detection kept only where its pixels' mean class probability
is at least 0.5, the object more likely than the background (detectron2's demo default)."""

RULE = ("the F1-best score threshold on the validation set (data.val) at its latest validation "
        "of the pose stage (detections matched to objects at 2D box IoU >= 0.3)")

VALIDATION_KEYS = ("min_score", "min_score_f1", "min_score_precision", "min_score_recall")
"""The keys of a validation row (fastposecnn.training.validate) that hold its F1-best threshold."""


def rule_line(has_val: bool) -> str:
    """The one line saying how a run's checkpoints get their extra.min_score (log and run.json)."""
    head = "checkpoints' default score threshold (extra.min_score, fpc-infer's default)"
    if has_val:
        return f"{head}: {RULE}; the safe default {SAFE_MIN_SCORE:g} until one is chosen"
    return f"{head}: the safe default {SAFE_MIN_SCORE:g} (no validation set: data.val is null)"


def safe_default(reason: str) -> dict[str, Any]:
    """{"value", "source"} of SAFE_MIN_SCORE, the source saying why."""
    return {"value": SAFE_MIN_SCORE, "source": f"the safe default {SAFE_MIN_SCORE:g} ({reason})"}


def from_validation(row: dict[str, Any], step: int, views: str) -> dict[str, Any]:
    """{"value", "source"} of a validation row at `step` over `views` (e.g. the folder): its
    F1-best threshold, or the safe default where the row holds none."""
    if row.get("min_score") is None:
        return safe_default(f"the validation at step {step}: no detection found an object")
    return {"value": float(row["min_score"]),
            "source": f"F1-best on the validation set {views} at step {step}: F1 {row['min_score_f1']:.3f}, "
                      f"precision {row['min_score_precision']:.3f}, recall {row['min_score_recall']:.3f}"}


def set_by_hand(value: float, how: str) -> dict[str, Any]:
    """{"value", "source"} of a threshold given by hand (`how`: the command and flag)."""
    return {"value": float(value), "source": f"set by {how}"}


def with_min_score(extra: dict[str, Any], choice: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint's extra dict with `choice` ({"value", "source"}) as min_score, min_score_source."""
    return {**extra, "min_score": choice["value"], "min_score_source": choice["source"]}
