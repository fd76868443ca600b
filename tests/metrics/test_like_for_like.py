"""`compare` like for like: eval records what a run scored (fpc-infer's dataset and checkpoint
records, the results' input), compare marks rows of another test set or other training data,
defaults --dataset / --modality to the runs', explains blank cells, prints a short table, and
refuses a malformed evaluation.json in one line."""

import hashlib
import json
import os
import pickle

import numpy as np
import pandas as pd
import pytest

from fastposecnn.cli import SHIPPED_CHECKPOINT
from fastposecnn.testing.toy_views import write_toy_dataset
from metrics.cli import main
from metrics.testing import random_results as fixtures
from clitools import assert_one_line_error, run_cli


def _run(argv):
    try:
        return main([str(a) for a in argv])
    except SystemExit as e:
        return e.code


def _results(folder, seed=4, n=20, modality=None, infer_config=None, no_gt_for=None):
    """Random result pickles in `folder` (with `modality` when given; class `no_gt_for` keeps
    its predictions but loses its ground truth) and an infer_config.json when given."""
    folder.mkdir(parents=True)
    for r in fixtures.random_results(np.random.default_rng(seed), n):
        if modality is not None:
            r["modality"] = modality
        if no_gt_for is not None:
            keep = np.asarray(r["gt_class_ids"]) != no_gt_for
            for k in ("gt_class_ids", "gt_bboxes", "gt_RTs", "gt_scales", "gt_handle_visibility"):
                if k in r:
                    r[k] = np.asarray(r[k])[keep]
        with open(folder / f"results_{r['image_id']:04d}.pkl", "wb") as f:
            pickle.dump(r, f)
    if infer_config is not None:
        (folder / "infer_config.json").write_text(json.dumps(infer_config))
    return folder


def _record(path, kind, test_set, views, training_kinds=None):
    """An infer_config.json as fpc-infer writes it: the dataset and checkpoint records."""
    parts = None if training_kinds is None else [{"path": f"/data/{k}", "kind": k} for k in training_kinds]
    return {"source": "network", "checkpoint": "best.pt",
            "dataset_record": {"path": path, "kind": kind, "test_set": test_set, "views": views},
            "checkpoint_record": {"path": "/runs/best.pt", "sha256": "ab" * 32,
                                  "training_data": parts, "train_paths": "/data/x"}}


def _eval(results, out, *extra):
    assert _run(["eval", results, "--out", out, "--no-plots", *extra]) == 0
    return json.loads((out / "evaluation.json").read_text(encoding="utf-8"))


def _main_rows(text, section):
    """Published rows ('| label | ...' lines) of the mean table under '## section' of Markdown text."""
    block = text.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    rows = [l for l in block.splitlines() if l.startswith("| ") and not l.startswith("| **")]
    return rows[1:]     # the header first


def test_a_six_image_own_render_run_beside_real275_rows_is_another_test_set(tmp_path):
    """The issue's aim, through the commands: fpc-infer on 6 rendered views records the dataset
    and checkpoint, eval records them, and compare marks every REAL275 row."""
    write_toy_dataset(tmp_path / "render", 6, np.random.default_rng(3))
    proc = run_cli("fpc-infer", "--dataset", tmp_path / "render", "--out", tmp_path / "inf", "--no-overlays")
    assert proc.returncode == 0, proc.stderr[-2000:]
    config = json.loads((tmp_path / "inf" / "infer_config.json").read_text())
    assert config["dataset_record"] == {"path": str(tmp_path / "render"), "kind": "renders",
                                        "test_set": "own renders", "views": 6}
    with open(SHIPPED_CHECKPOINT, "rb") as f:
        sha = hashlib.sha256(f.read()).hexdigest()
    assert config["checkpoint_record"]["sha256"] == sha
    proc = run_cli("fpc-metrics", "eval", tmp_path / "inf", "--out", tmp_path / "ev", "--no-plots")
    assert proc.returncode == 0, proc.stderr[-2000:]
    record = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert record["n_images"] == 6 and record["modality"] == "rgb"
    assert record["scored"]["test_set"] == "own renders"
    assert record["scored"]["datasets"][0]["views"] == 6
    assert record["scored"]["checkpoints"][0]["sha256"] == sha
    assert "own renders" in (tmp_path / "ev" / "report.md").read_text()

    proc = run_cli("fpc-metrics", "compare", tmp_path / "ev", "--dataset", "REAL275", "--out", tmp_path / "cmp")
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [r for r in _main_rows(proc.stdout, "REAL275") if not r.startswith("| ev |")]
    assert len(rows) > 10 and all(r.rstrip(" |").endswith("another test set") or "another test set;" in r
                                  for r in rows), rows
    diffs = pd.read_csv(tmp_path / "cmp" / "differences.csv", keep_default_na=False)
    assert (diffs.like_for_like.str.contains("another test set")).all()
    report = (tmp_path / "cmp" / "comparison.md").read_text(encoding="utf-8")
    assert sha in report and "its checkpoint's training data is not recorded" in report
    # without --dataset: all rows (no published row is on own renders), with a line saying so
    proc = run_cli("fpc-metrics", "compare", tmp_path / "ev")
    assert "--dataset all: the runs' test set (own renders) has no published rows" in proc.stdout
    assert "## CAMERA25" in proc.stdout and "## REAL275" in proc.stdout


def test_a_real275_run_defaults_to_its_test_set_and_marks_other_training_data(tmp_path, capsys):
    results = _results(tmp_path / "res", infer_config=_record(
        "/data/Real/test", "REAL test", "REAL275", 20, training_kinds=["CAMERA train"]))
    record = _eval(results, tmp_path / "ev")
    assert record["scored"]["test_set"] == "REAL275" and record["scored"]["training_data"] == "CAMERA"
    capsys.readouterr()
    assert _run(["compare", tmp_path / "ev", "--modality", "all", "--out", tmp_path / "cmp"]) == 0
    out = capsys.readouterr().out
    assert "--dataset REAL275: the runs' test set" in out and "## CAMERA25" not in out
    assert "another test set" not in out.split("## REAL275", 1)[1].split("- ")[0]
    diffs = pd.read_csv(tmp_path / "cmp" / "differences.csv", keep_default_na=False)
    marks = diffs[diffs["class"] == "mean"].groupby("other").like_for_like.first()
    assert marks["AG-Pose (DINOv2)"] == "other training data"        # CAMERA + REAL
    assert marks["HS-Pose (README re-run)"] == "training data not stated"
    assert set(diffs.dataset) == {"REAL275"}
    # a run trained as the rows were: no training mark
    results = _results(tmp_path / "res2", infer_config=_record(
        "/data/Real/test", "REAL test", "REAL275", 20, training_kinds=["CAMERA train", "REAL train"]))
    _eval(results, tmp_path / "ev2")
    assert _run(["compare", tmp_path / "ev2", "--out", tmp_path / "cmp2", "--methods", "YOPO"]) == 0
    diffs = pd.read_csv(tmp_path / "cmp2" / "differences.csv", keep_default_na=False)
    assert set(diffs.like_for_like) == {""} and set(diffs.other) >= {"YOPO (R50)"}


def test_an_rgbd_run_is_set_among_the_rgbd_methods_and_modalities_do_not_mix(tmp_path, capsys):
    rgbd = _results(tmp_path / "rgbd", modality="rgbd")
    assert _eval(rgbd, tmp_path / "ev")["modality"] == "rgbd"
    capsys.readouterr()
    assert _run(["compare", tmp_path / "ev", "--out", tmp_path / "cmp"]) == 0
    out = capsys.readouterr().out
    assert "--modality rgbd: the runs' input" in out
    assert "RGB-D input (published)" in out and "RGB input (published)" not in out
    assert "| ev | RGB-D |" in out
    values = pd.read_csv(tmp_path / "cmp" / "comparison.csv")
    assert set(values[values.kind == "published"].modality) == {"rgbd"}
    # an RGB run (no modality key: rgb) beside only the RGB rows by default
    _eval(_results(tmp_path / "rgb"), tmp_path / "ev_rgb")
    assert _run(["compare", tmp_path / "ev_rgb"]) == 0
    out = capsys.readouterr().out
    assert "RGB-D input (published)" not in out and "RGB input (published)" in out
    # one eval of both inputs is refused in one line, a bad value names its file
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for src in (tmp_path / "rgbd" / "results_0000.pkl", tmp_path / "rgb" / "results_0001.pkl"):
        (mixed / src.name).write_bytes(src.read_bytes())
    assert _run(["eval", mixed, "--out", tmp_path / "ev_mixed"]) == 2
    err = capsys.readouterr().err
    assert "two input modalities (rgbd in" in err and err.count("\n") == 1
    assert not (tmp_path / "ev_mixed").exists()
    bad = _results(tmp_path / "bad", n=2, modality="depth")
    assert _run(["eval", bad, "--out", tmp_path / "ev_bad"]) == 2
    err = capsys.readouterr().err
    assert "results_0000.pkl: modality 'depth' is not one of rgb, rgbd" in err and err.count("\n") == 1


def test_blank_cells_say_why_in_the_legend(tmp_path, capsys):
    """A class with predictions but no ground truth: its AP and the mean are NaN, blank in the
    table, and the legend names the class."""
    _eval(_results(tmp_path / "res", no_gt_for=6), tmp_path / "nomug")
    capsys.readouterr()
    assert _run(["compare", tmp_path / "nomug", "--dataset", "CAMERA25", "--modality", "all"]) == 0
    out = capsys.readouterr().out
    assert "nomug: no ground truth for mug (NaN cells blank)" in out
    assert "a class without ground truth (but with predictions) has no defined AP" in out
    run_row = [l for l in out.splitlines() if l.startswith("| nomug |")][0]
    cells = [c.strip() for c in run_row.strip("|").split("|")]
    assert cells[3] == ""                    # 3D25, the first metric column: NaN mean, blank


def test_the_console_gets_a_short_table_and_the_report_the_provenance(tmp_path, capsys):
    results = _results(tmp_path / "res", infer_config=_record(
        "/data/Real/test", "REAL test", "REAL275", 20, training_kinds=["CAMERA train"]))
    _eval(results, tmp_path / "ev")
    capsys.readouterr()
    assert _run(["compare", tmp_path / "ev", "--dataset", "all", "--modality", "all",
                 "--out", tmp_path / "cmp"]) == 0
    out = capsys.readouterr().out
    report = (tmp_path / "cmp" / "comparison.md").read_text(encoding="utf-8")
    assert len(out.splitlines()) < 75 and len(out.splitlines()) * 3 < len(report.splitlines())
    for provenance in ("sha256", "/data/Real/test", "source:", "verified:", "Differences:"):
        assert provenance not in out and provenance in report, provenance
    assert f"report: {tmp_path / 'cmp' / 'report.html'}" in out
    assert "## REAL275" in out and "| AG-Pose (DINOv2) |" in out


@pytest.mark.parametrize("key,value,message", [
    ("iou_variant", "exact", "key 'iou_variant': expected one of reference, per-axis"),
    ("summary_percent", [1, 2], "key 'summary_percent': expected a mapping"),
    ("modality", "depth", "key 'modality': expected one of rgb, rgbd"),
    ("scored", {"test_set": 3}, "key 'scored': expected a mapping"),
    ("classes", [1, 9], "key 'classes': class id 9 is not among the 6 classes"),
])
def test_an_edited_evaluation_json_fails_on_one_line_naming_the_key(tmp_path, capsys, key, value, message):
    run = tmp_path / "ev"
    _eval(_results(tmp_path / "res", n=3), run)
    record = json.loads((run / "evaluation.json").read_text())
    (run / "evaluation.json").write_text(json.dumps({**record, key: value}))
    capsys.readouterr()
    assert _run(["compare", run]) == 2
    err = capsys.readouterr().err
    assert f"{run / 'evaluation.json'}: {message}" in err and err.count("\n") == 1


def test_classes_edited_to_a_number_fails_through_the_command(tmp_path):
    """Issue 30: `"classes": 5` in an evaluation.json gave a TypeError traceback."""
    run = tmp_path / "ev"
    _eval(_results(tmp_path / "res", n=3), run)
    record = json.loads((run / "evaluation.json").read_text())
    (run / "evaluation.json").write_text(json.dumps({**record, "classes": 5}))
    proc = run_cli("fpc-metrics", "compare", run)
    assert_one_line_error(proc, os.path.join(str(run), "evaluation.json"), "key 'classes'",
                          "expected a list of class ids, got 5")
