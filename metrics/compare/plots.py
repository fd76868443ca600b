"""Comparison plot of one dataset: per metric, horizontal bars of every run and published entry.

Bars are coloured by group (runs, RGB, RGB-D); numbers not comparable with the first run's
settings are hatched ('//' not comparable, '..' settings unknown). Matplotlib object API only.
"""

from __future__ import annotations

import math
from typing import Any

from matplotlib.figure import Figure
from matplotlib.patches import Patch

from nocs.metric_names import HEADLINES
from nocs.type_aliases import StrPath
from metrics.compare.comparability import comparability

COLORS = {"run": "#d62728", "rgb": "#1f77b4", "rgbd": "#8c8c8c"}
HATCH = {"yes": "", "approx": "", "unknown": "..", "no": "//"}
NAMES = {"run": "run", "rgb": "RGB (published)", "rgbd": "RGB-D (published)"}


def section_metrics(runs: Any, published: Any) -> list[str]:
    """Metrics to plot: those any published side gives (mean), else those of the runs."""
    sides = published or runs
    return [m for m in HEADLINES if any(s.value(m) is not None for s in sides)]


def plot_names(comp: Any) -> Any:
    """[(file name, dataset, published sides)] of the plots `compare` writes."""
    return [(f"comparison_{ds or 'runs'}.png", ds, sides) for ds, sides in comp.sections()]


def plot_section(runs: Any, published: Any, dataset: str, path: StrPath) -> None:
    """Write the bar panels (AP %, mean over classes) of `runs` + `published` to `path` (PNG)."""
    metrics = section_metrics(runs, published)
    sides = runs + published
    ref = runs[0].settings
    ncols = min(3, max(1, len(metrics)))
    nrows = max(1, math.ceil(len(metrics) / ncols))
    n_bars = max([sum(s.value(m) is not None for s in sides) for m in metrics] or [1])
    fig = Figure(figsize=(5.2 * ncols, nrows * (0.24 * n_bars + 1.1) + 0.9), layout="constrained")
    for k, metric in enumerate(metrics):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        shown = [s for s in sides if s.value(metric) is not None]
        y = list(range(n_bars - len(shown), n_bars))[::-1]       # same bar height in every panel
        for yi, s in zip(y, shown):
            status = "yes" if s is runs[0] else comparability(ref, s.settings, metric)[0]
            ax.barh(yi, s.value(metric), color=COLORS[s.group], hatch=HATCH[status],
                    edgecolor="white" if HATCH[status] else COLORS[s.group], linewidth=0)
            ax.text(min(s.value(metric), 100) + 1, yi, f"{s.value(metric):.1f}", va="center", fontsize=7)
        ax.set_yticks(y)
        ax.set_yticklabels([s.label if len(s.label) <= 34 else s.label[:33] + "…" for s in shown],
                           fontsize=7)
        ax.set_xlim(0, 110)
        ax.set_ylim(-0.6, n_bars - 0.4)
        ax.set_title(metric, fontsize=10)
        ax.set_xlabel("AP (%)", fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(axis="x", alpha=0.3)
    handles = [Patch(color=COLORS[g], label=NAMES[g]) for g in ("run", "rgb", "rgbd")
               if any(s.group == g for s in sides)]
    handles += [Patch(facecolor="#bbbbbb", hatch=HATCH[h], edgecolor="white", label=t)
                for h, t in (("no", "not comparable with the first run"), ("unknown", "settings unknown"))]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8)
    fig.suptitle(f"{dataset or 'runs'}: mean AP over classes", fontsize=11)
    fig.savefig(path, dpi=80)
