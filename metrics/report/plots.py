"""Plots of an EvaluationResult: AP against 3D IoU, degrees and cm; degree x cm heat maps.

Figures are built with matplotlib's object API (no pyplot state) and saved as PNG.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any
import numpy as np
from matplotlib.figure import Figure

from nocs.type_aliases import StrPath, Array
from metrics.evaluate import EvaluationResult


def _rows(result: EvaluationResult) -> Any:
    """[(label, row index)] for the evaluated classes and the mean."""
    return [(result.table.class_names[c], c) for c in result.classes] + [("mean", -1)]


def _curves(path: StrPath, x: Sequence[float] | Array, ys: Any, xlabel: str, title: str) -> None:
    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot(111)
    for label, y in ys:
        ax.plot(x, y, label=label, linewidth=2.5 if label == "mean" else 1.3,
                color="black" if label == "mean" else None)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("AP")
    ax.set_ylim(0, 1.02)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_iou(result: EvaluationResult, path: StrPath) -> None:
    """AP against 3D IoU threshold, per class and mean."""
    ys = [(label, result.iou_aps[r]) for label, r in _rows(result)]
    _curves(path, result.iou_thresholds, ys, "3D IoU threshold",
            f"3D IoU AP ({result.iou_variant} IoU variant)")


def plot_degrees(result: EvaluationResult, path: StrPath) -> None:
    """AP against the rotation threshold (degrees) at the appended 100 cm."""
    x = result.degree_thresholds[:-1]
    ys = [(label, result.pose_aps[r, :-1, -1]) for label, r in _rows(result)]
    _curves(path, x, ys, "rotation threshold (degrees)",
            f"pose AP against degrees, translation <= {result.shift_thresholds[-1]} cm ({result.pose_mode})")


def plot_shifts(result: EvaluationResult, path: StrPath) -> None:
    """AP against the translation threshold (cm) at the appended 360 degrees."""
    x = result.shift_thresholds[:-1]
    ys = [(label, result.pose_aps[r, -1, :-1]) for label, r in _rows(result)]
    _curves(path, x, ys, "translation threshold (cm)",
            f"pose AP against cm, rotation <= {result.degree_thresholds[-1]} degrees ({result.pose_mode})")


def plot_heatmaps(result: EvaluationResult, path: StrPath) -> None:
    """Degree x cm AP heat maps, one panel per class and one for the mean."""
    rows = _rows(result)
    n = len(rows)
    cols = min(4, n)
    lines = int(np.ceil(n / cols))
    fig = Figure(figsize=(3.6 * cols + 1, 3.2 * lines + 0.5), layout="constrained")
    d = np.asarray(result.degree_thresholds[:-1], dtype=float)
    s = np.asarray(result.shift_thresholds[:-1], dtype=float)
    extent = (s[0], s[-1], d[0], d[-1]) if len(d) > 1 and len(s) > 1 else None
    image = None
    for i, (label, r) in enumerate(rows):
        ax = fig.add_subplot(lines, cols, i + 1)
        image = ax.imshow(result.pose_aps[r, :-1, :-1], origin="lower", aspect="auto",
                          vmin=0, vmax=1, cmap="viridis", extent=extent, interpolation="nearest")
        ax.set_title(label)
        ax.set_xlabel("cm")
        ax.set_ylabel("degrees")
    assert image is not None                    # rows: at least the mean row
    fig.colorbar(image, ax=fig.axes, shrink=0.8, label="AP")
    fig.suptitle(f"pose AP, degrees x cm ({result.pose_mode})")
    fig.savefig(path, dpi=100)
