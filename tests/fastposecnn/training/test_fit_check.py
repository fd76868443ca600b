"""The fit check: a small network trained on four toy views must fit them. A regression in the
targets, the losses, the matching or the decoding shows here at once (benchmarks/bench_learning.py
--fit runs the same check on rendered views and records its curve)."""

import csv

import numpy as np

from fastposecnn.config import train_config
from fastposecnn.testing.toy_views import write_toy_dataset
from fastposecnn.training import train

FIT = ["data.size=[96,72]", "data.workers=0", "data.augment=null", "model.pyramid_channels=16",
       "model.segmentation_channels=16", "model.dropout=0.0", "optim.batch_size=4", "optim.lr=3e-3",
       "schedule.stage1_steps=40", "schedule.stage2_steps=120", "schedule.val_every_steps=160",
       "schedule.log_every_steps=40", "schedule.ckpt_every_steps=160", "val.min_instance_area=10",
       "loss.min_instance_area=5", "threads=1"]


def test_four_views_are_fitted(tmp_path):
    data = tmp_path / "views"
    write_toy_dataset(data, 4, np.random.default_rng(0), size=(96, 72))
    out = tmp_path / "run"
    train(train_config(None, FIT + [f"data.train={data}", f"data.val={data}", f"output_dir={out}"]))
    with open(out / "log.csv", newline="") as f:
        last = [r for r in csv.DictReader(f) if r["kind"] == "val"][-1]
    assert int(last["step"]) == 160
    # measured at these settings: 3D25 95.8, 3D50 63.9, 10°10cm 91.7; an untrained network: ~0
    assert float(last["3D25"]) >= 75, last
    assert float(last["10°10cm"]) >= 60, last
