"""`fpc-metrics compare`: evaluation runs side by side with each other and the published numbers.

A run is an `fpc-metrics eval` output folder (its evaluation.json: headline APs and the settings
used). Published numbers come from metrics/data/published.yaml, filtered by dataset, input
modality and method. Every difference (run minus other, percentage points) carries whether the
two numbers are comparable (metrics.comparability). Outputs: comparison.csv (every value, long
form), differences.csv, comparison.md, one plot per dataset and report.html (self-contained).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from nocs.errors import DataError
from nocs.metric_names import HEADLINES
from metrics.compare import plots as compare_plots, report as compare_report
from metrics.compare.comparability import ALL_CLASSES, comparability, entry_settings, run_settings, side_marks
from metrics.compare.published import DATASETS, MODALITY_TEXT, PUBLISHED_PATH, Published, load_published, select
from nocs.output_folder import publish_folder
from nocs.type_aliases import StrPath
from metrics.report.run_files import read_run_record

COMMAND = "fpc-metrics compare"



@dataclass
class Side:
    """One column of numbers: a run or a published entry. values: {class: {metric: AP %}};
    test_set (CAMERA25, REAL275, own renders, other, mixed), training ('CAMERA', 'CAMERA+REAL',
    ...) and modality (rgb | rgbd): None where not recorded."""
    label: str
    group: str
    dataset: str
    settings: object
    values: dict
    entry: object = None
    record: dict = field(default_factory=dict)
    test_set: str | None = None
    training: str | None = None
    modality: str | None = None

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
    """An eval output folder -> (name, record dict, checked: run_files.read_run_record)."""
    return os.path.basename(os.path.normpath(folder)), read_run_record(folder)


def run_sides(runs: Any) -> Any:
    """[(name, record)] -> [Side]; repeated names get ' [i]' appended."""
    names = [n for n, _ in runs]
    if len(set(names)) != len(names):
        names = [f"{n} [{i + 1}]" for i, n in enumerate(names)]
    out = []
    for name, (_, rec) in zip(names, runs):
        values = {c: {m: v for m, v in row.items() if v is not None and m in HEADLINES}
                  for c, row in rec["summary_percent"].items()}
        scored = rec.get("scored") or {}
        out.append(Side(name, "run", "", run_settings(rec), values, record=rec,
                        test_set=scored.get("test_set"), training=scored.get("training_data"),
                        modality=rec.get("modality")))
    return out


def entry_side(entry: Published) -> Any:
    """A Published entry -> Side."""
    return Side(entry.label, entry.modality, entry.dataset, entry_settings(entry),
                {"mean": dict(entry.mean), **{c: dict(v) for c, v in entry.classes.items()}},
                entry=entry, test_set=entry.dataset,
                training=None if entry.training_sets == "unknown" else entry.training_sets,
                modality=entry.modality)


def _agreed(values: list[Any]) -> Any:
    """The one value all runs have, else None."""
    return values[0] if len(set(values)) == 1 else None


def default_dataset(runs: list[Side]) -> tuple[str, str]:
    """--dataset when not given -> (dataset, the line saying why): the runs' test set where it is
    a published one, else all."""
    sets = [r.test_set for r in runs]
    one = _agreed(sets)
    if one in DATASETS:
        return one, f"--dataset {one}: the runs' test set (--dataset all shows every row)"
    if one is not None:
        why = f"the runs' test set ({one}) has no published rows"
    elif all(s is not None for s in sets):
        why = f"the runs were scored on different test sets ({', '.join(dict.fromkeys(str(s) for s in sets))})"
    else:
        why = "the runs' test set is not recorded (result files without fpc-infer's infer_config.json)"
    return "all", f"--dataset all: {why}"


def default_modality(runs: list[Side]) -> tuple[str | None, str]:
    """--modality when not given -> (modality or None for both, the line saying why)."""
    one = _agreed([r.modality for r in runs])
    if one is not None:
        return one, (f"--modality {one}: the runs' input, {MODALITY_TEXT[one]} "
                     "(--modality all adds the other input's rows)")
    return None, "--modality all: the runs' input is not recorded or differs"


def values_table(runs: Any, published: Any) -> Any:
    """Every number, long form: one row per (side, class, metric)."""
    rows = []
    for side in runs + published:
        e = side.entry
        for cls, table in side.values.items():
            for metric, value in table.items():
                rows.append({"label": side.label, "kind": "run" if side.is_run else "published",
                             "modality": side.modality or "",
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
                                 "reason": reason, "like_for_like": "; ".join(side_marks(run, other))})
    return pd.DataFrame(rows, columns=["run", "other", "other_kind", "dataset", "class", "metric",
                                       "run_value", "other_value", "difference", "comparable",
                                       "reason", "like_for_like"])


def build_comparison(run_folders: Any, dataset: str | None = "all", modality: str | None = "all",
                     methods: Any | None = None, path: StrPath = PUBLISHED_PATH) -> Any:
    """Load runs and published numbers (filtered) -> Comparison. DataError on bad input.
    dataset / modality None: the runs' own (default_dataset, default_modality; a note says so);
    'all': every one."""
    if not run_folders:
        raise DataError("<runs>", "no eval folders given")
    runs = run_sides([load_run(f) for f in run_folders])
    table = load_published(path)
    notes = []
    if dataset is None:
        dataset, line = default_dataset(runs)
        notes.append(line)
    if modality is None:
        modality, line = default_modality(runs)
        notes.append(line)
    entries = select(table, dataset, modality, methods, path)
    order = {g: i for i, g in enumerate(compare_report.GROUPS)}
    published = sorted((entry_side(e) for e in entries),
                       key=lambda s: (DATASETS.index(s.dataset), order[s.group]))
    datasets = list(DATASETS) if dataset == "all" else [dataset]
    ref = runs[0]
    if published and ref.test_set is None:
        notes.append(f"{ref.label}: its test set is not recorded, so rows are not checked for it")
    if published and ref.training is None:
        notes.append(f"{ref.label}: its checkpoint's training data is not recorded, so rows are "
                     "not checked for it")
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


def compare(run_folders: Any, dataset: str | None = "all", out_dir: StrPath | None = None, force: bool = False,
            modality: str | None = "all", methods: Any | None = None,
            path: StrPath = PUBLISHED_PATH) -> Any:
    """Compare runs with each other and the published numbers.

    dataset: 'CAMERA25' | 'REAL275' | 'all' | None (the runs' test set where it is one of those);
    modality: 'rgb' | 'rgbd' | 'all' | None (the runs' input); methods: None or method names. Returns (Comparison, Markdown text); with out_dir writes comparison.csv,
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
