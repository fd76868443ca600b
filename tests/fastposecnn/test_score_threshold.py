"""The default score threshold fpc-train writes into its checkpoints (fastposecnn.score_threshold):
the F1-best on the validation set, else the safe default, the source said in the checkpoint,
run.json and the log; fpc-infer --images uses it."""

import json

import numpy as np
import pytest

from fastposecnn.score_threshold import SAFE_MIN_SCORE, from_validation, rule_line, set_by_hand, with_min_score
from fastposecnn.testing.toy_views import write_toy_dataset
from tests.clitools import run_cli

TINY = ["data.size=[64,48]", "data.workers=0", "data.augment=null", "model.pyramid_channels=16",
        "model.segmentation_channels=16", "model.dropout=0.1", "optim.batch_size=2", "optim.lr=0.002",
        "schedule.val_every_steps=1000", "schedule.ckpt_every_steps=1000", "val.min_instance_area=4",
        "val.num_hypotheses=32", "loss.min_instance_area=2", "threads=1"]


def test_a_validation_row_gives_its_threshold_else_the_safe_default():
    row = {"min_score": 0.62, "min_score_f1": 0.4, "min_score_precision": 0.5, "min_score_recall": 1 / 3}
    choice = from_validation(row, 12, "/data/val")
    assert choice["value"] == 0.62
    assert choice["source"] == ("F1-best on the validation set /data/val at step 12: F1 0.400, "
                                "precision 0.500, recall 0.333")
    none = from_validation({"loss": 1.0}, 12, "/data/val")
    assert none["value"] == SAFE_MIN_SCORE == 0.5
    assert none["source"] == "the safe default 0.5 (the validation at step 12: no detection found an object)"
    extra = with_min_score({"step": 3, "min_score": 0.0}, set_by_hand(0.7, "scripts/ship_checkpoint.py --min-score"))
    assert extra == {"step": 3, "min_score": 0.7, "min_score_source": "set by scripts/ship_checkpoint.py --min-score"}
    assert "F1-best" in rule_line(True) and "safe default 0.5 (no validation set" in rule_line(False)


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    root = tmp_path_factory.mktemp("threshold_views")
    write_toy_dataset(root / "train", 4, np.random.default_rng(10), size=(128, 96))
    return root / "train"


def _train(views, out, *extra):
    proc = run_cli("fpc-train", *TINY, f"data.train={views}", f"output_dir={out}", *extra, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def _extra(path):
    from fastposecnn.checkpoint import load_checkpoint
    return load_checkpoint(path)[1]["extra"]


@pytest.mark.slow
def test_fpc_train_chooses_the_threshold_on_its_validation_set_and_fpc_infer_uses_it(views, tmp_path):
    """Validated on its own 4 training views (so that 28 steps find objects), the run's checkpoint
    carries the F1-best threshold of its last validation and says so; fpc-infer --images drops
    detections below it where --set min_score is not given."""
    out = tmp_path / "run"
    proc = _train(views, out, f"data.val={views}", "schedule.stage1_steps=20", "schedule.stage2_steps=8")
    assert f"fpc-train: {rule_line(True)}" in proc.stdout.splitlines()
    assert json.loads((out / "run.json").read_text())["min_score_rule"] == rule_line(True)
    extra = _extra(out / "checkpoints" / "last.pt")
    assert 0 < extra["min_score"] < 1 and extra["min_score"] != SAFE_MIN_SCORE, extra["min_score_source"]
    assert extra["min_score_source"].startswith(f"F1-best on the validation set {views} at step 28: F1 ")
    assert _extra(out / "checkpoints" / "best.pt")["min_score"] == extra["min_score"]
    assert f"min_score {extra['min_score']:.3f} (F1 " in proc.stdout      # the validation's line
    scores = {}
    for name, flags in (("default", []), ("zero", ["--set", "min_score=0"])):
        res = tmp_path / name
        proc = run_cli("fpc-infer", "--checkpoint", out / "checkpoints" / "last.pt", "--images", views / "00000",
                       "--out", res, "--no-overlays", *flags)
        assert proc.returncode == 0, proc.stderr[-3000:]
        decode = json.loads((res / "infer_config.json").read_text())["decode"]
        assert decode["min_score"] == (extra["min_score"] if name == "default" else 0.0)
        scores[name] = [d["score"] for im in json.loads((res / "detections.json").read_text())["images"]
                        for d in im["detections"]]
    assert all(s >= extra["min_score"] for s in scores["default"]), scores
    # the threshold is a score of these views' detections: it keeps some, and drops the rest
    assert 1 <= len(scores["default"]) < len(scores["zero"]), scores
    assert sorted(scores["default"]) == sorted(s for s in scores["zero"] if s >= extra["min_score"])


def test_without_a_validation_set_the_checkpoint_carries_the_safe_default(views, tmp_path):
    out = tmp_path / "run"
    proc = _train(views, out, "schedule.stage1_steps=1", "schedule.stage2_steps=1")
    assert f"fpc-train: {rule_line(False)}" in proc.stdout.splitlines()
    assert json.loads((out / "run.json").read_text())["min_score_rule"] == rule_line(False)
    extra = _extra(out / "checkpoints" / "last.pt")
    assert extra["min_score"] == SAFE_MIN_SCORE
    assert extra["min_score_source"] == "the safe default 0.5 (no validation set: data.val is null)"
