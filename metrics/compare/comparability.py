"""Whether a number can be set against a run's: same kind of AP, 3D IoU variant, pose mode, classes.

A "side" is anything with settings: an evaluation run (its evaluation.json) or a published entry.
`comparability(run, other, metric, class_name)` -> (status, reason), status one of
  "yes"      same evaluation settings as far as known;
  "approx"   same pose mode, but the pose-only pre-filter (3D IoU > 0.1) used another IoU variant;
  "unknown"  the other side does not state the setting the metric depends on;
  "no"       a different metric definition, IoU variant, pose mode, or mean over other classes.
Whole rows are set against a run's data too: `row_marks` says where a row was scored on another
test set or its model trained on other data (ROW_MARKS), as far as both sides record it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from nocs.categories import NOCS
from nocs.metric_names import HEADLINES
from metrics.compare.published import Published

STATUSES = ("yes", "approx", "unknown", "no")
MARKERS = {"yes": "", "approx": "≈", "unknown": "?", "no": "†"}
LEGEND = {
    "approx": "same pose mode, but the pose-only pre-filter (3D IoU > 0.1) used the other IoU variant",
    "unknown": "the source does not state the IoU variant or pose mode this metric depends on",
    "no": "not comparable: another metric definition, 3D IoU variant, pose mode or class set",
}
ALL_CLASSES = NOCS.names        # the class set of every published number


@dataclass(frozen=True)
class Settings:
    """What a number's evaluation used: metric_kind 'ap' | 'fraction'; iou_variant and pose_mode
    as in metrics.compare.published (with 'unknown'); classes: the class names its mean is over."""
    metric_kind: str
    iou_variant: str
    pose_mode: str
    classes: tuple = ALL_CLASSES
    own_table: bool = False     # evaluated with a category table of its own (not the NOCS six)


def run_settings(record: dict[str, Any]) -> Settings:
    """An evaluation.json record -> Settings (class names: its `class_names`, else the NOCS
    names of its class ids)."""
    names = record.get("class_names") or NOCS.names
    ids = record.get("classes", range(1, len(names) + 1))
    return Settings("ap", record.get("iou_variant", "unknown"), record.get("pose_mode", "unknown"),
                    tuple(names[int(i) - 1] for i in ids), "categories" in record)


def entry_settings(entry: Published) -> Settings:
    """A metrics.compare.published.Published -> Settings (published means are over the six classes)."""
    return Settings(entry.metric_kind, entry.iou_variant, entry.pose_mode)


def comparability(run: Any, other: Any, metric: str, class_name: str = "mean") -> tuple[str, str]:
    """run, other: Settings; metric: a HEADLINES name -> (status, reason)."""
    if other.metric_kind != "ap" or run.metric_kind != "ap":
        return "no", "a correct / total fraction over matched pairs, not score-ranked AP"
    if run.own_table != other.own_table or (run.own_table and set(run.classes) != set(other.classes)):
        return "no", (f"another class set ({', '.join(run.classes)} vs {', '.join(other.classes)})")
    if class_name == "mean" and set(run.classes) != set(other.classes):
        return "no", f"mean over {len(run.classes)} vs {len(other.classes)} classes"
    if HEADLINES[metric][0] == "iou":
        if other.iou_variant == "unknown" or run.iou_variant == "unknown":
            return "unknown", "3D IoU variant not stated"
        if other.iou_variant != run.iou_variant:
            return "no", f"3D IoU {other.iou_variant} vs {run.iou_variant}"
        return "yes", ""
    if other.pose_mode == "unknown" or run.pose_mode == "unknown":
        return "unknown", "pose mode not stated"
    if other.pose_mode != run.pose_mode:
        return "no", f"pose mode {other.pose_mode} vs {run.pose_mode}"
    if run.pose_mode == "pose-only" and other.iou_variant != run.iou_variant:
        if "unknown" in (other.iou_variant, run.iou_variant):
            return "approx", "3D IoU variant of the pose-only pre-filter not stated"
        return "approx", f"pose-only pre-filter with 3D IoU {other.iou_variant} vs {run.iou_variant}"
    return "yes", ""


ROW_MARKS = {
    "another test set": "scored on another test set than the run (the row's dataset is not the "
                        "run's test set)",
    "other training data": "trained on other data than the run's checkpoint (CAMERA only vs "
                           "CAMERA + REAL, or this project's renders)",
    "training data not stated": "the source does not state the training data",
}


def row_marks(run_test_set: str | None, run_training: str | None, other_test_set: str | None,
              other_training: str | None) -> list[str]:
    """Keys of ROW_MARKS for a row (test set, training data: 'CAMERA', 'CAMERA+REAL', ...; None
    where not recorded) beside a run: none where the run's side is not recorded."""
    marks = []
    if run_test_set is not None and other_test_set is not None and run_test_set != other_test_set:
        marks.append("another test set")
    if run_training is not None:
        if other_training is None:
            marks.append("training data not stated")
        elif other_training != run_training:
            marks.append("other training data")
    return marks


def side_marks(run: Any, other: Any) -> list[str]:
    """row_marks of two sides (metrics.compare.comparison.Side: test_set, training)."""
    return row_marks(run.test_set, run.training, other.test_set, other.training)
