"""Blocks (metrics.report.blocks) -> a self-contained HTML page: tables, PNGs embedded as data URIs.

A page opens offline in any browser: no external file, script, font or style sheet.
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Iterable, Sequence

from nocs.type_aliases import StrPath
from metrics.report.blocks import Block, Bullets, Figure, Heading, Paragraph, Table, cell

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto;
       max-width: 1400px; padding: 0 1em; color: #111; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { font-size: 1.3em; margin-top: 1.6em; } h3 { font-size: 1.1em; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em; font-size: 0.88em; }
th, td { border: 1px solid #ccc; padding: 2px 7px; text-align: right; white-space: nowrap; }
th { background: #eee; } td.text, th.text { text-align: left; white-space: normal; }
tr.group td { background: #f4f4f4; font-weight: bold; text-align: left; }
tr.run td { font-weight: bold; }
td.no { color: #888; } td.unknown { color: #555; font-style: italic; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #444; }
.small { font-size: 0.85em; color: #333; } li { margin: 0.2em 0; }
"""


def esc(text: str) -> str:
    """Text -> HTML-escaped text."""
    return html.escape(str(text), quote=True)


def png_data_uri(png_bytes: bytes) -> str:
    """PNG file content -> 'data:image/png;base64,...'."""
    return "data:image/png;base64," + base64.b64encode(png_bytes).decode("ascii")


def figure(png_bytes: bytes, alt: str, caption: str = "") -> str:
    """<figure> with the PNG embedded (no file reference)."""
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    return f'<figure><img src="{png_data_uri(png_bytes)}" alt="{esc(alt)}">{cap}</figure>'


def table(t: Table) -> str:
    """A Table -> HTML <table> (cells with their CSS class and tooltip)."""
    header, rows, text_columns = t.header, t.rows, t.text_columns
    out = ["<table><thead><tr>"]
    out += [f'<th class="{"text" if i < text_columns else ""}">{esc(h)}</th>' for i, h in enumerate(header)]
    out.append("</tr></thead><tbody>")
    for row in rows:
        if isinstance(row, tuple) and row[0] == "group":
            out.append(f'<tr class="group"><td colspan="{len(header)}">{esc(row[1])}</td></tr>')
            continue
        css_row, cells = (row[0], row[1]) if isinstance(row, tuple) else ("", row)
        out.append(f'<tr class="{css_row}">')
        for i, c in enumerate(cells):
            c = c if isinstance(c, dict) else cell(str(c))
            css = " ".join(x for x in ("text" if i < text_columns else "", c["css"]) if x)
            title = f' title="{esc(c["title"])}"' if c["title"] else ""
            out.append(f'<td class="{css}"{title}>{esc(c["text"])}</td>')
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def bullet_list(items: Iterable[str]) -> str:
    """[str] (already HTML) -> <ul>."""
    return "<ul>" + "".join(f"<li>{i}</li>" for i in items) + "</ul>"


def page(title: str, body_parts: Iterable[str]) -> str:
    """A complete HTML document: title, inline style, the body parts (HTML strings) in order."""
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{esc(title)}</title><style>{STYLE}</style></head><body>"
            f"<h1>{esc(title)}</h1>" + "\n".join(body_parts) + "</body></html>\n")


def _bullets(b: Bullets) -> str:
    items = []
    for item in b.items:
        if isinstance(item, tuple):
            items.append(f"<b>{esc(item[0])}</b>" + bullet_list([esc(d) for d in item[1]]))
        else:
            items.append(f"<code>{esc(item)}</code>" if b.code else esc(item))
    return bullet_list(items)


def block(b: Block, folder: StrPath) -> str:
    """One block -> HTML; a Figure's PNG is read from `folder` and embedded."""
    if isinstance(b, Heading):
        return f"<h{b.level}>{esc(b.text)}</h{b.level}>"
    if isinstance(b, Paragraph):
        return f'<p class="small">{esc(b.text)}</p>' if b.small else f"<p>{esc(b.text)}</p>"
    if isinstance(b, Bullets):
        return _bullets(b)
    if isinstance(b, Table):
        return table(b)
    if isinstance(b, Figure):
        with open(os.path.join(folder, b.file), "rb") as f:
            return figure(f.read(), b.file, f"{b.file}: {b.caption}")
    raise TypeError(f"not a report block: {b!r}")


def render(title: str, blocks: Sequence[Block], folder: StrPath) -> str:
    """The HTML document of `blocks` (Figures read from `folder`)."""
    return page(title, [block(b, folder) for b in blocks])
