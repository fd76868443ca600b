"""The NOCS head as a user meets it: fpc-train adds it to the shipped checkpoint (init_weights)
and trains it on a render's NOCS maps; fpc-infer decodes the result with pose_from=nocs in RGB
(PnP) and RGB-D (Umeyama) mode; what cannot work is one line."""

import csv
import json
import os
import shutil

import pytest
import torch

from clitools import assert_one_line_error, run_cli
from fastposecnn.checkpoint import load_checkpoint
from fastposecnn.cli import SHIPPED_CHECKPOINT
from fastposecnn.export.onnx_export import export_onnx
from nocs.errors import DataError
from nocs.results_io import load_result

RECIPE = os.path.join(os.path.dirname(__file__), "..", "..", "..", "configs", "train", "shipped_cpu.yaml")
QUICK = ["schedule.stage2_steps=2", "optim.warmup_steps=0", "optim.batch_size=2", "data.workers=0",
         "schedule.log_every_steps=1", "threads=1"]


def train_cli(*argv):
    return run_cli("fpc-train", "--config", RECIPE, *QUICK, *argv, timeout=600)


@pytest.fixture(scope="module")
def nocs_run(tiny_render, tmp_path_factory):
    out = tmp_path_factory.mktemp("nocs_head") / "run"
    proc = train_cli(f"data.train={tiny_render}", f"init_weights={SHIPPED_CHECKPOINT}",
                     "model.nocs_head=true", f"output_dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def test_the_head_is_added_to_the_shipped_checkpoint_and_trained(nocs_run):
    model, ckpt = load_checkpoint(nocs_run / "checkpoints" / "last.pt")
    assert ckpt["model_config"]["nocs_head"] is True and model.fields[-1] == "nocs"
    assert ckpt["extra"]["init_from"]["added_heads"] == ["nocs"]
    shipped, _ = load_checkpoint(SHIPPED_CHECKPOINT)
    assert shipped.config["nocs_head"] is False and "nocs" not in shipped.decoders
    with open(nocs_run / "log.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["kind"] == "train"]
    assert len(rows) == 2 and all(float(r["nocs"]) > 0 for r in rows)
    with torch.no_grad():
        out = model(torch.zeros(1, 3, 120, 160), K=torch.eye(3) * 150)
    assert out["nocs"].shape == (1, 18, 120, 160) and 0 <= out["nocs"].min() and out["nocs"].max() <= 1


@pytest.mark.parametrize("mode", [[], ["--depth"]])
def test_fpc_infer_decodes_it_from_the_nocs_map(nocs_run, tiny_render, tmp_path, mode):
    ckpt = nocs_run / "checkpoints" / "last.pt"
    out = tmp_path / "infer"
    proc = run_cli("fpc-infer", "--checkpoint", ckpt, "--dataset", tiny_render, "--out", out,
                   "--no-overlays", "--threads", "1", *mode, "--set", "pose_from=nocs")
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads((out / "detections.json").read_text())
    assert report["run"]["decode"]["pose_from"] == "nocs"
    assert report["run"]["modality"] == ("rgbd" if mode else "rgb")
    dets = [d for im in report["images"] for d in im["detections"]]
    assert dets and {d["pose_from"] for d in dets} <= {"nocs", "heads"}
    results = sorted(out.glob("results_*.pkl"))
    assert len(results) == 4 and all(load_result(r)["pred_RTs"].shape[1:] == (4, 4) for r in results)
    # without the setting, a checkpoint that states no extra.pose_from decodes from the heads
    heads = tmp_path / "heads"
    assert run_cli("fpc-infer", "--checkpoint", ckpt, "--dataset", tiny_render, "--out", heads,
                   "--no-overlays", "--threads", "1", *mode).returncode == 0
    report = json.loads((heads / "detections.json").read_text())
    assert report["run"]["decode"]["pose_from"] == "heads"
    assert all("pose_from" not in d for im in report["images"] for d in im["detections"])


def test_what_cannot_work_is_one_line(nocs_run, tiny_render, tmp_path):
    assert_one_line_error(run_cli("fpc-infer", "--dataset", tiny_render, "--out", tmp_path / "a",
                                  "--set", "pose_from=nocs"), SHIPPED_CHECKPOINT, "no NOCS head")
    assert_one_line_error(run_cli("fpc-infer", "--oracle", "--dataset", tiny_render, "--out", tmp_path / "b",
                                  "--set", "pose_from=nocs"), "--oracle gives no NOCS map")
    assert_one_line_error(run_cli("fpc-infer", "--dataset", tiny_render, "--out", tmp_path / "c",
                                  "--set", "pose_from=geometry"), "pose_from", "heads")
    ckpt = nocs_run / "checkpoints" / "last.pt"
    with pytest.raises(DataError, match="NOCS head"):
        export_onnx(ckpt, tmp_path / "x.onnx")
    assert not (tmp_path / "x.onnx").exists()
    # a view without its NOCS map is named when the head is on (and is no problem when it is off)
    data = tmp_path / "render"
    shutil.copytree(tiny_render, data)
    coord = sorted(data.rglob("*_coord.png"))[0]
    coord.unlink()
    assert_one_line_error(train_cli(f"data.train={data}", "model.nocs_head=true", f"output_dir={tmp_path / 'r'}"),
                          str(coord), "file not found", "model.nocs_head")
    assert not (tmp_path / "r").exists()
