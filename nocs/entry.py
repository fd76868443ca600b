"""The console scripts (pyproject [project.scripts]): each installs the signal handling of
nocs.errors.run_console before it imports its command (torch, pandas, pyrender take 1-1.5 s to
load), so Ctrl-C is one line and exit 130 at any moment. The commands are imported by name, at
run time only: nocs itself depends on nothing above it."""

from __future__ import annotations

import gc
import importlib

from nocs.errors import TYPE_CHECKING, run_console

if TYPE_CHECKING:
    from typing import Any


def import_command(module: str, name: str) -> Any:
    """`module.name`, imported with the cyclic garbage collector paused; the objects the import
    made (torch's ~1,100 modules) are then frozen out of its scans (gc.freeze), for the process's
    life. Measured on 2 cores with torch 2.13: `import torch` 0.2-0.4 s faster, and Python's
    exit, which collects while it unloads modules, 0.2 s instead of 0.6."""
    gc.disable()
    try:
        return getattr(importlib.import_module(module), name)
    finally:
        gc.freeze()
        gc.enable()


def _command(module: str, name: str, collector_paused: bool = True) -> Any:
    if collector_paused:
        return run_console(lambda: import_command(module, name))
    return run_console(lambda: getattr(importlib.import_module(module), name))


def datagen() -> Any:
    # datagen keeps Python's collector as it is: its renders are byte-identical by contract, and
    # in the two CI runs with the collector paused and frozen here a datagen test failed once each
    # (a Ctrl-C lost, a repaired scene not byte-identical), neither reproduced in reruns
    return _command("datagen.cli", "main", collector_paused=False)


def fpc_train() -> Any:
    return _command("fastposecnn.cli", "train_main")


def fpc_infer() -> Any:
    return _command("fastposecnn.cli", "infer_main")


def fpc_export() -> Any:
    return _command("fastposecnn.export.cli", "export_main")


def fpc_metrics() -> Any:
    return _command("metrics.cli", "main")
