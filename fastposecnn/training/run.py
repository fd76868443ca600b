"""A training run in its folder: the output-folder policy, the resume check, the run files, and
`train(cfg)` that ties them to the Trainer and its hooks."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
from datetime import datetime, timezone
from typing import Any

import torch
import yaml

import nocs
from nocs.atomic import atomic_write_bytes, remove_stale_files
from nocs.output_folder import FolderLock, claim_output_folder, is_run_of, lock_run_folder
from nocs.config import check_same_settings
from nocs.errors import DataError
from fastposecnn.score_threshold import rule_line
from fastposecnn.training.hooks import standard_hooks
from fastposecnn.training.runtime import end_distributed
from fastposecnn.training.state import load_state
from fastposecnn.training.trainer import Trainer
from nocs.type_aliases import StrPath

STATE_FILE = os.path.join("checkpoints", "last_state.pt")
CHECKPOINT_FILES = (STATE_FILE, os.path.join("checkpoints", "last.pt"), os.path.join("checkpoints", "best.pt"))
COMMAND = "fpc-train"


def check_resumable(cfg: dict[str, Any]) -> None:
    """DataError unless output_dir holds a run whose model config equals cfg's."""
    path = os.path.join(cfg["output_dir"], STATE_FILE)
    if not os.path.isfile(path):
        raise DataError(path, "file not found: nothing to resume (train without --resume)")
    state = load_state(path)
    check_same_settings(path, {"model": state["config"]["model"]}, {"model": cfg["model"]},
                        "the run was made with another model config",
                        "resume with the run's config.yaml, or train into another output_dir")


def is_unstarted_run(out_dir: StrPath) -> bool:
    """True when out_dir holds an fpc-train run that saved no checkpoint (one killed before its
    first: run.json, config.yaml, the log, a half-written temporary): nothing to resume."""
    return (os.path.isdir(out_dir) and bool(os.listdir(out_dir))
            and is_run_of(out_dir, COMMAND)
            and not any(os.path.exists(os.path.join(out_dir, f)) for f in CHECKPOINT_FILES))


def prepare_output_dir(cfg: dict[str, Any], resume: bool = False, force: bool = False,
                       config_path: StrPath | None = None) -> FolderLock:
    """The folder policy of fpc-train -> the folder's lock (nocs.output_folder.FolderLock; hold it for
    the run). --resume continues the run there; otherwise the folder must be absent or empty, or
    force replaces an earlier fpc-train run as a whole (never a mix of two, never a run another
    process is training); a run that saved no checkpoint (is_unstarted_run) is replaced as with
    force, with one warning line. Every file the run reads (data, backbone weights, the --config
    file) counts as an input that the folder may not hold. Leftover temporary files of a killed
    run are removed."""
    out = cfg["output_dir"]
    unstarted = not resume and not force and is_unstarted_run(out)
    if resume:
        check_resumable(cfg)
        lock = lock_run_folder(out, COMMAND)
    else:
        inputs = [p for p in (cfg["data"]["train"], cfg["data"]["val"], cfg["backbone_weights"],
                              cfg["init_weights"], config_path) if p]
        try:
            lock = claim_output_folder(out, force or unstarted, inputs, COMMAND)
        except DataError as err:
            if "not empty" in err.problem:
                raise DataError(out, "holds an earlier run: use --resume to continue it, --force to "
                                     "replace it, or another output_dir") from None
            raise
        if unstarted:
            print(f"warning: {out}: an earlier fpc-train run that saved no checkpoint (killed before "
                  "its first); starting afresh in its place", file=sys.stderr)
    for folder in (out, os.path.join(out, "checkpoints")):
        remove_stale_files(folder)
    return lock


def write_run_files(cfg: dict[str, Any], out_dir: StrPath, resumed_step: int | None = None,
                    intrinsics: dict[str, Any] | None = None, device: torch.device | str | None = None,
                    config_path: StrPath | None = None) -> None:
    """Save the resolved config and run.json (seed, versions, command line, the --config file, the
    device used, optim.batch_size per rank and in total, `intrinsics`: the camera each data
    folder was read with, Trainer.cameras, and how the checkpoints' score threshold is chosen,
    fastposecnn.score_threshold.rule_line) beside the outputs."""
    atomic_write_bytes(os.path.join(out_dir, "config.yaml"),
                       yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True).encode())
    world, batch = int(os.environ.get("WORLD_SIZE", "1")), cfg["optim"]["batch_size"]
    run = {"seed": cfg["seed"], "version": nocs.__version__, "torch": torch.__version__,
           "python": sys.version.split()[0], "argv": sys.argv,
           "world_size": world, "config_file": config_path,
           "batch_size": {"per_rank": batch, "ranks": world, "total": batch * world},
           "min_score_rule": rule_line(bool(cfg["data"]["val"])),
           "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    if device is not None:
        run["device"] = str(device)
    if intrinsics is not None:
        run["intrinsics"] = intrinsics
    if resumed_step is not None:
        run["resumed_at_step"] = resumed_step
    name = "run.json" if resumed_step is None else f"run_resume_{resumed_step}.json"
    atomic_write_bytes(os.path.join(out_dir, name), json.dumps(run, indent=2).encode())


def remove_unstarted_run(out_dir: StrPath) -> None:
    """Empty the folder of a new run that failed before its first resumable state was saved
    (nothing --resume could continue), so a plain rerun starts afresh."""
    if os.path.exists(os.path.join(out_dir, STATE_FILE)):
        return
    for entry in os.scandir(out_dir):
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                os.remove(entry.path)


def train(cfg: dict[str, Any], resume: bool = False, force: bool = False,
          config_path: StrPath | None = None) -> dict[str, Any]:
    """Run (or resume) the training described by a resolved config; returns a summary dict.

    Everything that can be checked (config, data, model, output folder) is checked before the
    folder is touched. A new run that fails or is interrupted before its first checkpoint leaves
    an empty folder; one that fails later leaves a run that --resume continues."""
    trainer = Trainer(cfg)
    lock = None
    try:
        if trainer.main:
            lock = prepare_output_dir(trainer.cfg, resume, force, config_path)  # num_classes resolved
        trainer.hooks = standard_hooks(trainer, resume)
        if trainer.main:
            write_run_files(trainer.cfg, trainer.out_dir, trainer.step if resume else None, trainer.cameras,
                            trainer.device, config_path)
            print(f"fpc-train: {rule_line(trainer.val_set is not None)}", flush=True)
        summary = trainer.run()
    except BaseException:
        if lock is not None and not resume:
            remove_unstarted_run(trainer.out_dir)
        raise
    finally:
        if lock is not None:
            lock.release()
        end_distributed(trainer.world)
    if trainer.skipped and trainer.main:
        print(f"skipped {len(trainer.skipped)} bad view(s), first: "
              f"{next(iter(trainer.skipped))}: {next(iter(trainer.skipped.values()))}", file=sys.stderr)
    return summary
