"""Files of an evaluation run: the NOCS-compatible pickles, summary CSV, reports (Markdown, HTML), plots.

Everything is built in a temporary folder beside the output folder and renamed into place
(nocs.output_folder.publish_folder), so the output folder is either complete or absent (or, with
force=True, still the old one on error).
"""

from __future__ import annotations

import json
import os
import pickle
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from nocs import categories
from nocs.output_folder import publish_folder
from nocs.type_aliases import StrPath, Array
from metrics.report import plots
from metrics.report.eval_report import eval_html, eval_markdown, fmt_threshold, symmetry_record
from metrics.evaluate import POSE_MODES, EvaluationResult
from metrics.iou3d import VARIANTS
from metrics.scored import scored_record
from nocs.errors import DataError
from nocs.results_io import MODALITIES

SUMMARY_CSV = "summary.csv"
REPORT_MD = "report.md"
REPORT_HTML = "report.html"
RUN_JSON = "evaluation.json"


def iou_pickle_name(result: EvaluationResult) -> str:
    t = result.iou_thresholds
    return f"IoU_3D_AP_{fmt_threshold(t[0])}-{fmt_threshold(t[-1])}.pkl"


def pose_pickle_name(result: EvaluationResult) -> str:
    prefix = "Pose_Only_" if result.pose_mode == "pose-only" else "Pose_Detection_"
    d, s = result.degree_thresholds, result.shift_thresholds
    return (f"{prefix}AP_{fmt_threshold(d[0])}-{fmt_threshold(d[-2])}degree_"
            f"{fmt_threshold(s[0])}-{fmt_threshold(s[-2])}cm.pkl")


def _plain(values: Sequence[Any] | Array) -> Any:
    return [int(v) if isinstance(v, (int, np.integer)) else float(v) for v in values]


def run_record(result: EvaluationResult, scored: dict[str, Any] | None = None) -> dict[str, Any]:
    """JSON-able description of a run (settings, what it scored: metrics.scored.scored_record,
    the symmetries used: eval_report.symmetry_record, and the headline table), read by `compare`
    (read_run_record)."""
    summary = result.summary()
    entries = categories.table_entries(result.table)   # absent: the NOCS six
    carried = {} if entries is None else {"class_names": list(result.table.names), "categories": entries}
    return {**carried,
        "n_images": result.n_images, "n_skipped": len(result.skipped),
        "iou_variant": result.iou_variant, "pose_mode": result.pose_mode,
        "iou_pose_threshold": result.iou_pose_threshold, "modality": result.modality,
        "scored": scored if scored is not None else scored_record([]),
        "symmetries": symmetry_record(result),
        "classes": [int(c) for c in result.classes],
        "iou_thresholds": _plain(result.iou_thresholds),
        "degree_thresholds": _plain(result.degree_thresholds),
        "shift_thresholds": _plain(result.shift_thresholds),
        "summary_percent": {cls: {k: (None if np.isnan(v) else float(v)) for k, v in row.items()}
                            for cls, row in summary.iterrows()},
    }


def _write_all(result: EvaluationResult, folder: StrPath, with_plots: bool,
               scored: dict[str, Any] | None = None) -> Any:
    files = []

    def dump(name: str, obj: Any) -> None:
        with open(os.path.join(folder, name), "wb") as f:
            pickle.dump(obj, f, protocol=2)
        files.append(name)

    dump(iou_pickle_name(result), {"thres_list": _plain(result.iou_thresholds), "aps": result.iou_aps})
    dump(pose_pickle_name(result), {"degree_thres": _plain(result.degree_thresholds),
                                    "shift_thres_list": _plain(result.shift_thresholds),
                                    "aps": result.pose_aps})
    result.summary().to_csv(os.path.join(folder, SUMMARY_CSV), float_format="%.4f")
    files.append(SUMMARY_CSV)
    result.counts.to_csv(os.path.join(folder, "counts.csv"))
    files.append("counts.csv")
    with open(os.path.join(folder, RUN_JSON), "w") as f:
        json.dump(run_record(result, scored), f, indent=1, ensure_ascii=False)
    files.append(RUN_JSON)
    if with_plots:
        for name, fn in ((iou_pickle_name(result)[:-4] + ".png", plots.plot_iou),
                         ("Pose_AP_vs_degrees.png", plots.plot_degrees),
                         ("Pose_AP_vs_cm.png", plots.plot_shifts),
                         ("Pose_AP_heatmaps.png", plots.plot_heatmaps)):
            fn(result, os.path.join(folder, name))
            files.append(name)
    files += [REPORT_MD, REPORT_HTML]
    with open(os.path.join(folder, REPORT_MD), "w") as f:
        f.write(eval_markdown(result, files, scored))
    text = eval_html(result, files, folder, scored)
    with open(os.path.join(folder, REPORT_HTML), "w", encoding="utf-8") as f:
        f.write(text)
    return files


EVAL_COMMAND = "fpc-metrics eval"


def write_run(result: EvaluationResult, out_dir: StrPath, plots_too: bool = True, force: bool = False,
              inputs: Iterable[StrPath] = (), scored: dict[str, Any] | None = None) -> Any:
    """Write all files of `result` into out_dir atomically (nocs.output_folder.publish_folder: the
    output-folder policy, `inputs` may not overlap it); scored: what the run scored
    (metrics.scored.scored_record; None: not recorded); returns the file names written."""
    return publish_folder(out_dir, lambda tmp: _write_all(result, tmp, plots_too, scored), force, inputs,
                          EVAL_COMMAND)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _numbers(v: Any) -> bool:
    return isinstance(v, list) and all(_number(x) for x in v)


def _text_or_none(v: Any) -> bool:
    return v is None or isinstance(v, str)


def _summary(v: Any) -> bool:
    return isinstance(v, dict) and all(isinstance(row, dict) and all(
        x is None or _number(x) for x in row.values()) for row in v.values())


def _scored(v: Any) -> bool:
    return (isinstance(v, dict) and _text_or_none(v.get("test_set")) and _text_or_none(v.get("training_data"))
            and all(isinstance(v.get(k, []), list) and all(isinstance(x, dict) for x in v.get(k, []))
                    for k in ("datasets", "checkpoints")))


RECORD_FIELDS: dict[str, tuple[Any, str, bool]] = {
    # key: (check, what it must be, required)
    "summary_percent": (_summary, "a mapping of class: {metric: percent or null}", True),
    "iou_variant": (lambda v: v in VARIANTS, f"one of {', '.join(VARIANTS)}", True),
    "pose_mode": (lambda v: v in POSE_MODES, f"one of {', '.join(POSE_MODES)}", True),
    "n_images": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0, "a count", False),
    "n_skipped": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0, "a count", False),
    "iou_pose_threshold": (_number, "a number", False),
    "classes": (lambda v: isinstance(v, list) and bool(v) and all(
        isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in v), "a list of class ids", False),
    "class_names": (lambda v: isinstance(v, list) and all(isinstance(c, str) for c in v),
                    "a list of class names", False),
    "categories": (lambda v: isinstance(v, list), "a list of category entries", False),
    "iou_thresholds": (_numbers, "a list of numbers", False),
    "degree_thresholds": (_numbers, "a list of numbers", False),
    "shift_thresholds": (_numbers, "a list of numbers", False),
    "modality": (lambda v: v in MODALITIES, f"one of {', '.join(MODALITIES)}", False),
    "scored": (_scored, "a mapping with test_set, training_data (text or null), datasets, checkpoints", False),
    "symmetries": (lambda v: isinstance(v, list) and all(isinstance(e, dict) for e in v),
                   "a list of class symmetry entries", False),
}


def read_run_record(folder: StrPath) -> dict[str, Any]:
    """`<folder>/evaluation.json` -> its record, every field checked (RECORD_FIELDS): DataError
    naming the file and the key for a missing or malformed one (e.g. an edited "classes": 5)."""
    path = os.path.join(os.fspath(folder), RUN_JSON)
    try:
        with open(path, encoding="utf-8") as f:
            record = json.load(f)
    except FileNotFoundError:
        raise DataError(folder, f"not an fpc-metrics eval folder (no {RUN_JSON})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataError(path, f"unreadable ({err})") from None
    if not isinstance(record, dict):
        raise DataError(path, "expected a JSON object")
    for key, (check, what, required) in RECORD_FIELDS.items():
        if key not in record:
            if required:
                raise DataError(path, f"lacks {key!r}")
            continue
        if not check(record[key]):
            raise DataError(path, f"key {key!r}: expected {what}, got {json.dumps(record[key])[:60]}")
    names = record.get("class_names") or categories.NOCS.names
    bad = [c for c in record.get("classes", []) if c > len(names)]
    if bad:
        raise DataError(path, f"key 'classes': class id {bad[0]} is not among the {len(names)} classes")
    return record
