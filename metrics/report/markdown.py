"""Blocks (metrics.report.blocks) -> Markdown text; the one Markdown table writer."""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from metrics.report.blocks import (Block, Bullets, Figure, Heading, Paragraph, Table, cell_text,
                                   dataframe_table)


def table(t: Table) -> str:
    """A Table -> Markdown table (a group row: its label in bold in the first column)."""
    n = len(t.header)
    lines = ["| " + " | ".join(t.header) + " |", "|" + "---|" * n]
    for row in t.rows:
        if isinstance(row, tuple) and row[0] == "group":
            lines.append(f"| **{row[1]}** |" + " |" * (n - 1))
            continue
        cells = row[1] if isinstance(row, tuple) else row
        lines.append("| " + " | ".join(cell_text(c) for c in cells) + " |")
    return "\n".join(lines)


def markdown_table(df: pd.DataFrame, digits: int = 2, na: str = "nan") -> str:
    """DataFrame -> Markdown table (blocks.dataframe_table's number format)."""
    return table(dataframe_table(df, digits, na))


def _bullets(b: Bullets) -> str:
    lines = []
    for item in b.items:
        if isinstance(item, tuple):
            lines.append(f"- **{item[0]}**")
            lines += [f"    - {d}" for d in item[1]]
        else:
            lines.append(f"- `{item}`" if b.code else f"- {item}")
    return "\n".join(lines)


def block(b: Block) -> str:
    """One block -> Markdown (no trailing newline)."""
    if isinstance(b, Heading):
        return f"{'#' * b.level} {b.text}"
    if isinstance(b, Paragraph):
        return b.text
    if isinstance(b, Bullets):
        return _bullets(b)
    if isinstance(b, Table):
        return table(b)
    if isinstance(b, Figure):
        return f"![{b.file}]({b.file})\n\n{b.file}: {b.caption}"
    raise TypeError(f"not a report block: {b!r}")


def render(title: str, blocks: Sequence[Block]) -> str:
    """The Markdown document: the title, then every block, separated by blank lines."""
    return "\n\n".join([f"# {title}"] + [block(b) for b in blocks]) + "\n"
