"""Side-by-side comparison of evaluation runs with the published numbers, with differences.

A run is an `fpc-metrics eval` output folder (its evaluation.json). The table is long-form: one
row per (class, metric) with a column per run, per published entry, and per run - published
difference (percentage points).
"""

import json
import os

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from nocs.errors import DataError
from metrics.evaluate import HEADLINES
from metrics.published import published_for
from metrics.report_files import RUN_JSON, VARIANT_TEXT, MODE_TEXT, markdown_table, publish_folder

CLASS_PLOT_METRICS = ("3D50", "5°5cm", "10°10cm")


def load_run(folder):
    """An eval output folder -> (name, record dict). DataError if it is not one."""
    path = os.path.join(folder, RUN_JSON)
    try:
        with open(path) as f:
            record = json.load(f)
    except FileNotFoundError:
        raise DataError(folder, f"not an fpc-metrics eval folder (no {RUN_JSON})") from None
    except (OSError, json.JSONDecodeError) as err:
        raise DataError(path, f"unreadable ({err})") from None
    if not isinstance(record, dict) or "summary_percent" not in record:
        raise DataError(path, "lacks 'summary_percent'")
    return os.path.basename(os.path.normpath(folder)), record


def comparison_table(runs, entries):
    """runs: [(name, record)], entries: [Published] -> long DataFrame (class, metric, values)."""
    names = [n for n, _ in runs]
    if len(set(names)) != len(names):
        names = [f"{n} [{i + 1}]" for i, n in enumerate(names)]
    classes = []
    for _, rec in runs:
        classes += [c for c in rec["summary_percent"] if c not in classes]
    classes = [c for c in classes if c != "mean"] + ["mean"]
    rows = []
    for cls in classes:
        for metric in HEADLINES:
            ours = [rec["summary_percent"].get(cls, {}).get(metric) for _, rec in runs]
            pubs = [e.value(metric, cls) for e in entries]
            if all(v is None for v in ours + pubs):
                continue
            row = {"class": cls, "metric": metric}
            row.update({n: v for n, v in zip(names, ours)})
            row.update({e.label: v for e, v in zip(entries, pubs)})
            for n, v in zip(names, ours):
                for e, p in zip(entries, pubs):
                    row[f"{n} − {e.label}"] = None if v is None or p is None else v - p
            rows.append(row)
    df = pd.DataFrame(rows)
    value_cols = [c for c in df.columns if c not in ("class", "metric")]
    df[value_cols] = df[value_cols].astype(float)
    return df.set_index(["class", "metric"])


def comparison_markdown(table, runs, entries, caveat):
    """The Markdown page: mean table, class-wise table, run settings, sources, caveat."""
    flat = table.reset_index()
    flat.index = [f"{c} {m}" if c != "mean" else m for c, m in zip(flat["class"], flat["metric"])]
    flat.index.name = "metric"
    flat = flat.drop(columns=["class", "metric"])
    means = flat[[c == "mean" for c in table.index.get_level_values(0)]]
    with_pub = [any(e.value(m, c) is not None for e in entries) for c, m in table.index]
    per_class = flat[[c != "mean" and p for (c, _), p in zip(table.index, with_pub)]]
    lines = ["# Comparison with published numbers (AP, %)", "",
             "Differences are run minus published, in percentage points; empty: not reported.", "",
             "## Mean over classes", "", markdown_table(means, na=""), ""]
    if len(per_class):
        lines += ["## Class-wise (metrics with published class-wise values; all in the CSV)", "",
                  markdown_table(per_class, na=""), ""]
    lines += ["## Runs", ""]
    for name, rec in runs:
        variant = VARIANT_TEXT.get(rec.get("iou_variant"), str(rec.get("iou_variant")))
        mode = MODE_TEXT.get(rec.get("pose_mode"), str(rec.get("pose_mode")))
        mode = mode.format(thr=rec.get("iou_pose_threshold", 0.1))
        lines.append(f"- `{name}`: {rec.get('n_images', '?')} images; 3D IoU {variant}; {mode}")
    lines += ["", "## Sources", ""]
    for e in entries:
        mark = " (*)" if e.own_evaluation_caveat else ""
        lines.append(f"- {e.label}{mark}: {e.source}")
    if any(e.own_evaluation_caveat for e in entries):
        lines += ["", f"(*) {caveat}"]
    return "\n".join(lines) + "\n"


def plot_comparison(table, path):
    """Grouped bars: mean metrics (top) and class-wise 3D50 / 5°5cm / 10°10cm (bottom)."""
    value_cols = [c for c in table.columns if " − " not in c]
    means = table.xs("mean", level="class") if "mean" in table.index.get_level_values(0) else None
    classes = [c for c in dict.fromkeys(table.index.get_level_values(0)) if c != "mean"]
    fig = Figure(figsize=(12, 8))
    axes = [fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)]
    width = 0.8 / max(1, len(value_cols))

    def bars(ax, labels, values, title):
        x = np.arange(len(labels))
        for i, col in enumerate(value_cols):
            ax.bar(x + (i - (len(value_cols) - 1) / 2) * width, np.nan_to_num(values[:, i]),
                   width, label=col)
        ax.set_xticks(x)
        ax.set_xticklabels(labels, fontsize=8, rotation=30 if len(labels) > 10 else 0)
        ax.set_ylabel("AP (%)")
        ax.set_ylim(0, 100)
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)

    if means is not None:
        bars(axes[0], list(means.index), means[value_cols].to_numpy(float), "mean over classes")
        axes[0].legend(fontsize=7, ncol=2)
    labels, vals = [], []
    for cls in classes:
        for m in CLASS_PLOT_METRICS:
            if (cls, m) in table.index:
                labels.append(f"{cls}\n{m}")
                vals.append(table.loc[(cls, m), value_cols].to_numpy(float))
    if labels:
        bars(axes[1], labels, np.array(vals), "class-wise")
    else:
        axes[1].set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def compare(run_folders, dataset="CAMERA25", out_dir=None, force=False):
    """Compare runs with the published numbers of `dataset` ('CAMERA25', 'REAL275' or 'all').

    Returns (table DataFrame, markdown text); with out_dir, writes comparison.csv,
    comparison.md and comparison.png there atomically.
    """
    runs = [load_run(f) for f in run_folders]
    entries, caveat = published_for(dataset)
    table = comparison_table(runs, entries)
    text = comparison_markdown(table, runs, entries, caveat)

    def build(tmp):
        table.to_csv(os.path.join(tmp, "comparison.csv"), float_format="%.2f")
        with open(os.path.join(tmp, "comparison.md"), "w") as f:
            f.write(text)
        plot_comparison(table, os.path.join(tmp, "comparison.png"))

    if out_dir is not None:
        publish_folder(out_dir, build, force)
    return table, text
