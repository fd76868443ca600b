"""Resumable sampler, RNG capture and the training log."""

import numpy as np
import torch

from fastposecnn.training.log import TrainLog
from fastposecnn.training.state import ResumableSampler, rng_state, set_rng_state


def test_sampler_epochs_ranks_and_resume_offset():
    a = list(ResumableSampler(10, seed=1, epoch=0, batch_size=2))
    assert sorted(a) == list(range(10))
    assert a != list(ResumableSampler(10, seed=1, epoch=1, batch_size=2))
    assert a == list(ResumableSampler(10, seed=1, epoch=0, batch_size=2))
    assert list(ResumableSampler(10, seed=1, epoch=0, batch_size=2, start_batch=3)) == a[6:]
    r0 = list(ResumableSampler(10, 1, 0, batch_size=2, rank=0, world=2))
    r1 = list(ResumableSampler(10, 1, 0, batch_size=2, rank=1, world=2))
    assert len(r0) == len(r1) == 6 and set(r0) | set(r1) == set(range(10))
    assert ResumableSampler.batches_per_epoch(10, 2, 2) == 3


def test_rng_state_round_trip():
    state = rng_state()
    x = torch.rand(3), np.random.rand(3)
    set_rng_state(state)
    y = torch.rand(3), np.random.rand(3)
    assert torch.equal(x[0], y[0]) and np.array_equal(x[1], y[1])


def test_log_csv_png_and_reload(tmp_path):
    log = TrainLog(tmp_path)
    for step in (1, 2, 3):
        log.append({"kind": "train", "step": step, "loss": 1.0 / step, "mask_ce": 0.5, "stage": "mask"})
    log.append({"kind": "val", "step": 3, "loss": 0.4, "3D25": 12.5, "stage": "all"})
    log.write()
    assert (tmp_path / "curves.png").stat().st_size > 1000
    back = TrainLog.load(tmp_path, max_step=2)
    assert [r["step"] for r in back.rows] == [1, 2] and back.rows[1]["loss"] == 0.5
    full = TrainLog.load(tmp_path)
    assert full.rows[-1]["3D25"] == 12.5 and full.rows[-1]["kind"] == "val"
