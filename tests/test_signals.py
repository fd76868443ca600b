"""Ctrl-C at any moment: one line ('interrupted'), exit 130, no traceback, for every command, also
in the first second while its modules load (the console scripts install the handling first:
nocs/entry.py). The commands are run as pyproject.toml declares them (clitools.declared_entry_argv)."""

import pickle

import numpy as np
import pytest

from clitools import assert_interrupted, declared_entry_argv, signal_at
from fastposecnn.testing.toy_views import write_toy_dataset
from metrics.testing import random_results as fixtures


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("signals")
    write_toy_dataset(root / "data", 4, np.random.default_rng(1), size=(64, 48))
    (root / "results").mkdir()
    for r in fixtures.random_results(np.random.default_rng(3), 200):
        with open(root / "results" / f"results_{r['image_id']:04d}.pkl", "wb") as f:
            pickle.dump(r, f)
    return root


def _commands(root, out):
    """Each command with enough work to still be running after a second."""
    return {
        "datagen": ["render", "--scenes", "50", "--size", "64x48", "--out", out],
        "fpc-train": ["data.size=[64,48]", "data.workers=0", "schedule.stage1_steps=0",
                      "schedule.stage2_steps=1000", f"data.train={root / 'data'}", f"output_dir={out}"],
        "fpc-infer": ["--dataset", root / "data", "--out", out],
        "fpc-metrics": ["eval", root / "results", "--out", out],
    }


@pytest.mark.parametrize("seconds", [0.3, 1.0])
@pytest.mark.parametrize("command", ["datagen", "fpc-train", "fpc-infer", "fpc-metrics"])
def test_ctrl_c_while_the_command_loads_is_one_line_and_exit_130(inputs, tmp_path, command, seconds):
    out = tmp_path / "out"
    proc = signal_at(declared_entry_argv(command) + _commands(inputs, out)[command], seconds)
    assert_interrupted(proc)
