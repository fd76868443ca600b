"""fpc-train and fpc-infer refuse, in one line and before any work, values that would exhaust
memory or overflow (the limit in the message), and a training folder is one run's at a time: a
second --force while one trains is refused, SIGTERM leaves no temporary file, a failed start
leaves nothing, a foreign last_state.pt is named."""

import os
import signal
import time

import numpy as np
import pytest
import torch

from clitools import assert_interrupted, assert_one_line_error, run_cli, snapshot
from fastposecnn.checkpoint import save_checkpoint
from fastposecnn.config import INFER_BYTES_PER_PX
from fastposecnn.model import FastPoseCNN
from fastposecnn.testing.toy_views import write_toy_dataset
from nocs.limits import MAX_IMAGE_SIDE_PX, MEMORY_FRACTION, available_memory_bytes

TINY = ["data.size=[64,48]", "data.workers=0", "data.augment=null", "model.pyramid_channels=8",
        "model.segmentation_channels=8", "optim.batch_size=2", "schedule.stage1_steps=0",
        "schedule.stage2_steps=1", "schedule.ckpt_every_steps=1", "val.num_hypotheses=16", "threads=1"]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("bounds")
    write_toy_dataset(root / "train", 4, np.random.default_rng(1), size=(64, 48))
    torch.manual_seed(0)
    save_checkpoint(root / "tiny.pt", FastPoseCNN(pyramid_channels=8, segmentation_channels=8))
    return root


def test_fpc_infer_bounds_size_batch_voting_and_intrinsics(data, tmp_path):
    out = tmp_path / "o"
    base = ["fpc-infer", "--checkpoint", data / "tiny.pt", "--dataset", data / "train", "--out", out]
    proc = run_cli(*base, "--size", "100000x100000")
    assert_one_line_error(proc, "--size", "100000x100000", str(MAX_IMAGE_SIDE_PX))
    proc = run_cli(*base, "--set", "num_hypotheses=1e9")
    assert_one_line_error(proc, "num_hypotheses", "1000000000", "needs about", "available")
    proc = run_cli(*base, "--intrinsics", "1e308,1e308,320,240")
    assert_one_line_error(proc, "--intrinsics", "at most 1e+07 px")
    need = INFER_BYTES_PER_PX * 16000 * 16000 * 4
    if available_memory_bytes() * MEMORY_FRACTION < need:
        proc = run_cli(*base, "--size", "16000x16000", "--batch", "8")
        assert_one_line_error(proc, "--size 16000x16000 with --batch 4", "needs about", "available")
    assert not out.exists()


def test_fpc_train_bounds_size_and_batch(data, tmp_path):
    out = tmp_path / "run"
    base = ["fpc-train", *TINY, f"data.train={data / 'train'}", f"output_dir={out}"]
    proc = run_cli(*base, "data.size=[100000,100000]")
    assert_one_line_error(proc, "data.size", "100000x100000", str(MAX_IMAGE_SIDE_PX))
    proc = run_cli(*base, "optim.batch_size=1e12")
    assert_one_line_error(proc, "optim.batch_size = 1000000000000", "needs about", "available")
    assert not out.exists()


def test_resume_names_a_foreign_state_file_and_cleans_stale_temporaries(data, tmp_path):
    out = tmp_path / "run"
    proc = run_cli("fpc-train", *TINY, f"data.train={data / 'train'}", f"output_dir={out}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    stale = out / "checkpoints" / ".tmp-k1ll3d_x.pt"      # what a SIGKILL mid-write leaves
    stale.write_bytes(b"half a checkpoint")
    proc = run_cli("fpc-train", *TINY, "schedule.stage2_steps=2", f"data.train={data / 'train'}",
                   f"output_dir={out}", "--resume")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not stale.exists()
    state = out / "checkpoints" / "last_state.pt"
    torch.save({"weights": torch.zeros(2)}, state)            # a torch file of another kind
    before = snapshot(out)
    proc = run_cli("fpc-train", *TINY, "schedule.stage2_steps=3", f"data.train={data / 'train'}",
                   f"output_dir={out}", "--resume")
    assert_one_line_error(proc, str(state), "not an fpc-train training state", "missing")
    assert snapshot(out) == before


def test_a_failed_start_leaves_nothing_so_a_plain_rerun_starts(data, tmp_path):
    broken = tmp_path / "broken"
    write_toy_dataset(broken, 4, np.random.default_rng(1), size=(64, 48))
    for name in ("0000", "0001", "0002", "0003"):
        (broken / "00000" / f"{name}_color.png").write_bytes(b"not a png")
    out = tmp_path / "run"
    proc = run_cli("fpc-train", *TINY, f"data.train={broken}", f"output_dir={out}")
    assert_one_line_error(proc, "_color.png")
    assert not out.exists() or os.listdir(out) == []
    proc = run_cli("fpc-train", *TINY, f"data.train={data / 'train'}", f"output_dir={out}")
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_force_while_another_run_trains_is_refused_and_sigterm_cleans_up(data, tmp_path):
    import subprocess
    out = tmp_path / "run"
    argv = [os.path.join(os.path.dirname(__import__("sys").executable), "fpc-train"), *TINY,
            "schedule.stage2_steps=100000", "schedule.ckpt_every_steps=1", "schedule.val_every_steps=100000",
            f"data.train={data / 'train'}", f"output_dir={out}"]
    first = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=dict(os.environ, OMP_NUM_THREADS="1"))
    try:
        deadline = time.time() + 600
        while not (out / "checkpoints" / "last_state.pt").exists():
            assert first.poll() is None and time.time() < deadline, first.communicate()[1][-2000:]
            time.sleep(0.5)
        proc = run_cli("fpc-train", *TINY, f"data.train={data / 'train'}", f"output_dir={out}", "--force")
        assert_one_line_error(proc, str(out), "another fpc-train is writing into this folder")
        assert first.poll() is None                              # the first one trains on
        first.send_signal(signal.SIGTERM)
        stdout, stderr = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
    assert_interrupted(subprocess.CompletedProcess(argv, first.returncode, stdout, stderr),
                       "terminated", 143)
    assert [n for n in os.listdir(out / "checkpoints") if n.startswith(".tmp-")] == []
    assert (out / "checkpoints" / "last_state.pt").exists()    # what --resume continues


def test_the_validation_metrics_are_named_from_the_one_headline_table():
    """val.metrics / val.best_metric take the names metrics.evaluate computes (nocs.metric_names),
    rotation- and translation-only ones too, and refuse others naming the key."""
    from nocs.errors import ConfigError
    from nocs.metric_names import HEADLINES
    from fastposecnn.config import train_config
    from metrics.evaluate import HEADLINES as EVALUATED
    assert EVALUATED is HEADLINES
    cfg = train_config(None, ['val.metrics=["10°", "2cm", "3D50"]', "val.best_metric=10cm"])
    assert cfg["val"]["metrics"] == ["10°", "2cm", "3D50"] and cfg["val"]["best_metric"] == "10cm"
    with pytest.raises(ConfigError, match="val.metrics"):
        train_config(None, ['val.metrics=["3D60"]'])
