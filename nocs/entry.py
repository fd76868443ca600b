"""The console scripts (pyproject [project.scripts]): each installs the signal handling of
nocs.errors.run_console before it imports its command (torch, pandas, pyrender take 1-1.5 s to
load), so Ctrl-C is one line and exit 130 at any moment. The commands are imported by name, at
run time only: nocs itself depends on nothing above it."""

from __future__ import annotations

import importlib

from nocs.errors import TYPE_CHECKING, run_console

if TYPE_CHECKING:
    from typing import Any


def _command(module: str, name: str) -> Any:
    return run_console(lambda: getattr(importlib.import_module(module), name))


def datagen() -> Any:
    return _command("datagen.cli", "main")


def fpc_train() -> Any:
    return _command("fastposecnn.cli", "train_main")


def fpc_infer() -> Any:
    return _command("fastposecnn.cli", "infer_main")


def fpc_metrics() -> Any:
    return _command("metrics.cli", "main")
