import json
import os
import pickle

import numpy as np
import pandas as pd
import pytest

from clitools import assert_one_line_error, run_cli
from metrics.cli import main, parse_thresholds
from metrics.testing import random_results as fixtures


@pytest.fixture()
def results_dir(tmp_path):
    folder = tmp_path / "results"
    folder.mkdir()
    rng = np.random.default_rng(4)
    for r in fixtures.random_results(rng, 12):
        with open(folder / f"results_{r['image_id']:04d}.pkl", "wb") as f:
            pickle.dump(r, f)
    return folder


def _run(argv):
    try:
        return main([str(a) for a in argv])
    except SystemExit as e:
        return e.code


def test_eval_writes_the_nocs_files_summary_report_and_plots(results_dir, tmp_path, capsys):
    out = tmp_path / "eval"
    assert _run(["eval", results_dir, "--out", out]) == 0
    names = set(os.listdir(out))
    assert {"IoU_3D_AP_0.0-1.0.pkl", "Pose_Only_AP_0-60degree_0.0-15.0cm.pkl", "summary.csv",
            "report.md", "report.html", "evaluation.json", "IoU_3D_AP_0.0-1.0.png", "Pose_AP_vs_degrees.png",
            "Pose_AP_vs_cm.png", "Pose_AP_heatmaps.png"} <= names
    with open(out / "IoU_3D_AP_0.0-1.0.pkl", "rb") as f:
        iou = pickle.load(f)
    assert set(iou) == {"thres_list", "aps"} and iou["aps"].shape == (8, 101)
    np.testing.assert_allclose(iou["aps"][-1], iou["aps"][1:7].mean(axis=0))
    with open(out / "Pose_Only_AP_0-60degree_0.0-15.0cm.pkl", "rb") as f:
        pose = pickle.load(f)
    assert set(pose) == {"degree_thres", "shift_thres_list", "aps"}
    assert pose["aps"].shape == (8, 62, 32)
    assert pose["degree_thres"][-1] == 360 and pose["shift_thres_list"][-1] == 100
    summary = pd.read_csv(out / "summary.csv", index_col=0)
    assert list(summary.index)[-1] == "mean" and "5°5cm" in summary.columns
    report = (out / "report.md").read_text()
    assert "3D IoU variant: reference" in report and "pose only" in report
    assert "| mean |" in capsys.readouterr().out


def test_eval_options_show_in_names_and_report(results_dir, tmp_path):
    out = tmp_path / "eval"
    argv = ["eval", results_dir, "--out", out, "--iou-variant", "per-axis", "--pose-mode",
            "with-detection", "--degrees", "0:30:5", "--shifts", "0,2,5,10", "--classes",
            "bottle,mug", "--no-plots"]
    assert _run(argv) == 0
    assert (out / "Pose_Detection_AP_0-30degree_0.0-10.0cm.pkl").exists()
    report = (out / "report.md").read_text()
    assert "per-axis" in report and "pose with detection" in report
    record = json.loads((out / "evaluation.json").read_text())
    assert record["classes"] == [1, 6] and list(record["summary_percent"]) == ["bottle", "mug", "mean"]


def test_eval_classes_take_names_apart_or_comma_separated_as_the_readme_writes(results_dir, tmp_path):
    for n, classes in enumerate((["bottle", "mug"], ["bottle,mug"], ["mug", "bottle,"])):
        out = tmp_path / f"eval{n}"
        proc = run_cli("fpc-metrics", "eval", results_dir, "--out", out, "--classes", *classes, "--no-plots")
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert json.loads((out / "evaluation.json").read_text())["classes"] == [1, 6]
    proc = run_cli("fpc-metrics", "eval", results_dir, "--out", tmp_path / "bad", "--classes", "bottle", "plate")
    assert_one_line_error(proc, "--classes", "plate")
    assert not (tmp_path / "bad").exists() or not os.listdir(tmp_path / "bad")


def test_bad_file_fails_with_its_name_and_leaves_nothing(results_dir, tmp_path, capsys):
    bad = results_dir / "results_9999.pkl"
    bad.write_bytes(b"\x80\x04truncated")
    out = tmp_path / "eval"
    assert _run(["eval", results_dir, "--out", out, "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "results_9999.pkl" in err and err.count("\n") == 1
    assert not out.exists() and not [p for p in os.listdir(tmp_path) if p.startswith(".tmp")]
    assert _run(["eval", results_dir, "--out", out, "--no-plots", "--skip-bad"]) == 0
    assert "warning:" in capsys.readouterr().err
    assert "bad files skipped: 1" in (out / "report.md").read_text()


def test_empty_folder_and_existing_output(tmp_path, results_dir):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert _run(["eval", empty, "--out", tmp_path / "o1"]) == 2
    out = tmp_path / "o2"
    assert _run(["eval", results_dir, "--out", out, "--no-plots"]) == 0
    assert _run(["eval", results_dir, "--out", out, "--no-plots"]) == 2
    (out / "marker").write_text("old")
    assert _run(["eval", results_dir, "--out", out, "--no-plots", "--force"]) == 0
    assert not (out / "marker").exists() and (out / "report.md").exists()


def test_parse_thresholds():
    assert parse_thresholds("0:15:0.5")[-1] == 15.0 and len(parse_thresholds("0:15:0.5")) == 31
    assert parse_thresholds("0:60:1", integers=True)[:3] == [0, 1, 2]
    assert parse_thresholds("0.25,0.5") == [0.25, 0.5]
    with pytest.raises(Exception, match="bad threshold"):
        parse_thresholds("1:0:0.1")


def test_evaluate_accepts_a_folder(results_dir):
    from metrics.evaluate import evaluate
    files = sorted(str(p) for p in results_dir.glob("results_*.pkl"))
    np.testing.assert_array_equal(evaluate(results_dir).pose_aps, evaluate(files).pose_aps)


def test_benchmark_script_runs_small(capsys):
    import importlib.util
    path = os.path.join(os.path.dirname(__file__), "..", "..", "benchmarks", "bench_metrics.py")
    spec = importlib.util.spec_from_file_location("bench_metrics", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    bench.main(["--images", "15", "--repeats", "1", "--no-write"])
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("metrics: ") and "speed-up x" in last
    assert float(last.rsplit(" ", 1)[1]) <= 1e-9


def test_eval_classes_are_those_of_the_results_own_category_table(tmp_path, capsys):
    """--classes names the classes of the table the results carry (not the NOCS six); a NOCS
    name there is a one-line usage error, and nothing is written."""
    from nocs import categories
    table = categories.table_from_entries(
        [{"name": f"part{i}", "symmetry": "none"} for i in range(1, 7)], "test table")
    folder = tmp_path / "results"
    folder.mkdir()
    for r in fixtures.random_results(np.random.default_rng(4), 12):
        with open(folder / f"results_{r['image_id']:04d}.pkl", "wb") as f:
            pickle.dump(r | {"categories": categories.table_entries(table)}, f)
    out = tmp_path / "eval"
    assert _run(["eval", folder, "--out", out, "--classes", "part2,part6", "--no-plots"]) == 0
    record = json.loads((out / "evaluation.json").read_text())
    assert record["classes"] == [2, 6] and list(record["summary_percent"]) == ["part2", "part6", "mean"]
    capsys.readouterr()
    assert _run(["eval", folder, "--out", tmp_path / "bad", "--classes", "bottle"]) == 2
    err = capsys.readouterr().err.strip().splitlines()       # after the reading progress bar
    errors = [line for line in err if line.startswith("error:")]
    assert errors == err[-1:] and "--classes" in err[-1] and "bottle" in err[-1], err
    assert not (tmp_path / "bad").exists() or not os.listdir(tmp_path / "bad")


NOCS_SYMMETRIES = ("Symmetries (the category table's): bottle continuous about +y; bowl continuous about +y; "
                   "camera none; can continuous about +y; laptop none; mug continuous about +y while its "
                   "handle is hidden, none where it is visible (handle rule)")


def test_eval_names_what_it_scored_the_checkpoint_dataset_and_symmetries(tmp_path):
    """fpc-infer --dataset on 3 rendered views, then fpc-metrics eval: the printed report,
    report.md and evaluation.json name the results folder, the dataset (3 views), the
    checkpoint with its sha256, the image count and the six classes' symmetries (mug: handle rule)."""
    import hashlib
    from fastposecnn.cli import SHIPPED_CHECKPOINT
    from fastposecnn.testing.toy_views import write_toy_dataset
    write_toy_dataset(tmp_path / "render", 3, np.random.default_rng(3))
    proc = run_cli("fpc-infer", "--dataset", tmp_path / "render", "--out", tmp_path / "inf", "--no-overlays")
    assert proc.returncode == 0, proc.stderr[-2000:]
    proc = run_cli("fpc-metrics", "eval", tmp_path / "inf", "--out", tmp_path / "ev", "--no-plots")
    assert proc.returncode == 0, proc.stderr[-2000:]
    with open(SHIPPED_CHECKPOINT, "rb") as f:
        sha = hashlib.sha256(f.read()).hexdigest()
    lines = [f"Results: {tmp_path / 'inf'}", f"Dataset: {tmp_path / 'render'} (renders, 3 views)",
             f"Checkpoint: {os.path.abspath(SHIPPED_CHECKPOINT)} (sha256 {sha}); trained on ", NOCS_SYMMETRIES]
    printed = proc.stdout.splitlines()
    report = (tmp_path / "ev" / "report.md").read_text()
    for line in lines:
        assert any(p.startswith(line) for p in printed), (line, proc.stdout)
        assert f"- {line}" in report, line
    assert printed[-1].startswith("3 images (0 skipped)")
    record = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert record["n_images"] == 3 and record["scored"]["result_folders"] == [str(tmp_path / "inf")]
    assert record["scored"]["checkpoints"][0]["sha256"] == sha
    assert record["symmetries"][0] == {"class": "bottle", "symmetry": "continuous", "handle": False,
                                       "order_handle_visible": 0, "order_handle_hidden": 0}
    assert record["symmetries"][5] == {"class": "mug", "symmetry": "continuous", "handle": True,
                                       "order_handle_visible": 1, "order_handle_hidden": 0}
    assert [e["class"] for e in record["symmetries"]] == ["bottle", "bowl", "camera", "can", "laptop", "mug"]


def test_eval_of_results_of_an_own_table_names_their_symmetries_and_what_is_not_recorded(tmp_path):
    """Results carrying their own table (2-fold, handle rule, none), no fpc-infer record beside
    them: the symmetries of the classes evaluated (--classes), 'not recorded' for the rest."""
    from nocs import categories
    table = categories.table_from_entries(
        [{"name": "box", "symmetry": 2}, {"name": "cup", "symmetry": "continuous", "handle": True},
         {"name": "drill", "symmetry": "none"}, {"name": "gear", "symmetry": 12},
         {"name": "p5", "symmetry": "none"}, {"name": "p6", "symmetry": "none"}], "test table")
    folder = tmp_path / "results"
    folder.mkdir()
    for r in fixtures.random_results(np.random.default_rng(4), 5):
        with open(folder / f"results_{r['image_id']:04d}.pkl", "wb") as f:
            pickle.dump(r | {"categories": categories.table_entries(table)}, f)
    proc = run_cli("fpc-metrics", "eval", folder, "--out", tmp_path / "ev", "--no-plots",
                   "--classes", "box", "cup", "drill", "gear")
    assert proc.returncode == 0, proc.stderr[-2000:]
    printed = proc.stdout.splitlines()
    for line in (f"Results: {folder}", "Dataset: not recorded (no fpc-infer --dataset record beside the results)",
                 "Checkpoint: not recorded (no fpc-infer record beside the results)",
                 "Symmetries (the category table's): box 2-fold about +y; cup continuous about +y while its handle "
                 "is hidden, none where it is visible (handle rule); drill none; gear 12-fold about +y"):
        assert line in printed, (line, proc.stdout)
    record = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert [(e["class"], e["order_handle_visible"], e["order_handle_hidden"]) for e in record["symmetries"]] == [
        ("box", 2, 2), ("cup", 1, 0), ("drill", 1, 1), ("gear", 12, 12)]
