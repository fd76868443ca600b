"""report.html of an `fpc-metrics eval` run: settings, headline table, counts, the plots embedded."""

from __future__ import annotations

import os
from collections.abc import Sequence

from nocs.type_aliases import StrPath
from metrics import html_page as hp
from metrics.evaluate import EvaluationResult

PLOT_CAPTIONS = {
    "Pose_AP_vs_degrees.png": "Pose AP against the rotation threshold (translation up to the appended 100 cm).",
    "Pose_AP_vs_cm.png": "Pose AP against the translation threshold (rotation up to the appended 360 degrees).",
    "Pose_AP_heatmaps.png": "Pose AP over degree x cm thresholds, per class and mean.",
}


def settings_items(result: EvaluationResult, variant_text: str, mode_text: str) -> list[str]:
    """The run's settings as HTML list items (same facts as report.md)."""
    t = result
    return [
        f"Images evaluated: {t.n_images}; bad files skipped: {len(t.skipped)}",
        f"3D IoU variant: {hp.esc(variant_text)}",
        f"Pose AP: {hp.esc(mode_text)}",
        f"Thresholds: 3D IoU {len(t.iou_thresholds)} values {t.iou_thresholds[0]:g}..{t.iou_thresholds[-1]:g}; "
        f"rotation {len(t.degree_thresholds) - 1} values up to {t.degree_thresholds[-2]:g} deg + "
        f"{t.degree_thresholds[-1]:g}; translation {len(t.shift_thresholds) - 1} values up to "
        f"{t.shift_thresholds[-2]:g} cm + {t.shift_thresholds[-1]:g}",
    ]


def eval_report_html(result: EvaluationResult, files: Sequence[str], folder: StrPath, variant_text: str,
                     mode_text: str) -> str:
    """-> the HTML text; PNGs among `files` are read from `folder` and embedded."""
    summary = result.summary()
    parts = ["<h2>Settings</h2>", hp.bullet_list(settings_items(result, variant_text, mode_text)),
             "<h2>Headline metrics (AP, %)</h2>",
             '<p class="small">Mean = unweighted mean over the evaluated classes. "5°" / "10°": '
             "rotation-only AP; \"2cm\" / \"10cm\": translation-only AP. Empty: NaN (a class with "
             "predictions but no ground truth, as in the NOCS reference).</p>",
             hp.dataframe_table(summary), "<h2>Instances</h2>", hp.dataframe_table(result.counts, 0)]
    pngs = [f for f in files if f.endswith(".png")]
    parts.append("<h2>Plots</h2>")
    if not pngs:
        parts.append("<p>No plots were written (--no-plots).</p>")
    for name in pngs:
        with open(os.path.join(folder, name), "rb") as f:
            data = f.read()
        caption = PLOT_CAPTIONS.get(name, f"AP against the 3D IoU threshold ({result.iou_variant} variant).")
        parts.append(hp.figure(data, name, f"{name}: {caption}"))
    parts += ["<h2>Files</h2>", hp.bullet_list([hp.esc(f) for f in files])]
    if result.skipped:
        parts += ["<h2>Skipped files</h2>", hp.bullet_list([hp.esc(m) for m in result.skipped])]
    return hp.page("NOCS-compatible evaluation", parts)
