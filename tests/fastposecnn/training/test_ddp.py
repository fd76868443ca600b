"""fpc-train under `torchrun --nproc_per_node 2` on gloo (CPU): both ranks end with the same
weights, only rank 0 writes the run's files (once per step, each checkpoint loadable), and
`--resume` under torchrun continues the run exactly."""

import csv
import json
import os
import subprocess

import numpy as np
import pytest
import torch

from clitools import BIN
from fastposecnn.checkpoint import load_checkpoint
from fastposecnn.testing.toy_views import write_toy_dataset
from fastposecnn.training.state import load_state

PROBE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "ddp_probe.py")
# 1 mask-stage step and 2 of both stages (the DDP wrapper is rebuilt at the switch); 2 views a
# rank a step; validation (rank 0, broadcast to rank 1) at every stage's end and every 2 steps
TINY = ["data.size=[64,48]", "data.workers=0", "data.augment=null", "model.pyramid_channels=8",
        "model.segmentation_channels=8", "optim.batch_size=2", "optim.lr=0.002", "device=cpu",
        "threads=1", "schedule.stage1_steps=1", "schedule.stage2_steps=2", "schedule.log_every_steps=1",
        "schedule.val_every_steps=2", "schedule.ckpt_every_steps=1", "val.num_hypotheses=16",
        "val.min_instance_area=4", "loss.min_instance_area=2"]


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    root = tmp_path_factory.mktemp("ddp")
    write_toy_dataset(root / "train", 4, np.random.default_rng(20), size=(64, 48))
    write_toy_dataset(root / "val", 2, np.random.default_rng(21), size=(64, 48))
    return root


def torchrun(toy, out, probe_dir, *extra):
    """fpc-train on 2 gloo ranks -> {rank: what ddp_probe recorded}."""
    os.makedirs(probe_dir)
    cmd = [os.path.join(BIN, "torchrun"), "--standalone", "--nproc_per_node", "2", PROBE, str(probe_dir),
           *TINY, f"data.train={toy / 'train'}", f"data.val={toy / 'val'}", f"output_dir={out}", *extra]
    env = dict(os.environ, OMP_NUM_THREADS="1", PYOPENGL_PLATFORM="egl")
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Grad strides do not match" not in proc.stderr, proc.stderr[-3000:]
    return {r: torch.load(os.path.join(probe_dir, f"rank{r}.pt"), weights_only=False) for r in (0, 1)}


def _rows(out, kind):
    with open(os.path.join(out, "log.csv"), newline="") as f:
        return [int(r["step"]) for r in csv.DictReader(f) if r["kind"] == kind]


@pytest.fixture(scope="module")
def run(toy, tmp_path_factory):
    root = tmp_path_factory.mktemp("ddp_run")
    return root / "run", torchrun(toy, root / "run", root / "probe")


@pytest.mark.slow
def test_both_ranks_end_with_the_same_weights_and_only_rank_0_writes(run):
    out, ranks = run
    assert ranks[0]["world"] == ranks[1]["world"] == 2 and ranks[0]["step"] == ranks[1]["step"] == 3
    params = ranks[0]["parameters"]
    for name, value in params.items():
        assert torch.equal(value, ranks[1]["parameters"][name]), name
    assert any(not torch.equal(v, ranks[0]["initial"][k]) for k, v in params.items())  # it trained
    # rank 0 saves last_state.pt and last.pt at each of the 3 steps (best.pt at a new best);
    # rank 1 never writes
    assert ranks[1]["writes"] == []
    assert ranks[0]["writes"].count("last_state.pt") == ranks[0]["writes"].count("last.pt") == 3
    assert set(ranks[0]["writes"]) <= {"last_state.pt", "last.pt", "best.pt"}
    assert sorted(os.listdir(out / "checkpoints")) == sorted(set(ranks[0]["writes"]))
    # each row once: one train row a step, validation at steps 1 (stage end), 2 and 3
    assert _rows(out, "train") == [1, 2, 3] and _rows(out, "val") == [1, 2, 3]
    record = json.loads((out / "run.json").read_text())
    assert record["world_size"] == 2 and record["batch_size"] == {"per_rank": 2, "ranks": 2, "total": 4}
    # the checkpoint is rank 0's model (buffers included), and it loads
    model, ckpt = load_checkpoint(out / "checkpoints" / "last.pt")
    assert ckpt["extra"]["step"] == 3
    state = model.state_dict()
    for name, value in {**params, **ranks[0]["buffers"]}.items():
        assert torch.equal(state[name], value), name


@pytest.mark.slow
def test_resume_under_torchrun_continues_the_same_run(toy, run, tmp_path):
    out, ranks = run
    resumed = tmp_path / "resumed"
    stopped = torchrun(toy, resumed, tmp_path / "probe_a", "schedule.stop_at_step=2")
    assert stopped[0]["step"] == stopped[1]["step"] == 2
    assert load_state(resumed / "checkpoints" / "last_state.pt")["step"] == 2
    again = torchrun(toy, resumed, tmp_path / "probe_b", "--resume")
    assert again[0]["step"] == again[1]["step"] == 3
    for r in (0, 1):
        for name, value in ranks[0]["parameters"].items():
            assert torch.equal(again[r]["parameters"][name], value), (r, name)
    assert again[1]["writes"] == [] and again[0]["writes"].count("last.pt") == 1
    assert _rows(resumed, "train") == [1, 2, 3] and _rows(resumed, "val") == [1, 2, 3]
    assert os.path.isfile(resumed / "run_resume_2.json")
    final = load_state(resumed / "checkpoints" / "last_state.pt")
    reference = load_state(out / "checkpoints" / "last_state.pt")
    assert final["step"] == 3
    for name, value in reference["model"].items():
        assert torch.equal(final["model"][name], value), name
