import base64
import os
import pickle
import re

import numpy as np
import pandas as pd
import pytest

from metrics.cli import main
from metrics.compare.comparison import compare
from metrics.testing import random_results as fixtures


def _run(argv):
    try:
        return main([str(a) for a in argv])
    except SystemExit as e:
        return e.code


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three eval folders of the same random results: reference IoU, per-axis IoU, two classes."""
    root = tmp_path_factory.mktemp("runs")
    results = root / "results"
    results.mkdir()
    for r in fixtures.random_results(np.random.default_rng(4), 30):
        with open(results / f"results_{r['image_id']:04d}.pkl", "wb") as f:
            pickle.dump(r, f)
    out = {}
    for name, extra in (("ref", []), ("peraxis", ["--iou-variant", "per-axis"]),
                        ("subset", ["--classes", "bottle,mug", "--no-plots"])):
        assert _run(["eval", results, "--out", root / name] + extra) == 0
        out[name] = root / name
    return out


def _diff(table, run, other, metric, cls="mean", dataset=None):
    row = table[(table.run == run) & (table.other == other) & (table.metric == metric)
                & (table["class"] == cls) & ((table.dataset == dataset) if dataset else True)]
    assert len(row) == 1, (run, other, metric, cls)
    return row.iloc[0]


def test_compare_writes_values_differences_and_comparability(runs, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert _run(["compare", runs["ref"], "--out", out, "--modality", "all"]) == 0
    printed = capsys.readouterr().out
    assert "## CAMERA25" in printed and "## REAL275" in printed and "quaternion chord" not in printed
    text = (out / "comparison.md").read_text(encoding="utf-8")
    assert "## CAMERA25" in text and "## REAL275" in text and "quaternion chord" in text
    assert {"comparison.csv", "differences.csv", "comparison.md", "report.html",
            "comparison_CAMERA25.png", "comparison_REAL275.png", ".nocs-run"} == set(os.listdir(out))
    values = pd.read_csv(out / "comparison.csv")
    nocs = values[(values.label == "NOCS (in FastPoseCNN's table)") & (values.metric == "3D50")]
    assert nocs.set_index("class").loc["mean", "value"] == pytest.approx(87.58)
    fpc = values[(values.label == "FastPoseCNN (paper)") & (values.dataset == "CAMERA25")]
    assert fpc.set_index(["class", "metric"]).loc[("bottle", "5°5cm"), "value"] == pytest.approx(77.15)
    assert set(values[values.kind == "published"].modality) == {"rgb", "rgbd"}
    diffs = pd.read_csv(out / "differences.csv")
    ours = values[(values.label == "ref") & (values["class"] == "mean")].set_index("metric").value
    d = _diff(diffs, "ref", "AG-Pose (DINOv2)", "3D50", dataset="REAL275")
    assert d.difference == pytest.approx(ours["3D50"] - 84.1, abs=1e-3) and d.comparable == "yes"
    assert _diff(diffs, "ref", "FastPoseCNN (paper)", "5°5cm", dataset="REAL275").comparable == "no"
    assert _diff(diffs, "ref", "YOPO (R50)", "10cm").comparable == "unknown"
    d = _diff(diffs, "ref", "FastPoseCNN (paper)", "3D50", "bottle")
    assert d.difference == pytest.approx(d.run_value - 20.22)
    # the Markdown marks what is not comparable
    assert re.search(r"\| FastPoseCNN \(paper\) \| RGB \| \[\d+\] \| 66\.69† \|", text)


def test_two_runs_side_by_side_with_their_differences(runs, tmp_path, capsys):
    comp, text = compare([runs["ref"], runs["peraxis"]], "CAMERA25", tmp_path / "cmp")
    assert "## Runs side by side" in text
    d = comp.differences
    iou = _diff(d, "peraxis", "ref", "3D50")
    assert iou.comparable == "no" and "per-axis" in iou.reason
    assert iou.difference == pytest.approx(iou.run_value - iou.other_value)
    assert _diff(d, "peraxis", "ref", "5°5cm").comparable == "approx"
    # against a published reference-IoU number the per-axis run is not comparable on 3D metrics
    assert _diff(d, "peraxis", "AG-Pose (ResNet)", "3D50").comparable == "no"
    assert _diff(d, "ref", "AG-Pose (ResNet)", "3D50").comparable == "yes"
    assert set(d.dataset[d.other_kind == "published"]) == {"CAMERA25"}


def test_a_run_on_two_classes_is_not_compared_on_the_mean(runs):
    comp, _ = compare([runs["subset"]], "REAL275")
    d = comp.differences
    assert _diff(d, "subset", "HS-Pose (README re-run)", "3D50").comparable == "no"
    assert not ((d["class"] == "camera") & (d.run == "subset")).any()


def test_filters_by_modality_and_method(runs, tmp_path):
    comp, text = compare([runs["ref"]], "all", modality="rgb")
    assert comp.published and all(s.entry.modality == "rgb" for s in comp.published)
    assert "RGB-D input (published)" not in text
    comp, _ = compare([runs["ref"]], "REAL275", methods=["YOPO", "dmsr"])
    assert {s.entry.method for s in comp.published} == {"YOPO", "DMSR"}
    comp, text = compare([runs["ref"]], "CAMERA25", modality="rgb", methods=["YOPO"])
    assert comp.published == [] and "Runs (no published entry selected)" in text


@pytest.mark.parametrize("argv,message", [
    (["--methods", "TeapotNet"], "no published entry for method 'teapotnet'"),
    (["--modality", "depth"], "--modality: unknown modality 'depth'"),
    (["--dataset", "KITTI"], "--dataset: unknown dataset 'KITTI'"),
])
def test_bad_options_fail_on_one_line_and_write_nothing(runs, tmp_path, capsys, argv, message):
    out = tmp_path / "cmp"
    assert _run(["compare", runs["ref"], "--out", out] + argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists() and not [p for p in os.listdir(tmp_path) if p.startswith(".tmp")]


def test_a_folder_that_is_not_a_run_fails(tmp_path, capsys):
    (tmp_path / "bad").mkdir()
    assert _run(["compare", tmp_path / "bad"]) == 2
    assert "not an fpc-metrics eval folder" in capsys.readouterr().err
    (tmp_path / "bad" / "evaluation.json").write_text("{not json")
    assert _run(["compare", tmp_path / "bad"]) == 2
    assert "evaluation.json: unreadable" in capsys.readouterr().err


def _embedded_pngs(html_text):
    srcs = re.findall(r'<img src="([^"]+)"', html_text)
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    return [base64.b64decode(s.split(",", 1)[1]) for s in srcs]


def test_reports_are_self_contained_with_the_plots_embedded(runs, tmp_path):
    out = tmp_path / "cmp"
    compare([runs["ref"], runs["peraxis"]], "all", out)
    for folder, names in ((out, ["comparison_CAMERA25.png", "comparison_REAL275.png"]),
                          (runs["ref"], ["IoU_3D_AP_0.0-1.0.png", "Pose_AP_vs_degrees.png",
                                         "Pose_AP_vs_cm.png", "Pose_AP_heatmaps.png"])):
        text = (folder / "report.html").read_text(encoding="utf-8")
        assert not re.search(r'(src|href)="(?!data:)', text)          # nothing outside the file
        assert _embedded_pngs(text) == [(folder / n).read_bytes() for n in names]
    text = (out / "report.html").read_text(encoding="utf-8")
    assert "YOPO (Swin-L*, fine-tuned on REAL)" in text and "verified: compilation" in text
    assert "Asked for but not recorded" in text and "&lt;" not in text.split("<body>")[0]
    no_plots = (runs["subset"] / "report.html").read_text(encoding="utf-8")
    assert "<img" not in no_plots and "No plots were written" in no_plots
