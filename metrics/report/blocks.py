"""A report's content as a list of blocks, rendered by metrics.report.markdown and metrics.report.html.

Both renderers write every block, so the Markdown and HTML files of a report carry the same text
and numbers. Numbers are formatted once, where the blocks are built (fmt_number, dataframe_table).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Union

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Heading:
    level: int                     # 2: section, 3: subsection (the title is the page's level 1)
    text: str


@dataclass(frozen=True)
class Paragraph:
    text: str
    small: bool = False            # a note (HTML: smaller type)


@dataclass(frozen=True)
class Bullets:
    """items: text, or (heading, [sub-items]) for a nested list; code: items are names (files)."""
    items: Sequence[Any]
    code: bool = False


@dataclass(frozen=True)
class Table:
    """header: [str]; rows: [[str | cell()]] or ("group", label) / (css, [cells]) tuples; the first
    `text_columns` columns are left-aligned text (HTML)."""
    header: Sequence[str]
    rows: Sequence[Any]
    text_columns: int = 1


@dataclass(frozen=True)
class Figure:
    """A PNG of the report's folder: Markdown links it, HTML embeds it."""
    file: str
    caption: str


Block = Union[Heading, Paragraph, Bullets, Table, Figure]


def cell(text: str, css: str = "", title: str = "") -> dict[str, str]:
    """A table cell with a CSS class (HTML) and a tooltip (HTML title) beside its text."""
    return {"text": text, "css": css, "title": title}


def cell_text(c: Any) -> str:
    """A cell (str or cell()) -> its text."""
    return c["text"] if isinstance(c, dict) else str(c)


def fmt_number(value: Any, digits: int = 2, signed: bool = False, na: str = "") -> str:
    """Float -> text with `digits` decimals (`na` for None / NaN)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return na
    return f"{value:+.{digits}f}" if signed else f"{value:.{digits}f}"


def dataframe_table(df: pd.DataFrame, digits: int = 2, na: str = "nan") -> Table:
    """DataFrame -> Table: the index as the first column; floats with `digits` decimals (NaN as
    `na`), integers and text as they are."""
    header = [df.index.name or ""] + [str(c) for c in df.columns]
    rows = []
    for idx, *values in df.itertuples(name=None):        # per column: ints stay ints
        cells = [str(idx)]
        for v in values:
            if isinstance(v, (float, np.floating)):
                cells.append(fmt_number(float(v), digits, na=na))
            else:
                cells.append(str(v))
        rows.append(cells)
    return Table(header, rows)
