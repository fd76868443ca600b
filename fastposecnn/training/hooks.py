"""Callbacks of the training loop (as detectron2's HookBase): progress, logging, validation and
checkpoints. Each hook sees the Trainer before training, after every step and at the end."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import torch.distributed as dist
from tqdm import tqdm

from nocs.atomic import atomic_write_bytes
from fastposecnn.checkpoint import checkpoint_bytes
from fastposecnn.score_threshold import from_validation, with_min_score
from fastposecnn.training.log import TrainLog
from fastposecnn.training.state import load_state, state_bytes

if TYPE_CHECKING:
    from fastposecnn.training.trainer import Trainer


class Hook:
    """Base: override what you need."""

    def before_train(self, trainer: Trainer) -> None:
        pass

    def after_step(self, trainer: Trainer, terms: dict[str, float], n_images: int) -> None:
        pass

    def after_train(self, trainer: Trainer) -> None:
        pass


class ProgressHook(Hook):
    """A tqdm bar over the steps, with the stage, loss and images/s (rank 0 only)."""

    def before_train(self, trainer: Trainer) -> None:
        self.bar = tqdm(total=trainer.total, initial=trainer.step, disable=not trainer.main,
                        desc="fpc-train", dynamic_ncols=True)
        self.images, self.t0 = 0, time.perf_counter()

    def after_step(self, trainer: Trainer, terms: dict[str, float], n_images: int) -> None:
        self.images += n_images
        speed = self.images / max(time.perf_counter() - self.t0, 1e-9)
        self.bar.update(1)
        self.bar.set_postfix(stage=trainer.stage, loss=f"{terms['loss']:.3f}", img_s=f"{speed:.2f}")

    def after_train(self, trainer: Trainer) -> None:
        self.bar.close()


class LogHook(Hook):
    """Mean loss terms every schedule.log_every_steps (and at each stage's end) -> log.csv rows;
    the log (CSV and curves.png) is written whenever a checkpoint is and at the end."""

    acc: dict[str, float]

    def __init__(self, log: TrainLog) -> None:
        self.log = log

    def before_train(self, trainer: Trainer) -> None:
        self.acc, self.n, self.images, self.t0 = {}, 0, 0, time.perf_counter()

    def after_step(self, trainer: Trainer, terms: dict[str, float], n_images: int) -> None:
        for k, v in terms.items():
            self.acc[k] = self.acc.get(k, 0.0) + v
        self.n += 1
        self.images += n_images
        if trainer.step % trainer.cfg["schedule"]["log_every_steps"] and not trainer.at_stage_end():
            return
        speed = self.images / max(time.perf_counter() - self.t0, 1e-9)
        row = {"kind": "train", "step": trainer.step, "epoch": trainer.epoch, "stage": trainer.stage,
               "lr": trainer.optimizer.param_groups[0]["lr"], "images_per_s": speed,
               **{k: v / self.n for k, v in self.acc.items()}}
        trainer.last_train_loss = row["loss"]
        if trainer.main:
            self.log.append(row)
        self.before_train(trainer)

    def after_train(self, trainer: Trainer) -> None:
        if trainer.main:
            self.log.write()


class ValidationHook(Hook):
    """Every schedule.val_every_steps and at each stage's end: validation losses and headline
    metrics on the held-out set (rank 0), the plateau scheduler's step, and the best score.
    Sets trainer.is_best and, in the pose stage, trainer.min_score (fastposecnn.score_threshold)
    for the checkpoint hook."""

    def __init__(self, log: TrainLog, validate_fn: Callable[[Trainer], dict[str, Any]]) -> None:
        self.log, self.validate_fn = log, validate_fn
        self.said_none = False       # "no validation set" is said once

    def after_step(self, trainer: Trainer, terms: dict[str, float], n_images: int) -> None:
        trainer.is_best = False
        if trainer.step % trainer.cfg["schedule"]["val_every_steps"] and not trainer.at_stage_end():
            return
        row: dict[str, Any] = {"kind": "val", "step": trainer.step, "epoch": trainer.epoch, "stage": trainer.stage}
        if trainer.val_set is not None and trainer.main:
            with torch.random.fork_rng(devices=[trainer.device] if trainer.device.type == "cuda" else []):
                row.update(self.validate_fn(trainer))
        else:
            row["train_loss"] = getattr(trainer, "last_train_loss", float("nan"))
        if trainer.world > 1:  # every rank steps its scheduler on rank 0's numbers
            box = [row]
            dist.broadcast_object_list(box, src=0)
            row = box[0]
        metric = row.get("loss", row.get("train_loss"))
        if not trainer.per_step_schedule and metric is not None and math.isfinite(metric):
            trainer.scheduler.step(metric)
        val = trainer.cfg["val"]
        if trainer.stage == "all" and trainer.val_set is not None:
            trainer.min_score = from_validation(row, trainer.step, trainer.cfg["data"]["val"])
            key = val["best_metric"]
            score = float(np.mean([row[k] for k in val["metrics"]])) if key == "mean" else row[key]
            if math.isfinite(score) and score > trainer.best:
                trainer.best, trainer.is_best = score, True
        if trainer.main:
            self.log.append(row)
            if trainer.val_set is not None:
                headline = " ".join(f"{k} {row[k]:.1f}" for k in val["metrics"] if k in row)
                if row.get("min_score") is not None:
                    headline += f" min_score {row['min_score']:.3f} (F1 {row['min_score_f1']:.3f})"
                tqdm.write(f"step {trainer.step} [{trainer.stage}] val: loss {row['loss']:.4f} {headline}")
            elif not self.said_none:
                tqdm.write(f"step {trainer.step} [{trainer.stage}] no validation set (data.val is "
                           "null): no validation metrics and no best.pt")
                self.said_none = True


class CheckpointHook(Hook):
    """checkpoints/last_state.pt and last.pt every schedule.ckpt_every_steps, at each stage's end,
    at a new best (then best.pt too) and when stopping; never a model with non-finite values.

    A step's files are written once the next step has passed the divergence rule (its loss and
    gradient judge these weights: training.divergence), at the end of the run, or when it ends
    otherwise (an error, Ctrl-C); a diverged run drops them, so the files kept are the last good
    ones."""

    def __init__(self, log: TrainLog) -> None:
        self.log = log
        self.pending: list[tuple[str, bytes]] = []  # [(path, bytes)] of the last checkpointed step, unwritten

    def write_pending(self) -> None:
        for path, data in self.pending:
            atomic_write_bytes(path, data)
        self.pending = []

    def after_step(self, trainer: Trainer, terms: dict[str, float], n_images: int) -> None:
        self.write_pending()         # this step passed: the weights before it were good
        best = getattr(trainer, "is_best", False)
        if trainer.step % trainer.cfg["schedule"]["ckpt_every_steps"] and not (
                trainer.at_stage_end() or best or trainer.stop):
            return
        trainer.check_finite_model()
        if not trainer.main:
            return
        self.log.write()
        extra = with_min_score({"step": trainer.step, "train_config": trainer.cfg, "intrinsics": trainer.cameras,
                                "backbone_start": trainer.model.backbone_start, "init_from": trainer.init_from,
                                "training_data": trainer.training_data}, trainer.min_score)
        names = ["last.pt"] + (["best.pt"] if best else [])
        self.pending = [(os.path.join(trainer.ckpt_dir, "last_state.pt"), state_bytes(trainer.state_dict()))] + [
            (path, checkpoint_bytes(path, trainer.model, extra, table=trainer.table))
            for path in (os.path.join(trainer.ckpt_dir, name) for name in names)]
        if trainer.stop:
            self.write_pending()

    def after_train(self, trainer: Trainer) -> None:
        if trainer.diverged:
            self.pending = []
        self.write_pending()


def standard_hooks(trainer: Trainer, resume: bool = False) -> list[Hook]:
    """Progress, logging, validation and checkpoint hooks of a run in trainer.out_dir; with
    resume, the log and the state are read back from there first."""
    from fastposecnn.training.validate import validate

    if resume:
        trainer.load_state_dict(load_state(os.path.join(trainer.ckpt_dir, "last_state.pt")))
        log = TrainLog.load(trainer.out_dir, trainer.step, trainer.cfg["val"]["metrics"])
    else:
        log = TrainLog(trainer.out_dir, metrics=trainer.cfg["val"]["metrics"])
    return [ProgressHook(), LogHook(log), ValidationHook(log, validate), CheckpointHook(log)]
