"""The comparison as text: Markdown (comparison.md, printed) and a self-contained report.html.

Both are rendered from one block list (metrics.report.blocks); a table's rows are group titles
("group", text) or (css, [cells]) with cells as metrics.report.blocks.cell(text, status, reason).
"""

from __future__ import annotations

from typing import Any

from metrics.compare.comparability import LEGEND, MARKERS, ROW_MARKS, comparability, side_marks
from metrics.compare.plots import section_metrics
from metrics.compare.published import MODALITY_TEXT
from metrics.report import html as hp, markdown as md
from metrics.report.blocks import Block, Bullets, Figure, Heading, Paragraph, Table, cell
from metrics.report.eval_report import MODE_TEXT, VARIANT_TEXT
from nocs.type_aliases import StrPath

TITLE = "Comparison with the published numbers (AP, %)"
GROUPS = ("run", "rgb", "rgbd")
GROUP_TITLES = {"run": "Runs (this evaluation)", "rgb": "RGB input (published)",
                "rgbd": "RGB-D input (published)"}
PLOT_CAPTION = ("mean AP per metric; hatched bars are not comparable with the first run (// ) or "
                "have unknown settings (..).")


def decimals(side: Any) -> int:
    """Decimals to print a side's numbers with: 2 for runs; for a published entry its source's
    precision (2 if any of its values has two decimals, else 1)."""
    if side.is_run:
        return 2
    values = [v for table in side.values.values() for v in table.values()]
    return 2 if any(abs(v * 10 - round(v * 10)) > 1e-6 for v in values) else 1


def fmt_value(side: Any, value: Any) -> str:
    return "" if value is None else f"{value:.{decimals(side)}f}"


def diff_cell(run: Any, other: Any, metric: str, class_name: str = "mean") -> str | dict[str, str]:
    """Cell of `run` minus `other` (pp) with its comparability mark; '' where either is missing."""
    a, b = run.value(metric, class_name), other.value(metric, class_name)
    if a is None or b is None:
        return ""
    status, reason = comparability(run.settings, other.settings, metric, class_name)
    return cell(f"{a - b:+.2f}{MARKERS[status]}", status, reason)


def ref_numbers(comp: Any) -> Any:
    """{id(published side): n}, numbered in report order from 1."""
    return {id(s): i + 1 for i, s in enumerate(comp.published)}


def _grouped(runs: Any, published: Any) -> Any:
    """[(group title, [sides])] for the non-empty groups, runs first."""
    out = []
    for g in GROUPS:
        sides = runs if g == "run" else [s for s in published if s.group == g]
        if sides:
            out.append((GROUP_TITLES[g], sides))
    return out


def marks_cell(run: Any, other: Any) -> str | dict[str, str]:
    """The like-for-like cell of `other` beside `run`: its ROW_MARKS, '' where none."""
    marks = side_marks(run, other)
    return cell("; ".join(marks), "no" if marks else "", " ".join(ROW_MARKS[m] for m in marks)) if marks else ""


def _input_text(side: Any) -> str:
    return MODALITY_TEXT.get(side.modality, "") if side.modality else ""


def main_table(comp: Any, sides: Any, refs: Any) -> Any:
    """Mean over classes: every run and published entry of a dataset, metrics as columns, and
    what is not like for like with the first run (test set, training data)."""
    metrics = section_metrics(comp.runs, sides)
    ref = comp.runs[0]
    header = ["method", "input", "source"] + metrics + ["like for like"]
    rows = []
    for title, group in _grouped(comp.runs, sides):
        rows.append(("group", title))
        for s in group:
            cells = [s.label, _input_text(s), "" if s.is_run else f"[{refs[id(s)]}]"]
            for m in metrics:
                v = s.value(m)
                status, reason = ("yes", "") if s is ref or v is None else \
                    comparability(ref.settings, s.settings, m)
                cells.append(cell(fmt_value(s, v) + (MARKERS[status] if v is not None else ""),
                                     status if v is not None else "", reason))
            cells.append("" if s is ref else marks_cell(ref, s))
            rows.append(("run" if s.is_run else "", cells))
    return header, rows


def diff_table(comp: Any, run: Any, sides: Any, refs: Any) -> Any:
    """`run` minus every other run and published entry of the section (mean, pp)."""
    metrics = section_metrics(comp.runs, sides)
    others = [r for r in comp.runs if r is not run]
    header = ["other", "source"] + metrics + ["like for like"]
    rows = []
    for title, group in _grouped(others, sides):
        rows.append(("group", title))
        for s in group:
            cells = [s.label, "" if s.is_run else f"[{refs[id(s)]}]"]
            rows.append(("", cells + [diff_cell(run, s, m) for m in metrics] + [marks_cell(run, s)]))
    return header, rows


def class_table(comp: Any, sides: Any) -> Any:
    """Class-wise values where the sources give them, runs beside, first run's differences."""
    with_classes = [s for s in sides if len(s.values) > 1]
    if not with_classes:
        return None
    keys = []
    for s in with_classes:
        keys += [(c, m) for c, t in s.values.items() if c != "mean" for m in t if (c, m) not in keys]
    ref = comp.runs[0]
    header = ["class", "metric"] + [r.label for r in comp.runs] + [s.label for s in with_classes] + \
             [f"{ref.label} − {s.label}" for s in with_classes]
    rows = []
    for c, m in keys:
        cells = [c, m] + [fmt_value(r, r.value(m, c)) for r in comp.runs]
        cells += [fmt_value(s, s.value(m, c)) for s in with_classes]
        rows.append(("", cells + [diff_cell(ref, s, m, c) for s in with_classes]))
    return header, rows


def runs_table(comp: Any) -> Any:
    """Two or more runs side by side, every class and metric, each run minus the first."""
    if len(comp.runs) < 2:
        return None
    first = comp.runs[0]
    classes = [c for c in first.values if c != "mean"] + ["mean"]
    for r in comp.runs[1:]:
        classes[-1:-1] = [c for c in r.values if c not in classes]
    header = ["class", "metric"] + [r.label for r in comp.runs] + \
             [f"{r.label} − {first.label}" for r in comp.runs[1:]]
    rows = []
    for c in classes:
        metrics = [m for m in section_metrics(comp.runs, []) if any(r.value(m, c) is not None for r in comp.runs)]
        for m in metrics:
            cells = [c, m] + [fmt_value(r, r.value(m, c)) for r in comp.runs]
            rows.append(("", cells + [diff_cell(r, first, m, c) for r in comp.runs[1:]]))
    return header, rows


def run_lines(comp: Any) -> list[Any]:
    """Per run: images, IoU variant, pose mode, classes; then what it scored (test set, datasets,
    checkpoints and their training data, input)."""
    out: list[Any] = []
    for r in comp.runs:
        rec = r.record
        variant = VARIANT_TEXT.get(rec.get("iou_variant"), str(rec.get("iou_variant")))
        mode = MODE_TEXT.get(rec.get("pose_mode"), str(rec.get("pose_mode")))
        mode = mode.format(thr=rec.get("iou_pose_threshold", 0.1))
        scored = rec.get("scored") or {}
        details = [f"input: {_input_text(r) or 'not recorded'}; test set: {r.test_set or 'not recorded'}; "
                   f"training data: {r.training or 'not recorded'}"]
        details += [f"dataset: {d.get('path')} ({d.get('kind')}, {d.get('views')} views)"
                    for d in scored.get("datasets", [])]
        for c in scored.get("checkpoints", []):
            parts = c.get("training_data")
            trained = ("; ".join(f"{p.get('path')} ({p.get('kind')})" for p in parts) if parts
                       else f"not recorded (its recipe's data.train: {c.get('train_paths')})")
            details.append(f"checkpoint: {c.get('path')}, sha256 {c.get('sha256')}; trained on {trained}")
        out.append((f"{r.label}: {rec.get('n_images', '?')} images, {len(r.settings.classes)} classes; "
                    f"3D IoU {variant}; {mode}", details))
    return out


def source_lines(comp: Any, refs: Any) -> list[tuple[int, str, list[str]]]:
    """[(n, heading, detail lines)] for every published entry shown."""
    kind = {"ap": "score-ranked AP", "fraction": "correct / total fraction, not AP"}
    out = []
    for s in comp.published:
        e = s.entry
        details = [f"source: {e.source}",
                   f"input {MODALITY_TEXT[e.modality]}; training: {e.training_data}; 3D IoU: "
                   f"{e.iou_variant}; pose: {e.pose_mode}; metric: {kind[e.metric_kind]}",
                   f"verified: {e.verified} ({e.verification})"]
        if e.note:
            details.append(f"note: {e.note}")
        out.append((refs[id(s)], f"{e.label}, {e.dataset}", details))
    return out


def blank_lines(comp: Any) -> list[str]:
    """Why cells are blank: a published row's source gives no value; a run's NaN (its classes
    with predictions but no ground truth, named per run)."""
    out = ["A blank cell: no value. For a published row, its source gives none; for a run, the AP "
           "is NaN: a class without ground truth (but with predictions) has no defined AP, as in "
           "the NOCS reference, and makes the mean of that metric NaN too."]
    for r in comp.runs:
        nan = [c for c, row in r.record["summary_percent"].items()
               if c != "mean" and any(v is None for v in row.values())]
        if nan:
            out.append(f"{r.label}: no ground truth for {', '.join(nan)} (NaN cells blank).")
    return out


def legend_lines(comp: Any) -> list[str]:
    return [f"{MARKERS[k]} {v}" for k, v in LEGEND.items()] + [
        f"like for like: \"{k}\": {v}" for k, v in ROW_MARKS.items()] + blank_lines(comp) + [
        "Differences are run minus other, in percentage points. Markers are relative to the "
        "first run's settings in the main tables, to each run's in its own differences table.",
        "\"5°\" / \"10°\": rotation-only AP; \"2cm\" / \"10cm\": translation-only AP."]


def _table(header_rows: Any) -> Table:
    header, rows = header_rows
    return Table(header, rows, text_columns=2)


def blocks(comp: Any, plots: dict[str, str]) -> list[Block]:
    """The report's blocks in order, rendered to comparison.md and report.html; plots: {dataset:
    PNG file name} of the plots written beside (none: no figures)."""
    refs = ref_numbers(comp)
    out: list[Block] = [Heading(2, "Runs"), Bullets(run_lines(comp)),
                        Heading(2, "Legend"), Bullets(legend_lines(comp))]
    if comp.notes:
        out += [Heading(2, "Notes"), Bullets(list(comp.notes))]
    for ds, sides in comp.sections():
        out.append(Heading(2, ds if ds else "Runs (no published entry selected)"))
        if ds in plots:
            out.append(Figure(plots[ds], PLOT_CAPTION))
        out += [Heading(3, "Mean over classes"), _table(main_table(comp, sides, refs))]
        if sides:
            for run in comp.runs:
                out += [Heading(3, f"Differences: {run.label} minus each"),
                        _table(diff_table(comp, run, sides, refs))]
            ct = class_table(comp, sides)
            if ct:
                out += [Heading(3, "Class-wise (where the sources give class values)"),
                        _table(ct)]
    rt = runs_table(comp)
    if rt:
        out += [Heading(2, "Runs side by side"), _table(rt)]
    sources = [(f"[{n}] {heading}", details) for n, heading, details in source_lines(comp, refs)]
    out += [Heading(2, "Sources"), Bullets(sources) if sources else Paragraph("No published entry selected.")]
    if comp.not_recorded:
        out += [Heading(2, "Asked for but not recorded"),
                Bullets([f"{n['source']}: {n['reason']}" for n in comp.not_recorded])]
    return out


def console_blocks(comp: Any) -> list[Block]:
    """The short form the command prints: the notes, each section's mean table, the legend of
    its marks (the provenance, differences and sources stay in the report)."""
    refs = ref_numbers(comp)
    out: list[Block] = [Bullets(list(comp.notes))] if comp.notes else []
    for ds, sides in comp.sections():
        out += [Heading(2, ds if ds else "Runs (no published entry selected)"),
                _table(main_table(comp, sides, refs))]
    return out + [Bullets(legend_lines(comp)[:-2])]


def console(comp: Any) -> str:
    """The short Markdown text `fpc-metrics compare` prints."""
    return md.render(TITLE, console_blocks(comp))


def markdown(comp: Any, plots: dict[str, str]) -> str:
    """comparison.md (also printed by the CLI)."""
    return md.render(TITLE, blocks(comp, plots))


def html(comp: Any, folder: StrPath, plots: dict[str, str]) -> str:
    """report.html: the same blocks, the plots (files in `folder`) embedded."""
    return hp.render(TITLE, blocks(comp, plots), folder)
