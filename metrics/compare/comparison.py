"""`fpc-metrics compare`: evaluation runs side by side with each other and the published numbers.

A run is an `fpc-metrics eval` output folder (its evaluation.json: headline APs and the settings
used). Published numbers come from metrics/data/published.yaml, filtered by dataset, input
modality and method. Every difference (run minus other, percentage points) carries whether the
two numbers are comparable (metrics.comparability). Outputs: comparison.csv (every value, long
form), differences.csv, comparison.md, one plot per dataset and report.html (self-contained).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from nocs.errors import DataError
from nocs.metric_names import HEADLINES
from metrics.compare import plots as compare_plots, report as compare_report
from metrics.compare.comparability import ALL_CLASSES, comparability, entry_settings, run_settings
from metrics.compare.published import DATASETS, PUBLISHED_PATH, Published, load_published, select
from nocs.output_folder import publish_folder
from nocs.type_aliases import StrPath
from metrics.report.run_files import RUN_JSON

COMMAND = "fpc-metrics compare"



@dataclass
class Side:
    """One column of numbers: a run or a published entry. values: {class: {metric: AP %}}."""
    label: str
    group: str
    dataset: str
    settings: object
    values: dict
    entry: object = None
    record: dict = field(default_factory=dict)

    @property
    def is_run(self) -> bool:
        return self.group == "run"

    def value(self, metric: str, class_name: str = "mean") -> float | None:
        return self.values.get(class_name, {}).get(metric)


@dataclass
class Comparison:
    """Runs, the selected published entries, and the long-form tables built from them."""
    runs: list
    published: list
    datasets: list
    not_recorded: list
    values: pd.DataFrame
    differences: pd.DataFrame
    notes: list = field(default_factory=list)   # lines on what was left out and why

    def sections(self) -> Any:
        """[(dataset, [published sides of it])] in DATASETS order; one ('', []) if none selected."""
        out = [(d, [p for p in self.published if p.dataset == d]) for d in self.datasets]
        return [(d, ps) for d, ps in out if ps] or [("", [])]


def load_run(folder: StrPath) -> Any:
    """An eval output folder -> (name, record dict). DataError if it is not one."""
    path = os.path.join(folder, RUN_JSON)
    try:
        with open(path, encoding="utf-8") as f:
            record = json.load(f)
    except FileNotFoundError:
        raise DataError(folder, f"not an fpc-metrics eval folder (no {RUN_JSON})") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataError(path, f"unreadable ({err})") from None
    if not isinstance(record, dict) or not isinstance(record.get("summary_percent"), dict):
        raise DataError(path, "lacks 'summary_percent'")
    for key in ("iou_variant", "pose_mode"):
        if key not in record:
            raise DataError(path, f"lacks {key!r}")
    return os.path.basename(os.path.normpath(folder)), record


def run_sides(runs: Any) -> Any:
    """[(name, record)] -> [Side]; repeated names get ' [i]' appended."""
    names = [n for n, _ in runs]
    if len(set(names)) != len(names):
        names = [f"{n} [{i + 1}]" for i, n in enumerate(names)]
    out = []
    for name, (_, rec) in zip(names, runs):
        values = {c: {m: v for m, v in row.items() if v is not None and m in HEADLINES}
                  for c, row in rec["summary_percent"].items()}
        out.append(Side(name, "run", "", run_settings(rec), values, record=rec))
    return out


def entry_side(entry: Published) -> Any:
    """A Published entry -> Side."""
    return Side(entry.label, entry.modality, entry.dataset, entry_settings(entry),
                {"mean": dict(entry.mean), **{c: dict(v) for c, v in entry.classes.items()}},
                entry=entry)


def values_table(runs: Any, published: Any) -> Any:
    """Every number, long form: one row per (side, class, metric)."""
    rows = []
    for side in runs + published:
        e = side.entry
        for cls, table in side.values.items():
            for metric, value in table.items():
                rows.append({"label": side.label, "kind": "run" if side.is_run else "published",
                             "modality": "" if side.is_run else e.modality,
                             "dataset": side.dataset, "class": cls, "metric": metric, "value": value,
                             "iou_variant": side.settings.iou_variant,
                             "pose_mode": side.settings.pose_mode,
                             "metric_kind": side.settings.metric_kind,
                             "verified": "" if side.is_run else e.verified})
    return pd.DataFrame(rows, columns=["label", "kind", "modality", "dataset", "class", "metric",
                                       "value", "iou_variant", "pose_mode", "metric_kind", "verified"])


def differences_table(runs: Any, published: Any) -> Any:
    """Each run minus every other run and published entry, where both have the number."""
    rows = []
    for run in runs:
        for other in [r for r in runs if r is not run] + published:
            for cls, table in other.values.items():
                for metric, other_value in table.items():
                    value = run.value(metric, cls)
                    if value is None:
                        continue
                    status, reason = comparability(run.settings, other.settings, metric, cls)
                    rows.append({"run": run.label, "other": other.label,
                                 "other_kind": "run" if other.is_run else "published",
                                 "dataset": other.dataset, "class": cls, "metric": metric,
                                 "run_value": value, "other_value": other_value,
                                 "difference": value - other_value, "comparable": status,
                                 "reason": reason})
    return pd.DataFrame(rows, columns=["run", "other", "other_kind", "dataset", "class", "metric",
                                       "run_value", "other_value", "difference", "comparable",
                                       "reason"])


def build_comparison(run_folders: Any, dataset: str = "all", modality: str | None = None,
                     methods: Any | None = None, path: StrPath = PUBLISHED_PATH) -> Any:
    """Load runs and published numbers (filtered) -> Comparison. DataError on bad input."""
    if not run_folders:
        raise DataError("<runs>", "no eval folders given")
    runs = run_sides([load_run(f) for f in run_folders])
    table = load_published(path)
    entries = select(table, dataset, modality, methods, path)
    order = {g: i for i, g in enumerate(compare_report.GROUPS)}
    published = sorted((entry_side(e) for e in entries),
                       key=lambda s: (DATASETS.index(s.dataset), order[s.group]))
    datasets = list(DATASETS) if dataset == "all" else [dataset]
    notes = []
    own = [r for r in runs if r.settings.own_table]
    if own and published:
        said = "; ".join(f"{r.label}: {', '.join(r.settings.classes)}" for r in own)
        if len(own) == len(runs):
            notes.append(f"published rows left out: they are over the six NOCS categories "
                         f"({', '.join(ALL_CLASSES)}), the runs over their own ({said})")
            published = []
        else:
            notes.append(f"published rows are over the six NOCS categories: marked not comparable (†) "
                         f"for the runs with their own categories ({said})")
    return Comparison(runs, published, datasets, table.not_recorded,
                      values_table(runs, published), differences_table(runs, published), notes)


def compare(run_folders: Any, dataset: str = "all", out_dir: StrPath | None = None, force: bool = False,
            modality: str | None = None, methods: Any | None = None,
            path: StrPath = PUBLISHED_PATH) -> Any:
    """Compare runs with each other and the published numbers.

    dataset: 'CAMERA25' | 'REAL275' | 'all'; modality: None | 'rgb' | 'rgbd'; methods: None or
    method names. Returns (Comparison, Markdown text); with out_dir writes comparison.csv,
    differences.csv, comparison.md, comparison_<dataset>.png and report.html there atomically.
    """
    comp = build_comparison(run_folders, dataset, modality, methods, path)
    plots = {} if out_dir is None else {ds: name for name, ds, _ in compare_plots.plot_names(comp)}
    text = compare_report.markdown(comp, plots)

    def build(tmp: Any) -> None:
        comp.values.to_csv(os.path.join(tmp, "comparison.csv"), index=False)
        comp.differences.to_csv(os.path.join(tmp, "differences.csv"), index=False, float_format="%.4f")
        with open(os.path.join(tmp, "comparison.md"), "w", encoding="utf-8") as f:
            f.write(text)
        for name, ds, sides in compare_plots.plot_names(comp):
            compare_plots.plot_section(comp.runs, sides, ds, os.path.join(tmp, name))
        with open(os.path.join(tmp, "report.html"), "w", encoding="utf-8") as f:
            f.write(compare_report.html(comp, tmp, plots))

    if out_dir is not None:
        publish_folder(out_dir, build, force, run_folders, COMMAND)
    return comp, text
