"""The report of an `fpc-metrics eval` run as one block list: settings, headline table, counts,
plots, files; rendered to report.md and report.html (metrics.report.markdown / .html)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from nocs.type_aliases import Array, StrPath
from metrics.evaluate import EvaluationResult
from metrics.report import html, markdown
from metrics.report.blocks import Block, Bullets, Figure, Heading, Paragraph, dataframe_table

TITLE = "NOCS-compatible evaluation"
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
PLOT_CAPTIONS = {
    "Pose_AP_vs_degrees.png": "Pose AP against the rotation threshold (translation up to the appended 100 cm).",
    "Pose_AP_vs_cm.png": "Pose AP against the translation threshold (rotation up to the appended 360 degrees).",
    "Pose_AP_heatmaps.png": "Pose AP over degree x cm thresholds, per class and mean.",
}


def fmt_threshold(x: float) -> str:
    """A threshold as the reference's '{}'.format writes it (ints stay ints): in the report and
    in the AP pickles' names."""
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return str(float(x))


def _range_text(values: Sequence[float] | Array, unit: str = "") -> str:
    return f"{fmt_threshold(values[0])}..{fmt_threshold(values[-1])}{unit} ({len(values)} values)"


def settings_items(result: EvaluationResult) -> list[str]:
    """The run's settings, one line each: images, IoU variant, pose mode, thresholds, classes."""
    t = result
    return [
        f"Images evaluated: {t.n_images}; bad files skipped: {len(t.skipped)}",
        f"3D IoU variant: {VARIANT_TEXT[t.iou_variant]}",
        f"Pose AP: {MODE_TEXT[t.pose_mode].format(thr=t.iou_pose_threshold)}",
        f"Thresholds: 3D IoU {_range_text(t.iou_thresholds)}; rotation "
        f"{_range_text(t.degree_thresholds[:-1], ' deg')} + {fmt_threshold(t.degree_thresholds[-1])}; "
        f"translation {_range_text(t.shift_thresholds[:-1], ' cm')} + {fmt_threshold(t.shift_thresholds[-1])}",
        f"Classes: {', '.join(t.summary().index[:-1])}; mean = unweighted mean over these classes",
    ]


def symmetry_record(result: EvaluationResult) -> list[dict[str, Any]]:
    """The symmetries the run used, one entry per evaluated class: {"class", "symmetry" (the
    category table's: none | continuous | N, about +y), "handle" (the handle rule), and the
    symmetry orders evaluation gives its instances, "order_handle_visible" / "order_handle_hidden"
    (0 continuous, 1 none, N N-fold; equal without the handle rule)}."""
    out = []
    for class_id in result.classes:
        c = result.table.by_id(int(class_id))
        out.append({"class": c.name, "symmetry": c.symmetry, "handle": c.handle,
                    "order_handle_visible": c.symmetry_order(True), "order_handle_hidden": c.symmetry_order(False)})
    return out


def _order_text(order: int) -> str:
    return {0: "continuous about +y", 1: "none"}.get(order, f"{order}-fold about +y")


def symmetries_text(record: Sequence[dict[str, Any]]) -> str:
    """One line of a symmetry_record: each class's symmetry, the handle rule where it applies."""
    parts = []
    for e in record:
        text = _order_text(e["order_handle_hidden"])
        if e["order_handle_visible"] != e["order_handle_hidden"]:
            text += f" while its handle is hidden, {_order_text(e['order_handle_visible'])} where it is visible (handle rule)"
        parts.append(f"{e['class']} {text}")
    return "; ".join(parts)


def scored_items(result: EvaluationResult, scored: dict[str, Any] | None) -> list[str]:
    """What the run scored, one line each (metrics.scored.scored_record): input, result folders,
    datasets, checkpoints, the symmetries used; 'not recorded' where the result folders
    had no fpc-infer record."""
    scored = scored or {}
    folders = scored.get("result_folders") or []
    items = [f"Input: {'RGB-D' if result.modality == 'rgbd' else 'RGB'} (the result files' modality)",
             f"Results: {', '.join(folders) if folders else 'not recorded'}",
             f"Test set: {scored.get('test_set') or 'not recorded'}"]
    for d in scored.get("datasets", []):
        items.append(f"Dataset: {d.get('path')} ({d.get('kind')}, {d.get('views')} views)")
    if not scored.get("datasets"):
        items.append("Dataset: not recorded (no fpc-infer --dataset record beside the results)")
    for c in scored.get("checkpoints", []):
        parts = c.get("training_data")
        trained = ("; ".join(f"{p.get('path')} ({p.get('kind')})" for p in parts) if parts
                   else f"not recorded (recipe's data.train: {c.get('train_paths')})")
        items.append(f"Checkpoint: {c.get('path')} (sha256 {c.get('sha256')}); trained on {trained}")
    if not scored.get("checkpoints"):
        items.append("Checkpoint: not recorded (no fpc-infer record beside the results)")
    items += [f"Training data: {scored.get('training_data') or 'not recorded'}",
              f"Symmetries (the category table's): {symmetries_text(symmetry_record(result))}"]
    return items


def eval_blocks(result: EvaluationResult, files: Sequence[str],
                scored: dict[str, Any] | None = None) -> list[Block]:
    """The report's blocks; `files`: the run's file names (the PNGs among them become Figures);
    scored: what the run scored (metrics.scored.scored_record)."""
    summary = result.summary()
    nan_classes = [name for name in summary.index if summary.loc[name].isna().any()]
    blocks: list[Block] = [
        Heading(2, "Settings"), Bullets(settings_items(result)),
        Heading(2, "Scored"), Bullets(scored_items(result, scored)),
        Heading(2, "Headline metrics (AP, %)"),
        Paragraph('"5°" / "10°": rotation-only AP; "2cm" / "10cm": translation-only AP.', small=True),
        dataframe_table(summary)]
    if nan_classes:
        blocks.append(Paragraph(
            "'nan': the class has predictions but no ground truth (AP undefined, as in the NOCS "
            "reference; the mean is then nan too). Classes concerned: "
            + ", ".join(n for n in nan_classes if n != "mean") + ".", small=True))
    blocks += [Heading(2, "Instances"), dataframe_table(result.counts, 0),
               Paragraph("n_gt_pose / n_pred_pose: those taking part in pose matching.", small=True),
               Heading(2, "Plots")]
    pngs = [f for f in files if f.endswith(".png")]
    if not pngs:
        blocks.append(Paragraph("No plots were written (--no-plots)."))
    for name in pngs:
        blocks.append(Figure(name, PLOT_CAPTIONS.get(
            name, f"AP against the 3D IoU threshold ({result.iou_variant} variant).")))
    blocks += [Heading(2, "Files"), Bullets(list(files), code=True)]
    if result.skipped:
        blocks += [Heading(2, "Skipped files"), Bullets(list(result.skipped))]
    return blocks


def eval_markdown(result: EvaluationResult, files: Sequence[str], scored: dict[str, Any] | None = None) -> str:
    """report.md."""
    return markdown.render(TITLE, eval_blocks(result, files, scored))


def eval_html(result: EvaluationResult, files: Sequence[str], folder: StrPath,
              scored: dict[str, Any] | None = None) -> str:
    """report.html; the PNGs among `files` are read from `folder` and embedded."""
    return html.render(TITLE, eval_blocks(result, files, scored), folder)
