"""report.md and report.html (eval) / comparison.md and report.html (compare) are rendered from one
block list: the two files carry the same text pieces (settings, headings, every table cell, notes,
captions, file names) in the same order, and link / embed the same plots."""

import pickle
import re
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest

from metrics.compare.comparison import compare
from metrics.evaluate import collect_result_files, evaluate
from metrics.report import html, markdown
from metrics.report.blocks import Table, cell, dataframe_table
from metrics.report.run_files import write_run
from metrics.testing import random_results as fixtures


class _Texts(HTMLParser):
    """The text nodes of an HTML page's body, in order (the <title> and <style> left out)."""

    def __init__(self):
        super().__init__()
        self.texts, self.alts, self._skip = [], [], 0

    def handle_starttag(self, tag, attrs):
        self._skip += tag in ("title", "style")
        if tag == "img":
            self.alts.append(dict(attrs)["alt"])

    def handle_endtag(self, tag):
        self._skip -= tag in ("title", "style")

    def handle_data(self, data):
        if not self._skip and data.strip():
            self.texts.append(data)


def _markdown_texts(text):
    """The text pieces of a Markdown report in order: headings, bullets, table cells, paragraphs
    (markup stripped: '#', '- ', '**', backticks); and the image links' targets."""
    texts, images = [], []
    for line in text.splitlines():
        if not line.strip() or re.fullmatch(r"\|(---\|)+", line):
            continue
        if line.startswith("!["):
            images.append(re.fullmatch(r"!\[(.+)\]\((.+)\)", line).group(2))
            continue
        if line.startswith("|"):
            pieces = [c.strip() for c in line.strip()[1:-1].split("|")]
        else:
            pieces = [re.sub(r"^(#+ |\s*- )", "", line)]
        for p in pieces:
            p = re.sub(r"^\*\*(.*)\*\*$", r"\1", p)
            p = re.sub(r"^`(.*)`$", r"\1", p)
            if p:
                texts.append(p)
    return texts, images


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """An eval run (plots, a bad file skipped, a class with predictions but no GT: NaN cells) and a
    comparison of it with the published numbers."""
    root = tmp_path_factory.mktemp("blocks")
    results = root / "results"
    results.mkdir()
    for r in fixtures.random_results(np.random.default_rng(3), 10):
        keep = np.asarray(r["gt_class_ids"]) != 6                  # no mug GT, mug predictions kept
        r = {k: (np.asarray(v)[keep] if k.startswith("gt_") else v) for k, v in r.items()}
        with open(results / f"results_{r['image_id']:04d}.pkl", "wb") as f:
            pickle.dump(r, f)
    (results / "results_9999.pkl").write_bytes(b"not a pickle")
    result = evaluate(collect_result_files([results]), skip_bad=True)
    assert result.skipped and np.isnan(result.summary().loc["mug", "3D25"])
    write_run(result, root / "eval")
    compare([root / "eval"], "all", root / "cmp")
    return {"eval": (root / "eval" / "report.md", root / "eval" / "report.html"),
            "compare": (root / "cmp" / "comparison.md", root / "cmp" / "report.html")}


@pytest.mark.parametrize("which", ["eval", "compare"])
def test_markdown_and_html_carry_the_same_text_in_the_same_order(folders, which):
    md_path, html_path = folders[which]
    md_texts, md_images = _markdown_texts(md_path.read_text(encoding="utf-8"))
    parser = _Texts()
    parser.feed(html_path.read_text(encoding="utf-8"))
    assert md_texts == parser.texts
    assert md_images == parser.alts and len(md_images) == (4 if which == "eval" else 2)


def test_the_eval_report_states_its_settings_and_numbers_once_in_both(folders):
    md_texts, _ = _markdown_texts(folders["eval"][0].read_text(encoding="utf-8"))
    settings = [t for t in md_texts if t.startswith(("Images evaluated", "Thresholds", "Classes"))]
    assert settings == ["Images evaluated: 10; bad files skipped: 1",
                        "Thresholds: 3D IoU 0.0..1.0 (101 values); rotation 0..60 deg (61 values) + 360; "
                        "translation 0.0..15.0 cm (31 values) + 100",
                        "Classes: bottle, bowl, camera, can, laptop, mug; mean = unweighted mean over "
                        "these classes"]
    assert "nan" in md_texts and any("Classes concerned: mug." in t for t in md_texts)
    assert any(t.endswith("results_9999.pkl: unreadable pickle (UnpicklingError: invalid load key, 'n'.)")
               for t in md_texts)                                     # the skipped file


def test_one_number_format_for_both_renderers():
    df = pd.DataFrame({"AP": [12.345, float("nan")], "n": [3, 40]},
                      index=pd.Index(["bottle", "mean"], name="class"))
    t = dataframe_table(df)
    assert t.rows == [["bottle", "12.35", "3"], ["mean", "nan", "40"]]
    assert markdown.markdown_table(df) == ("| class | AP | n |\n|---|---|---|\n"
                                           "| bottle | 12.35 | 3 |\n| mean | nan | 40 |")
    assert "<td>12.35</td>" in html.table(t).replace(' class=""', "")
    grouped = Table(["a", "b"], [("group", "G"), ("run", ["x", cell("1.0†", "no", "why")])])
    assert markdown.table(grouped) == "| a | b |\n|---|---|\n| **G** | |\n| x | 1.0† |"
    assert '<td class="no" title="why">1.0†</td>' in html.table(grouped)
