"""Fixtures shared by the fastposecnn tests: the shipped checkpoint's ONNX export (fpc-export run
once per session, as a user runs it), a tiny render at the checkpoint's size and a tiny
untrained checkpoint."""

import os
import subprocess

import pytest

from tests.clitools import declared_entry_argv, run_cli

SHIPPED = os.path.join(os.path.dirname(__file__), "..", "..", "fastposecnn", "weights", "fastposecnn_cpu.pt")


def run_export(*argv):
    """`fpc-export ARGV` as pyproject.toml declares it -> CompletedProcess (text)."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.run(declared_entry_argv("fpc-export") + [str(a) for a in argv],
                          capture_output=True, text=True, env=env, timeout=900)


@pytest.fixture(scope="session")
def shipped_onnx(tmp_path_factory):
    """Path of the shipped checkpoint exported by `fpc-export` (about a minute on 2 cores)."""
    out = tmp_path_factory.mktemp("onnx") / "fastposecnn_cpu.onnx"
    proc = run_export(SHIPPED, "--out", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"-> {out}" in proc.stdout
    return str(out)


@pytest.fixture(scope="session")
def tiny_render(tmp_path_factory):
    """A `datagen render` of 2 scenes x 2 views at the shipped checkpoint's 160x120."""
    out = tmp_path_factory.mktemp("render") / "views"
    proc = run_cli("datagen", "render", "--scenes", 2, "--views-per-scene", 2, "--size", "160x120",
                   "--seed", 5, "--out", out, "--workers", 1)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return str(out)


@pytest.fixture(scope="session")
def ckpt(tmp_path_factory):
    """A tiny untrained FastPoseCNN checkpoint (seed 0): fpc-infer runs it in a second."""
    import torch
    from fastposecnn.checkpoint import save_checkpoint
    from fastposecnn.model import FastPoseCNN
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "tiny.pt"
    save_checkpoint(path, FastPoseCNN(pyramid_channels=8, segmentation_channels=8))
    return str(path)
