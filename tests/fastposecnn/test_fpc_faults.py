"""fpc-train and fpc-infer as a hostile but realistic user runs them: reruns, divergence, bad
values and file-system faults give one line naming the thing, a non-zero exit, no traceback, and
leave earlier outputs byte-identical."""

import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest
import torch

from clitools import assert_one_line_error, run_cli, snapshot
from fastposecnn.checkpoint import checkpoint_dict, load_checkpoint, save_checkpoint
from fastposecnn.model import FastPoseCNN
from fastposecnn.testing.toy_views import write_toy_dataset
from fastposecnn.training.state import load_state

TINY = ["data.size=[64,48]", "data.workers=0", "data.augment=null", "model.pyramid_channels=8",
        "model.segmentation_channels=8", "optim.batch_size=2", "schedule.stage1_steps=1",
        "schedule.stage2_steps=1", "schedule.ckpt_every_steps=1", "val.num_hypotheses=16",
        "threads=1"]
TINY_MODEL = {"pyramid_channels": 8, "segmentation_channels": 8}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    write_toy_dataset(root / "train", 4, np.random.default_rng(1), size=(64, 48))
    write_toy_dataset(root / "val", 2, np.random.default_rng(2), size=(640, 480))
    torch.manual_seed(0)
    save_checkpoint(root / "tiny.pt", FastPoseCNN(**TINY_MODEL))
    return root


@pytest.fixture(scope="module")
def first_run(data):
    out = data / "run"
    proc = run_cli("fpc-train", *TINY, f"data.train={data / 'train'}", f"output_dir={out}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out


def test_a_plain_rerun_into_a_run_folder_is_refused_and_force_replaces_the_run(data, first_run, tmp_path):
    before = snapshot(first_run)
    proc = run_cli("fpc-train", *TINY, f"data.train={data / 'train'}", f"output_dir={first_run}")
    assert_one_line_error(proc, str(first_run), "holds an earlier run", "--resume", "--force")
    assert snapshot(first_run) == before
    # a failing rerun (bad value) is refused before anything is written
    proc = run_cli("fpc-train", *TINY, "optim.lr=abc", f"data.train={data / 'train'}", f"output_dir={first_run}")
    assert_one_line_error(proc, "optim.lr", "'abc'", "a number")
    assert snapshot(first_run) == before
    # --force replaces the run as a whole: no file of the old run is left
    copy = tmp_path / "copy"
    os.makedirs(copy / "checkpoints")
    (copy / "checkpoints" / "best.pt").write_bytes(before["checkpoints/last.pt"])
    (copy / "run.json").write_text("{}")
    proc = run_cli("fpc-train", *TINY, "val.min_instance_area=1", f"data.train={data / 'train'}",
                   f"output_dir={copy}", "--force")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not (copy / "checkpoints" / "best.pt").exists() and (copy / "checkpoints" / "last.pt").exists()
    # --force never deletes a folder that is not a training run
    stranger = tmp_path / "photos"
    stranger.mkdir()
    (stranger / "holiday.jpg").write_bytes(b"jpeg")
    proc = run_cli("fpc-train", *TINY, f"data.train={data / 'train'}", f"output_dir={stranger}", "--force")
    assert_one_line_error(proc, "photos", "not a folder this command made")
    assert (stranger / "holiday.jpg").read_bytes() == b"jpeg"


# fpc-train as its console script runs it, SIGKILLed half-way through writing its first
# checkpoint file (checkpoints/last_state.pt, the first file a checkpoint writes)
KILLED_IN_FIRST_CHECKPOINT = """
import os, signal, sys
from nocs.atomic import atomic_path
from fastposecnn.training import hooks

def killed_while_writing(path, data):
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data[:len(data) // 2])
        os.kill(os.getpid(), signal.SIGKILL)

hooks.atomic_write_bytes = killed_while_writing
from fastposecnn.cli import train_main
sys.argv[0] = "fpc-train"
sys.exit(train_main(sys.argv[1:]))
"""


def test_a_run_killed_in_its_first_checkpoint_write_is_no_dead_end(data, tmp_path):
    """What the kill leaves (run files, a half-written temporary, no checkpoint) is nothing to
    resume: --resume says so and changes nothing; a plain start replaces it, with one warning."""
    out = tmp_path / "killed"
    args = [*TINY, f"data.train={data / 'train'}", f"output_dir={out}"]
    proc = subprocess.run([sys.executable, "-c", KILLED_IN_FIRST_CHECKPOINT, *args], capture_output=True,
                          text=True, env=dict(os.environ, OMP_NUM_THREADS="1"), timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    left = snapshot(out)
    assert {".nocs-run", "run.json", "config.yaml"} <= set(left), sorted(left)
    assert [n for n in left if n.startswith("checkpoints/")] and all(
        n.startswith("checkpoints/.tmp-") for n in left if n.startswith("checkpoints/")), sorted(left)
    proc = run_cli("fpc-train", *args, "--resume")
    assert_one_line_error(proc, "last_state.pt", "nothing to resume (train without --resume)")
    assert snapshot(out) == left
    proc = run_cli("fpc-train", *args)
    assert proc.returncode == 0, proc.stderr[-2000:]
    warnings = [l for l in proc.stderr.replace("\r", "\n").splitlines() if l.startswith("warning:")]
    assert warnings == [f"warning: {out}: an earlier fpc-train run that saved no checkpoint (killed "
                        "before its first); starting afresh in its place"], proc.stderr[-2000:]
    now = snapshot(out)
    assert {"checkpoints/last.pt", "checkpoints/last_state.pt"} <= set(now)
    assert not [n for n in now if ".tmp-" in n] and now["run.json"] != left["run.json"]
    assert load_state(out / "checkpoints" / "last_state.pt")["step"] == 2


def test_a_training_set_without_any_object_is_refused_and_empty_views_are_negatives(data, tmp_path):
    empty = tmp_path / "empty"
    write_toy_dataset(empty, 3, np.random.default_rng(3), size=(64, 48), n_objects=(0, 0))
    out = tmp_path / "o"
    proc = run_cli("fpc-train", *TINY, f"data.train={empty}", f"output_dir={out}")
    assert_one_line_error(proc, f"{empty}: no object instance in the labels of its 3 view(s)")
    assert not out.exists()
    mixed = tmp_path / "mixed"      # views without objects beside views with some: they train
    write_toy_dataset(mixed / "a", 2, np.random.default_rng(3), size=(64, 48), n_objects=(0, 0))
    write_toy_dataset(mixed / "b", 1, np.random.default_rng(4), size=(64, 48))
    proc = run_cli("fpc-train", *TINY, f"data.train={mixed}", f"output_dir={out}")
    assert proc.returncode == 0 and "trained 2 steps" in proc.stdout, proc.stderr[-2000:]


def test_values_are_type_and_range_checked_before_anything_runs(data, tmp_path):
    out = tmp_path / "o"
    for bad, words in (("optim.batch_size=two", ("optim.batch_size", "an integer")),
                       ("optim.batch_size=0", ("optim.batch_size", "> 0")),
                       ("data.size=[64]", ("data.size",)),
                       ("data.intrinsics=-5,5,1,1", ("data.intrinsics", "fx, fy > 0")),
                       ("device=gpu", ("device", "expected auto, cpu, cuda or cuda:N"))):
        proc = run_cli("fpc-train", *TINY, bad, f"data.train={data / 'train'}", f"output_dir={out}")
        assert_one_line_error(proc, *words)
        assert not out.exists()
    proc = run_cli("fpc-train", *TINY, "optim.lr=1e-3", "schedule.stage2_steps=0",
                   f"data.train={data / 'train'}", f"output_dir={out}")
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_a_diverging_run_stops_with_one_line_and_keeps_the_last_good_checkpoint(data, tmp_path):
    """A learning rate that grows (warm-up towards 1e6) makes the loss climb away from its start:
    the run stops at the step breaking the rule (named), exit 3; the checkpoint kept is the last
    one whose weights the next step judged good (that of step N-1 made the loss of step N)."""
    out = tmp_path / "div"
    proc = run_cli("fpc-train", *TINY, "optim.lr=1e6", "optim.lr_schedule=cosine", "optim.warmup_steps=100000",
                   "schedule.stage1_steps=0", "schedule.stage2_steps=30", f"data.train={data / 'train'}",
                   f"output_dir={out}")
    line = assert_one_line_error(proc, "diverged at step", "(divergence.loss_factor)", code=3)
    diverged_at = int(re.search(r"diverged at step (\d+): loss [0-9.e+]+ is over 100 x", line).group(1))
    assert diverged_at >= 3, line
    last = out / "checkpoints" / "last.pt"
    assert f"the last good checkpoint is {last}" in line
    _, ckpt = load_checkpoint(last)
    assert ckpt["extra"]["step"] == diverged_at - 2
    assert load_state(out / "checkpoints" / "last_state.pt")["step"] == diverged_at - 2
    assert not (out / "checkpoints" / "best.pt").exists()     # no validation set, so no best
    assert not [n for n in os.listdir(out / "checkpoints") if n.startswith(".tmp-")]
    proc = run_cli("fpc-infer", "--checkpoint", last, "--dataset", data / "val",
                   "--out", tmp_path / "inf", "--no-overlays")
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_a_loss_that_jumps_a_millionfold_or_a_huge_gradient_is_divergence(data, tmp_path):
    """The issue's run (optim.lr=1e6: the loss rises ~10^7-fold at step 2) stops there and writes
    no checkpoint of the weights that made that loss; a gradient norm over divergence.max_grad_norm
    stops a run too."""
    out = tmp_path / "jump"
    proc = run_cli("fpc-train", *TINY, "optim.lr=1e6", "schedule.stage1_steps=0", "schedule.stage2_steps=5",
                   f"data.train={data / 'train'}", f"output_dir={out}")
    line = assert_one_line_error(proc, "diverged at step 2: loss", "over 100 x the stage's first loss",
                                 "(divergence.loss_factor)", code=3)
    assert "last good checkpoint" not in line and not (out / "checkpoints").exists()
    proc = run_cli("fpc-train", *TINY, "divergence.loss_factor=null", "divergence.max_grad_norm=1e-3",
                   f"data.train={data / 'train'}", f"output_dir={tmp_path / 'grad'}")
    assert_one_line_error(proc, "diverged at step 1: gradient norm", "is over 0.001",
                          "(divergence.max_grad_norm; loss", code=3)


def test_fpc_infer_refuses_a_checkpoint_with_non_finite_weights(data, tmp_path):
    model = FastPoseCNN(**TINY_MODEL)
    ckpt = checkpoint_dict(model)
    ckpt["state_dict"]["heads.mask.weight"][0, 0] = float("nan")
    torch.save(ckpt, tmp_path / "nan.pt")
    proc = run_cli("fpc-infer", "--checkpoint", tmp_path / "nan.pt", "--dataset", data / "val",
                   "--out", tmp_path / "o")
    assert_one_line_error(proc, "nan.pt", "non-finite weights", "heads.mask.weight")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("where,key,value,shown", [
    ("extra", "train_config", {"data": {"size": [0, 0]}}, "extra.train_config.data.size = [0, 0]"),
    ("extra", "min_score", float("nan"), "extra.min_score = nan"),
    ("extra", "min_score", 5.0, "extra.min_score = 5.0"),
    ("extra", "train_config", {"val": {"min_instance_area": -3}}, "extra.train_config.val.min_instance_area = -3"),
    ("model_config", "pad_multiple", 0, "model_config.pad_multiple = 0"),
    ("extra", "train_config", ["not", "a", "mapping"], "extra.train_config"),
])
def test_fpc_infer_refuses_a_checkpoint_whose_stored_settings_break_their_rules(data, tmp_path, where, key,
                                                                                value, shown):
    """A checkpoint's settings meet the rules of the keys they were set with (--set min_score=5 is
    refused, so is a checkpoint's 5.0): one line naming the file and the value, nothing written."""
    ckpt = checkpoint_dict(FastPoseCNN(**TINY_MODEL))
    ckpt[where][key] = value
    torch.save(ckpt, tmp_path / "edited.pt")
    for source in (["--images", data / "val" / "00000"], ["--dataset", data / "val"]):
        proc = run_cli("fpc-infer", "--checkpoint", tmp_path / "edited.pt", *source, "--out", tmp_path / "o")
        assert_one_line_error(proc, "edited.pt", shown)
        assert not (tmp_path / "o").exists()
    if value == 5.0:   # the same rule as on the command line
        proc = run_cli("fpc-infer", "--checkpoint", data / "tiny.pt", "--images", data / "val" / "00000",
                       "--out", tmp_path / "o", "--set", "min_score=5")
        assert_one_line_error(proc, "min_score = 5", "expected null or a number >= 0 and <= 1")


def test_resume_with_another_model_config_names_the_keys(data, first_run):
    before = snapshot(first_run)
    proc = run_cli("fpc-train", *TINY, "model.pyramid_channels=16", f"data.train={data / 'train'}",
                   f"output_dir={first_run}", "--resume")
    assert_one_line_error(proc, "last_state.pt", "model.pyramid_channels", "8 there, 16 here")
    assert snapshot(first_run) == before


def test_output_dir_that_is_a_file_under_a_file_or_inside_the_data(data, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    for out, words in ((f, ("file", "not a folder")), (f / "sub", ("file", "under a file")),
                       (data / "train" / "run", ("overlap the input",))):
        proc = run_cli("fpc-train", *TINY, f"data.train={data / 'train'}", f"output_dir={out}")
        assert_one_line_error(proc, *words)
    assert f.read_text() == "x"


def test_a_full_disk_ends_in_one_line_and_the_checkpoints_stay_whole(data, small_disk):
    disk = small_disk(900)
    proc = run_cli("fpc-train", *TINY, "schedule.stage2_steps=3", f"data.train={data / 'train'}",
                   f"output_dir={disk / 'run'}")
    assert_one_line_error(proc, "No space left on device")
    for name in os.listdir(disk / "run" / "checkpoints") if (disk / "run" / "checkpoints").exists() else []:
        assert not name.startswith(".tmp-"), name


def test_read_only_and_permission_denied_output_folders(data, small_disk, tmp_path):
    ro = small_disk(64, read_only=True)
    proc = run_cli("fpc-infer", "--checkpoint", data / "tiny.pt", "--dataset", data / "val",
                   "--out", ro / "out", "--no-overlays")
    assert_one_line_error(proc, "Read-only file system")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)                 # nobody may write, root included once bound by modes
    proc = run_cli("fpc-infer", "--checkpoint", data / "tiny.pt", "--dataset", data / "val",
                   "--out", locked / "out", "--no-overlays", bound_by_permissions=True)
    assert_one_line_error(proc, "locked", "Permission denied")
    assert os.listdir(locked) == []


def test_fpc_infer_reruns_replace_as_a_whole_or_are_refused(data, tmp_path):
    out = tmp_path / "res"
    out.mkdir()    # an existing empty folder is fine
    common = ["--checkpoint", data / "tiny.pt", "--out", out, "--no-overlays"]
    assert run_cli("fpc-infer", *common, "--dataset", data / "val").returncode == 0
    first = snapshot(out)
    other = tmp_path / "other"
    write_toy_dataset(other / "x", 1, np.random.default_rng(5), size=(640, 480))
    proc = run_cli("fpc-infer", *common, "--dataset", other)
    assert_one_line_error(proc, str(out), "not empty", "--force")
    assert snapshot(out) == first
    proc = run_cli("fpc-infer", *common, "--dataset", other, "--force")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert sorted(n for n in os.listdir(out) if n.endswith(".pkl")) == ["results_x_00000_0000.pkl"]
    mode = os.stat(out / "results_x_00000_0000.pkl").st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask and os.stat(out).st_mode & 0o777 == 0o777 & ~umask
    proc = run_cli("fpc-infer", "--checkpoint", data / "tiny.pt", "--dataset", data / "val",
                   "--out", data / "val" / "res")
    assert_one_line_error(proc, "overlap the input")


def test_fpc_infer_device_and_intrinsics_checks(data, tmp_path):
    base = ["--checkpoint", data / "tiny.pt", "--dataset", data / "val", "--out", tmp_path / "o"]
    for device in ("gpu0", "meta"):
        proc = run_cli("fpc-infer", *base, "--device", device)
        assert_one_line_error(proc, f"argument --device: {device!r}", "expected auto, cpu, cuda or cuda:N")
    for text, words in (("-500,500,320,240", ("fx and fy must be positive",)),
                        ("0,500,320,240", ("fx and fy must be positive",)),
                        ("inf,500,320,240", ("finite",)), ("500,500,nan,240", ("finite",))):
        proc = run_cli("fpc-infer", *base, f"--intrinsics={text}")
        assert_one_line_error(proc, "--intrinsics", *words)
    assert not (tmp_path / "o").exists()
