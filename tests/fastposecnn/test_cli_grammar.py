"""One grammar across fpc-train and fpc-infer, as the user meets it: --device and the `device`
key take auto | cpu | cuda | cuda:N and the run records the device; `fpc-train --resume RUN`
continues from the run's saved config (overrides apply and are recorded; the old `--resume
output_dir=RUN` form still works); --print-config prints the resolved config and does nothing
else; the help texts name the shipped checkpoint independently of the working folder."""

import json
import os

import numpy as np
import pytest
import torch
import yaml

from clitools import assert_one_line_error, run_cli, run_cli_in
from fastposecnn.cli import SHIPPED_CHECKPOINT
from fastposecnn.config import train_config
from fastposecnn.testing.toy_views import write_toy_dataset
from fastposecnn.training.state import load_state

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY = ["data.size=[64,48]", "data.workers=0", "data.augment=null", "model.pyramid_channels=8",
        "model.segmentation_channels=8", "optim.batch_size=2", "threads=1", "schedule.stage1_steps=1",
        "schedule.stage2_steps=2", "schedule.val_every_steps=1000", "schedule.ckpt_every_steps=1000",
        "loss.min_instance_area=2"]


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    root = tmp_path_factory.mktemp("grammar")
    write_toy_dataset(root / "train", 2, np.random.default_rng(3), size=(64, 48))
    return root


def _json(path):
    return json.loads(path.read_text())


def test_the_device_grammar_is_the_same_for_the_flag_and_the_key(tmp_path):
    out = tmp_path / "never"
    for argv in (["--device", "gpu"], ["device=gpu"], ["device=cuda:x"], ["--device", "cuda:-1"]):
        proc = run_cli("fpc-train", *argv, "data.train=x", f"output_dir={out}")
        assert_one_line_error(proc, "expected auto, cpu, cuda or cuda:N")
    proc = run_cli("fpc-infer", "--images", tmp_path, "--out", out, "--device", "cuda:1x")
    assert_one_line_error(proc, "argument --device", "expected auto, cpu, cuda or cuda:N")
    if not torch.cuda.is_available():
        for argv in (["--device", "cuda:1"], ["device=cuda:1"], ["--device", "cuda"]):
            proc = run_cli("fpc-train", *argv, "data.train=x", f"output_dir={out}")
            assert_one_line_error(proc, "torch sees no CUDA device")
        proc = run_cli("fpc-infer", "--images", tmp_path, "--out", out, "--device", "cuda:1")
        assert_one_line_error(proc, "argument --device: cuda:1", "torch sees no CUDA device")
    assert not out.exists()
    # the flag and the key are one setting: the flag, given last, wins
    cfg = yaml.safe_load(run_cli("fpc-train", "device=cuda:1", "--device", "cuda:0", "--print-config").stdout)
    assert cfg["device"] == "cuda:0"


def test_resume_run_continues_from_its_saved_config_and_records_overrides(toy, tmp_path):
    run = tmp_path / "run"
    first = run_cli("fpc-train", *TINY, f"data.train={toy / 'train'}", f"output_dir={run}",
                    "schedule.stop_at_step=1")
    assert first.returncode == 0, first.stderr[-2000:]
    used = "cuda:0" if torch.cuda.is_available() else "cpu"
    assert f"fpc-train: device {used} (auto; CUDA available: " in first.stdout
    record = _json(run / "run.json")
    assert record["device"] == used and record["config_file"] is None
    assert record["batch_size"] == {"per_rank": 2, "ranks": 1, "total": 2}
    # the new form: the run folder alone, its config.yaml, then the overrides
    again = run_cli("fpc-train", "--resume", run, "schedule.stop_at_step=2")
    assert again.returncode == 0, again.stderr[-2000:]
    assert "trained 2 steps" in again.stdout
    assert load_state(run / "checkpoints" / "last_state.pt")["step"] == 2
    resumed = _json(run / "run_resume_1.json")
    assert "schedule.stop_at_step=2" in resumed["argv"] and resumed["config_file"] == str(run / "config.yaml")
    assert yaml.safe_load((run / "config.yaml").read_text())["schedule"]["stop_at_step"] == 2
    # the old form: the whole command line with --resume output_dir=RUN
    old = run_cli("fpc-train", *TINY, f"data.train={toy / 'train'}", "--resume", f"output_dir={run}")
    assert old.returncode == 0, old.stderr[-2000:]
    assert "trained 3 steps" in old.stdout and (run / "run_resume_2.json").is_file()
    assert load_state(run / "checkpoints" / "last_state.pt")["step"] == 3


def test_resume_run_refusals(toy, tmp_path):
    proc = run_cli("fpc-train", "--resume", tmp_path / "none")
    assert_one_line_error(proc, str(tmp_path / "none" / "config.yaml"), "nothing to resume")
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(yaml.safe_dump(train_config(None, [f"output_dir={run}"])))
    proc = run_cli("fpc-train", "--resume", run, "--config", os.path.join(ROOT, "configs/train/cpu_small.yaml"))
    assert_one_line_error(proc, f"--resume {run}", "leave out --config")
    proc = run_cli("fpc-train", "--resume", run, f"output_dir={tmp_path / 'other'}")
    assert_one_line_error(proc, "a resumed run stays in its folder")
    assert sorted(os.listdir(run)) == ["config.yaml"] and not (tmp_path / "other").exists()


def test_print_config_prints_every_resolved_key_and_does_nothing_else(tmp_path):
    recipe = os.path.join(ROOT, "configs", "train", "cpu_small.yaml")
    out = tmp_path / "out"
    argv = ["optim.lr=0.01", f"output_dir={out}", "data.train=nowhere", "--device", "cpu"]
    proc = run_cli("fpc-train", "--config", recipe, *argv, "--print-config")
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    printed = yaml.safe_load(proc.stdout)
    assert printed == train_config(recipe, argv[:-2] + ["device=cpu"])
    assert printed["optim"]["lr"] == 0.01 and printed["device"] == "cpu" and "loss" in printed
    assert not out.exists()


def test_help_names_the_shipped_checkpoint_wherever_it_is_run(tmp_path):
    texts = [run_cli_in(cwd, "fpc-infer", "--help").stdout for cwd in (ROOT, tmp_path)]
    assert texts[0] == texts[1]
    assert os.path.basename(SHIPPED_CHECKPOINT) in "".join(texts[0].split())
    train_help = run_cli("fpc-train", "--help").stdout
    assert "ResNet" not in train_help and "model.backbone" in train_help
