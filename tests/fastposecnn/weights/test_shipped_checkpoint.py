"""The checkpoint this project trained and ships: small, finite, the default of fpc-infer, and a
network that works on a default 640x480 render (a broken or replaced file fails here)."""

import glob
import json
import os

import numpy as np
import torch

from clitools import run_cli
from fastposecnn.checkpoint import load_checkpoint
from fastposecnn.cli import SHIPPED_CHECKPOINT
from metrics.evaluate import evaluate
from nocs.results_io import load_result


def test_the_shipped_file_is_small_finite_and_records_its_recipe():
    assert os.path.getsize(SHIPPED_CHECKPOINT) <= 25 * 2**20
    model, ckpt = load_checkpoint(SHIPPED_CHECKPOINT)
    assert all(torch.isfinite(p).all() for p in model.state_dict().values() if p.is_floating_point())
    extra = ckpt["extra"]
    assert extra["train_config"]["data"]["size"] == [160, 120]
    assert extra["recipe"].endswith("configs/train/shipped_cpu.yaml") and extra["step"] > 1000


def test_fpc_infer_uses_it_by_default_on_a_640x480_render(tmp_path):
    data, out = tmp_path / "heldout", tmp_path / "infer"
    assert run_cli("datagen", "render", "--scenes", "1", "--out", data, "--seed", "4242",
                   "--quiet").returncode == 0
    proc = run_cli("fpc-infer", "--dataset", data, "--out", out, "--no-overlays")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "at 160x120" in proc.stdout
    run = json.loads((out / "infer_config.json").read_text())
    assert os.path.samefile(run["checkpoint"], SHIPPED_CHECKPOINT)
    results = sorted(glob.glob(str(out / "results_*.pkl")))
    boxes = np.concatenate([load_result(r)["pred_bboxes"].reshape(-1, 4) for r in results])
    assert boxes.max() > 200 and boxes[:, [0, 2]].max() <= 480 and boxes[:, [1, 3]].max() <= 640
    summary = evaluate(results).summary()
    # results are at the input's size and the network finds the objects: an untrained or broken
    # network scores 0 here (measured on this scene: 67.4 over the four classes present)
    present = summary.drop(index="mean")["3D25"].dropna()
    assert len(present) >= 3 and present.mean() >= 25
