"""The comparison as text: Markdown (comparison.md, printed) and a self-contained report.html.

Both are rendered from the same table descriptions: a header and rows, each row a group title
("group", text) or (css, [cells]) with cells as metrics.html_page.cell(text, status, reason).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from metrics import html_page as hp
from metrics.comparability import LEGEND, MARKERS, comparability
from metrics.compare_plots import section_metrics
from metrics.published import MODALITY_TEXT
from metrics.report_files import MODE_TEXT, VARIANT_TEXT
from nocs.type_aliases import StrPath

TITLE = "Comparison with the published numbers (AP, %)"
GROUPS = ("run", "rgb", "rgbd")
GROUP_TITLES = {"run": "Runs (this evaluation)", "rgb": "RGB input (published)",
                "rgbd": "RGB-D input (published)"}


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
    return hp.cell(f"{a - b:+.2f}{MARKERS[status]}", status, reason)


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


def main_table(comp: Any, sides: Any, refs: Any) -> Any:
    """Mean over classes: every run and published entry of a dataset, metrics as columns."""
    metrics = section_metrics(comp.runs, sides)
    ref = comp.runs[0]
    header = ["method", "input", "source"] + metrics
    rows = []
    for title, group in _grouped(comp.runs, sides):
        rows.append(("group", title))
        for s in group:
            cells = [s.label, "" if s.is_run else MODALITY_TEXT[s.entry.modality],
                     "" if s.is_run else f"[{refs[id(s)]}]"]
            for m in metrics:
                v = s.value(m)
                status, reason = ("yes", "") if s is ref or v is None else \
                    comparability(ref.settings, s.settings, m)
                cells.append(hp.cell(fmt_value(s, v) + (MARKERS[status] if v is not None else ""),
                                     status if v is not None else "", reason))
            rows.append(("run" if s.is_run else "", cells))
    return header, rows


def diff_table(comp: Any, run: Any, sides: Any, refs: Any) -> Any:
    """`run` minus every other run and published entry of the section (mean, pp)."""
    metrics = section_metrics(comp.runs, sides)
    others = [r for r in comp.runs if r is not run]
    header = ["other", "source"] + metrics
    rows = []
    for title, group in _grouped(others, sides):
        rows.append(("group", title))
        for s in group:
            cells = [s.label, "" if s.is_run else f"[{refs[id(s)]}]"]
            rows.append(("", cells + [diff_cell(run, s, m) for m in metrics]))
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


def run_lines(comp: Any) -> list[str]:
    """One line per run: images, IoU variant, pose mode, classes."""
    out = []
    for r in comp.runs:
        rec = r.record
        variant = VARIANT_TEXT.get(rec.get("iou_variant"), str(rec.get("iou_variant")))
        mode = MODE_TEXT.get(rec.get("pose_mode"), str(rec.get("pose_mode")))
        mode = mode.format(thr=rec.get("iou_pose_threshold", 0.1))
        out.append(f"{r.label}: {rec.get('n_images', '?')} images, {len(r.settings.classes)} classes; "
                   f"3D IoU {variant}; {mode}")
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


def legend_lines() -> list[str]:
    return [f"{MARKERS[k]} {v}" for k, v in LEGEND.items()] + [
        "Differences are run minus other, in percentage points. Markers are relative to the "
        "first run's settings in the main tables, to each run's in its own differences table.",
        "\"5°\" / \"10°\": rotation-only AP; \"2cm\" / \"10cm\": translation-only AP."]


def _md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        if row[0] == "group":
            lines.append(f"| **{row[1]}** |" + " |" * (len(header) - 1))
            continue
        texts = [c["text"] if isinstance(c, dict) else str(c) for c in row[1]]
        lines.append("| " + " | ".join(texts) + " |")
    return "\n".join(lines)


def _sections(comp: Any, refs: Any) -> Any:
    """[(level, title, kind, payload)]: the report's blocks in order, shared by both renderers."""
    blocks = []
    for ds, sides in comp.sections():
        name = ds or "Runs"
        blocks.append((2, name if ds else "Runs (no published entry selected)", "plot", ds))
        blocks.append((3, "Mean over classes", "table", main_table(comp, sides, refs)))
        if sides:
            for run in comp.runs:
                blocks.append((3, f"Differences: {run.label} minus each", "table",
                               diff_table(comp, run, sides, refs)))
            ct = class_table(comp, sides)
            if ct:
                blocks.append((3, "Class-wise (where the sources give class values)", "table", ct))
    rt = runs_table(comp)
    if rt:
        blocks.append((2, "Runs side by side", "table", rt))
    return blocks


def markdown(comp: Any) -> str:
    """The Markdown page (comparison.md; also printed by the CLI)."""
    refs = ref_numbers(comp)
    lines = [f"# {TITLE}", "", "Runs:", ""] + [f"- {t}" for t in run_lines(comp)] + [""]
    lines += ["Legend:", ""] + [f"- {t}" for t in legend_lines()] + [""]
    if comp.notes:
        lines += ["Class sets:", ""] + [f"- {t}" for t in comp.notes] + [""]
    for level, title, kind, payload in _sections(comp, refs):
        lines.append(f"{'#' * level} {title}")
        lines.append("")
        if kind == "table":
            lines += [_md_table(*payload), ""]
    lines += ["## Sources", ""]
    for n, heading, details in source_lines(comp, refs):
        lines.append(f"[{n}] {heading}")
        lines += [f"    - {d}" for d in details]
    if comp.not_recorded:
        lines += ["", "## Asked for but not recorded", ""]
        lines += [f"- {n['source']}: {n['reason']}" for n in comp.not_recorded]
    return "\n".join(lines) + "\n"


def html(comp: Any, folder: StrPath, plots: Any) -> str:
    """report.html: the same content with the plots (files in `folder`, by dataset) embedded."""
    refs = ref_numbers(comp)
    parts = ["<h2>Runs</h2>", hp.bullet_list([hp.esc(t) for t in run_lines(comp)]),
             "<h2>Legend</h2>", hp.bullet_list([hp.esc(t) for t in legend_lines()])]
    if comp.notes:
        parts += ["<h2>Class sets</h2>", hp.bullet_list([hp.esc(t) for t in comp.notes])]
    for level, title, kind, payload in _sections(comp, refs):
        parts.append(f"<h{level}>{hp.esc(title)}</h{level}>")
        if kind == "table":
            header, rows = payload
            parts.append(hp.table(header, rows, text_columns=2))
        elif payload in plots:
            with open(os.path.join(folder, plots[payload]), "rb") as f:
                parts.append(hp.figure(f.read(), plots[payload],
                                       f"{plots[payload]}: mean AP per metric; hatched bars are not "
                                       "comparable with the first run (// ) or have unknown settings (..)."))
    parts.append("<h2>Sources</h2>")
    items = []
    for n, heading, details in source_lines(comp, refs):
        items.append(f"<b>[{n}] {hp.esc(heading)}</b>" + hp.bullet_list([hp.esc(d) for d in details]))
    parts.append(hp.bullet_list(items) if items else "<p>No published entry selected.</p>")
    if comp.not_recorded:
        parts += ["<h2>Asked for but not recorded</h2>", hp.bullet_list(
            [f"{hp.esc(n['source'])}: {hp.esc(n['reason'])}" for n in comp.not_recorded])]
    return hp.page(TITLE, parts)
