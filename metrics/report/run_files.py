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
from metrics.report.eval_report import eval_html, eval_markdown, fmt_threshold
from metrics.evaluate import EvaluationResult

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


def run_record(result: EvaluationResult) -> dict[str, Any]:
    """JSON-able description of a run (settings and headline table), read by `compare`."""
    summary = result.summary()
    entries = categories.table_entries(result.table)   # absent: the NOCS six
    carried = {} if entries is None else {"class_names": list(result.table.names), "categories": entries}
    return {**carried,
        "n_images": result.n_images, "n_skipped": len(result.skipped),
        "iou_variant": result.iou_variant, "pose_mode": result.pose_mode,
        "iou_pose_threshold": result.iou_pose_threshold,
        "classes": [int(c) for c in result.classes],
        "iou_thresholds": _plain(result.iou_thresholds),
        "degree_thresholds": _plain(result.degree_thresholds),
        "shift_thresholds": _plain(result.shift_thresholds),
        "summary_percent": {cls: {k: (None if np.isnan(v) else float(v)) for k, v in row.items()}
                            for cls, row in summary.iterrows()},
    }


def _write_all(result: EvaluationResult, folder: StrPath, with_plots: bool) -> Any:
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
        json.dump(run_record(result), f, indent=1, ensure_ascii=False)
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
        f.write(eval_markdown(result, files))
    text = eval_html(result, files, folder)
    with open(os.path.join(folder, REPORT_HTML), "w", encoding="utf-8") as f:
        f.write(text)
    return files


EVAL_COMMAND = "fpc-metrics eval"


def write_run(result: EvaluationResult, out_dir: StrPath, plots_too: bool = True, force: bool = False,
              inputs: Iterable[StrPath] = ()) -> Any:
    """Write all files of `result` into out_dir atomically (nocs.output_folder.publish_folder: the
    output-folder policy, `inputs` may not overlap it); returns the file names written."""
    return publish_folder(out_dir, lambda tmp: _write_all(result, tmp, plots_too), force, inputs,
                          EVAL_COMMAND)
