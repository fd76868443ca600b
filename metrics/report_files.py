"""Files of an evaluation run: the NOCS-compatible pickles, summary CSV, reports (Markdown, HTML), plots.

Everything is built in a temporary folder beside the output folder and renamed into place
(nocs.atomic.publish_folder), so the output folder is either complete or absent (or, with
force=True, still the old one on error).
"""

from __future__ import annotations

import json
import os
import pickle
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from nocs import categories
from nocs.atomic import publish_folder
from nocs.type_aliases import StrPath, Array
from metrics import plots, report_html
from metrics.evaluate import EvaluationResult

VARIANT_TEXT = {
    "reference": "reference (the NOCS code's quirk: min/max of the 3 x 8 corner array over "
                 "axis 0, i.e. over x, y, z of each corner; comparable with published NOCS numbers)",
    "per-axis": "per-axis (corrected: min/max over the 8 corners for each of x, y, z)",
}
MODE_TEXT = {
    "pose-only": "pose only (predictions and GTs first matched at 3D IoU > {thr:g}; GTs missed by "
                 "detection leave the denominator)",
    "with-detection": "pose with detection (no 3D IoU pre-filter; every GT counts)",
}
SUMMARY_CSV = "summary.csv"
REPORT_MD = "report.md"
REPORT_HTML = "report.html"
RUN_JSON = "evaluation.json"


def _fmt(x: float) -> str:
    """A threshold as the reference's '{}'.format writes it (ints stay ints)."""
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return str(float(x))


def iou_pickle_name(result: EvaluationResult) -> str:
    t = result.iou_thresholds
    return f"IoU_3D_AP_{_fmt(t[0])}-{_fmt(t[-1])}.pkl"


def pose_pickle_name(result: EvaluationResult) -> str:
    prefix = "Pose_Only_" if result.pose_mode == "pose-only" else "Pose_Detection_"
    d, s = result.degree_thresholds, result.shift_thresholds
    return f"{prefix}AP_{_fmt(d[0])}-{_fmt(d[-2])}degree_{_fmt(s[0])}-{_fmt(s[-2])}cm.pkl"


def _plain(values: Sequence[Any] | Array) -> Any:
    return [int(v) if isinstance(v, (int, np.integer)) else float(v) for v in values]


def markdown_table(df: pd.DataFrame, digits: int = 2, na: str = "nan") -> str:
    """DataFrame -> Markdown table (index as the first column; NaN written as `na`)."""
    cols = [df.index.name or ""] + [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for idx, row in df.iterrows():
        cells = [(na if np.isnan(v) else f"{v:.{digits}f}") if isinstance(v, (float, np.floating))
                 else str(v) for v in row]
        lines.append("| " + " | ".join([str(idx)] + cells) + " |")
    return "\n".join(lines)


def _range_text(values: Sequence[float] | Array, unit: str = "") -> str:
    return f"{_fmt(values[0])}..{_fmt(values[-1])}{unit} ({len(values)} values)"


def report_markdown(result: EvaluationResult, files: Sequence[str]) -> str:
    """The Markdown report of a run: settings (variants used), headline table, counts, files."""
    summary = result.summary()
    nan_classes = [name for name in summary.index if summary.loc[name].isna().any()]
    lines = [
        "# NOCS-compatible evaluation",
        "",
        f"- Images evaluated: {result.n_images}; bad files skipped: {len(result.skipped)}",
        f"- 3D IoU variant: {VARIANT_TEXT[result.iou_variant]}",
        f"- Pose AP: {MODE_TEXT[result.pose_mode].format(thr=result.iou_pose_threshold)}",
        f"- Thresholds: 3D IoU {_range_text(result.iou_thresholds)}; rotation "
        f"{_range_text(result.degree_thresholds[:-1], ' deg')} + {_fmt(result.degree_thresholds[-1])}; "
        f"translation {_range_text(result.shift_thresholds[:-1], ' cm')} + {_fmt(result.shift_thresholds[-1])}",
        f"- Classes: {', '.join(summary.index[:-1])}; mean = unweighted mean over these classes",
        "",
        "## Headline metrics (AP, %)",
        "",
        markdown_table(summary),
        "",
    ]
    if nan_classes:
        lines += ["'nan': the class has predictions but no ground truth (AP undefined, as in the "
                  "NOCS reference; the mean is then nan too). Classes concerned: "
                  + ", ".join(n for n in nan_classes if n != "mean") + ".", ""]
    lines += ["## Instances", "", markdown_table(result.counts, 0), "",
              "`n_gt_pose` / `n_pred_pose`: those taking part in pose matching.", "",
              "## Files", ""] + [f"- `{f}`" for f in files]
    if result.skipped:
        lines += ["", "## Skipped files", ""] + [f"- {m}" for m in result.skipped]
    return "\n".join(lines) + "\n"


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
        f.write(report_markdown(result, files))
    text = report_html.eval_report_html(result, files, folder, VARIANT_TEXT[result.iou_variant],
                                        MODE_TEXT[result.pose_mode].format(thr=result.iou_pose_threshold))
    with open(os.path.join(folder, REPORT_HTML), "w", encoding="utf-8") as f:
        f.write(text)
    return files


EVAL_COMMAND = "fpc-metrics eval"
EVAL_LEGACY_FILES = (RUN_JSON, "summary.csv")   # an eval run made before run markers


def write_run(result: EvaluationResult, out_dir: StrPath, plots_too: bool = True, force: bool = False,
              inputs: Iterable[StrPath] = ()) -> Any:
    """Write all files of `result` into out_dir atomically (nocs.atomic.publish_folder: the
    output-folder policy, `inputs` may not overlap it); returns the file names written."""
    return publish_folder(out_dir, lambda tmp: _write_all(result, tmp, plots_too), force, inputs,
                          EVAL_COMMAND, EVAL_LEGACY_FILES)
