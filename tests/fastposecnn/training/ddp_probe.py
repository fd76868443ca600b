"""fpc-train's entry point as torchrun starts it, recording what each rank did: run by
tests/fastposecnn/training/test_ddp.py as `torchrun ... ddp_probe.py PROBE_DIR fpc-train-args...`.

PROBE_DIR/rank{R}.pt: {"parameters": {name: tensor} at the end and "initial" ones (as training
starts, after a resume's load), "buffers": {name: tensor}, "step", "world", "writes": [file name of
every checkpoint or state file this rank saved]}.
"""

import os
import sys

import torch

from fastposecnn import cli
from fastposecnn.training import hooks
from fastposecnn.training.trainer import Trainer

PROBE_DIR = sys.argv[1]
WRITES = []


def _recorded(save):
    def record(path, *args, **kwargs):
        WRITES.append(os.path.basename(path))
        return save(path, *args, **kwargs)
    return record


hooks.atomic_write_bytes = _recorded(hooks.atomic_write_bytes)   # the checkpoint and state files
_run = Trainer.run


def _parameters(model):
    return {k: v.detach().clone() for k, v in model.named_parameters()}


def _run_and_record(trainer):
    initial = _parameters(trainer.model)
    summary = _run(trainer)
    torch.save({"parameters": _parameters(trainer.model), "initial": initial,
                "buffers": {k: v.clone() for k, v in trainer.model.named_buffers()},
                "step": trainer.step, "world": trainer.world, "writes": WRITES},
               os.path.join(PROBE_DIR, f"rank{trainer.rank}.pt"))
    return summary


Trainer.run = _run_and_record

if __name__ == "__main__":
    sys.exit(cli.train_main(sys.argv[2:]))
