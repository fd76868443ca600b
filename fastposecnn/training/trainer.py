"""FastPoseCNN training: the state of a run and its step; logging, validation and checkpoints are
hooks (fastposecnn.training.hooks).

Outputs in cfg["output_dir"]: config.yaml (resolved), run.json (seed, versions), log.csv,
curves.png, checkpoints/{last,best}.pt (fastposecnn.checkpoint format, loadable by fpc-infer;
extra.min_score: the default score threshold, fastposecnn.score_threshold)
and checkpoints/last_state.pt (model, optimiser, scheduler, RNG, step: what --resume reads).
"""

from __future__ import annotations

import copy
import math
import os
import sys
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np
import torch

from nocs.dataset_kind import dataset_parts
from nocs.errors import DataError
from fastposecnn.checkpoint import init_from_checkpoint, non_finite_parameters
from fastposecnn.config import check_train_memory, loss_kwargs, model_kwargs
from fastposecnn.data.collate import batch_to, collate
from fastposecnn.data.dataset import NocsViews
from fastposecnn.model import build_model
from fastposecnn.preprocess import network_input
from fastposecnn.score_threshold import safe_default
from fastposecnn.training import stages
from fastposecnn.training.divergence import DivergenceCheck, TrainingDiverged
from fastposecnn.training.losses import FastPoseLoss
from fastposecnn.training.optim import make_optimizer
from fastposecnn.training.runtime import autocast, distributed_context, select_device
from fastposecnn.training.state import ResumableSampler, rng_state, set_rng_state


def datasets(cfg: dict[str, Any]) -> tuple[NocsViews, NocsViews | None]:
    """(training NocsViews with crop and augmentation, validation NocsViews or None)."""
    data = cfg["data"]
    size = tuple(data["size"]) if data["size"] else None
    train = NocsViews(data["train"], size, data["intrinsics"], data["augment"], cfg["seed"],
                      data["skip_bad"], data["crop"], data["max_train_views"], data["zoom"],
                      nocs=cfg["model"]["nocs_head"])
    if not train.has_instances():
        raise DataError(data["train"], f"no object instance in the labels of its {len(train)} view(s): "
                                       "nothing to learn masks and poses of (views without objects "
                                       "train as negatives beside views with some)")
    val = None
    if data["val"]:
        val = NocsViews(data["val"], size, data["intrinsics"], None, cfg["seed"], data["skip_bad"],
                        None, data["max_val_views"], nocs=cfg["model"]["nocs_head"])
        if val.table != train.table:
            raise DataError(data["val"], f"validation set of other categories ({', '.join(val.table.names)}) "
                                         f"than the training set's ({', '.join(train.table.names)}): "
                                         "render both with the same --categories table")
    return train, val


def camera_record(train: NocsViews, val: NocsViews | None, announce: bool = True) -> dict[str, Any]:
    """{"train": [...], "val": [...] or None}: per render folder, the intrinsics its views are read
    with and where they came from (fastposecnn.data.view_cameras; run.json and the checkpoints
    record it). announce: state them on stdout, one line per folder, and each override of a
    camera a folder states as one `warning:` line on stderr."""
    record = {}
    for role, views in (("train", train), ("val", val)):
        record[role] = None if views is None else [c.record() for c in views.cameras]
        for camera in (views.cameras if views is not None and announce else ()):
            print(camera.line(role), flush=True)
            if camera.overridden:
                print(camera.warning(role), file=sys.stderr, flush=True)
    return record


def lay_out_for_ddp(model: torch.nn.Module) -> torch.nn.Module:
    """Parameters in channels_last, the layout of network_input's (B, 3, H, W) view of (B, H, W,
    3) images: convolutions keep it, so each gradient has its parameter's strides, as DDP's bucket
    views need ('Grad strides do not match bucket view strides' otherwise). Only under DDP: one
    process keeps the layout its recorded training figures were made with."""
    return model.to(memory_format=torch.channels_last)


class Trainer:
    """One training run (see `train`): model, data, optimiser, counters; `run()` trains."""

    is_best: bool                # set by the hooks: training.hooks
    last_train_loss: float

    def __init__(self, cfg: dict[str, Any], hooks: Iterable[Any] = ()) -> None:
        self.cfg = copy.deepcopy(cfg)
        self.rank, self.world, local = distributed_context()
        self.main = self.rank == 0
        self.device = select_device(cfg["device"], local, self.world, announce=self.main)
        self.out_dir = cfg["output_dir"]
        self.ckpt_dir = os.path.join(self.out_dir, "checkpoints")
        if cfg["threads"]:
            torch.set_num_threads(int(cfg["threads"]))
        if self.device.type == "cpu" and cfg["deterministic"]:
            torch.use_deterministic_algorithms(True, warn_only=True)
        torch.manual_seed(cfg["seed"])
        np.random.seed(cfg["seed"] % 2**32)
        self.train_set, self.val_set = datasets(cfg)
        self.cameras = camera_record(self.train_set, self.val_set, self.main)
        self.table = self.train_set.table        # class count and names: the training set's
        self.cfg["model"]["num_classes"] = self.table.num_classes + 1
        check_train_memory(cfg, (self.train_set.intrinsics.width, self.train_set.intrinsics.height))
        self.skipped = dict(self.train_set.skipped + (self.val_set.skipped if self.val_set else []))
        self.model = build_model(model_kwargs(self.cfg), cfg["backbone_weights"])
        self.init_from = None
        if cfg["init_weights"]:
            self.init_from = init_from_checkpoint(self.model, cfg["init_weights"])
            self.model.backbone_start = self.init_from["backbone_start"]
        # [{path, kind}] the checkpoints record: data.train's parts, and what init_weights saw
        self.training_data = dataset_parts(cfg["data"]["train"]) + [
            {**part, "via": "init_weights"} for part in (self.init_from or {}).get("training_data") or []]
        self.model.to(self.device)
        if self.world > 1:
            lay_out_for_ddp(self.model)
        self.loss = FastPoseLoss(**loss_kwargs(cfg))
        self.s1, self.s2 = stages.stage_steps(cfg["schedule"], len(self.train_set),
                                              cfg["optim"]["batch_size"], self.world)
        self.total = self.s1 + self.s2
        self.step, self.epoch, self.batch_in_epoch = 0, 0, 0
        self.best = -math.inf
        # the checkpoints' extra.min_score until a validation of the pose stage chooses one
        self.min_score = safe_default("no validation of the pose stage yet" if self.val_set is not None
                                      else "no validation set: data.val is null")
        self.divergence = DivergenceCheck(cfg["divergence"])
        self.diverged = False
        self.enter_stage("mask" if self.s1 > 0 else "all")
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.device.type == "cuda" and cfg["amp"] == "fp16")
        self.hooks = list(hooks)
        self.stop = False

    # -- stages and state

    def enter_stage(self, stage: str) -> None:
        """Freeze/unfreeze for `stage`, new optimiser and scheduler over its trainable parameters."""
        self.stage = stage
        self.divergence.new_stage()
        stages.set_stage(self.model, stage)
        params = [p for p in self.model.parameters() if p.requires_grad]
        steps = self.s1 if stage == "mask" else self.s2
        self.optimizer, self.scheduler, self.per_step_schedule = make_optimizer(params, self.cfg["optim"], steps)
        self.net = self.model
        if self.world > 1:
            dev = [self.device.index] if self.device.type == "cuda" else None
            self.net = torch.nn.parallel.DistributedDataParallel(self.model, device_ids=dev)

    def state_dict(self) -> dict[str, Any]:
        return {"step": self.step, "epoch": self.epoch, "batch_in_epoch": self.batch_in_epoch,
                "stage": self.stage, "best": self.best, "model": self.model.state_dict(),
                "optimizer": self.optimizer.state_dict(), "scheduler": self.scheduler.state_dict(),
                "scaler": self.scaler.state_dict(), "rng": rng_state(), "config": self.cfg,
                "skipped": self.skipped, "divergence": self.divergence.state(), "min_score": self.min_score}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from a state of `state_dict` (the same model config: see check_resumable)."""
        self.model.load_state_dict(state["model"])
        if state["stage"] != self.stage:
            self.enter_stage(state["stage"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        self.scaler.load_state_dict(state["scaler"])
        self.step, self.epoch, self.batch_in_epoch = state["step"], state["epoch"], state["batch_in_epoch"]
        self.best = state["best"]
        self.skipped.update(state.get("skipped", {}))
        if "divergence" in state:    # (a state saved before the rule judged losses: none)
            self.divergence.load(state["divergence"])
        if "min_score" in state:     # (a state saved before runs chose a threshold: the default)
            self.min_score = dict(state["min_score"])
        set_rng_state(state["rng"])

    # -- one step

    def train_step(self, batch: dict[str, Any]) -> dict[str, float]:
        """Forward, loss, backward, clipped optimiser step -> logged terms (+ "grad_norm").
        Raises TrainingDiverged (before the step is applied) when the step breaks the divergence
        rule (training.divergence)."""
        stages.train_mode(self.model, self.stage)
        images = network_input(batch["image"], self.device)
        with autocast(self.device, self.cfg["amp"]):
            outputs = stages.stage_forward(self.net, images, self.stage, batch["K"].to(self.device))
        loss, terms = self.loss(outputs, batch, self.stage)
        self.divergence.check_loss(self.step + 1, terms)
        self.optimizer.zero_grad(set_to_none=True)
        self.scaler.scale(loss).backward()
        self.scaler.unscale_(self.optimizer)
        params = [p for p in self.model.parameters() if p.requires_grad]
        norm = float(torch.nn.utils.clip_grad_norm_(params, self.cfg["optim"]["grad_clip_norm"]))
        if math.isfinite(norm) or not self.scaler.is_enabled():   # fp16: the scaler skips inf steps
            self.divergence.check_grad_norm(self.step + 1, norm, terms["loss"])
        self.divergence.passed(terms["loss"])
        terms["grad_norm"] = norm
        self.scaler.step(self.optimizer)
        self.scaler.update()
        if self.per_step_schedule:
            self.scheduler.step()
        return terms

    def check_finite_model(self) -> None:
        """TrainingDiverged when a parameter or buffer is non-finite (never saved)."""
        bad = non_finite_parameters(self.model)
        if bad:
            raise TrainingDiverged(f"step {self.step}: non-finite values in {bad[0]}")

    def check_bad(self, batch: dict[str, Any]) -> None:
        """Raise on the batch's unreadable views, or count them with data.skip_bad."""
        for path, problem in batch["bad"]:
            if not self.cfg["data"]["skip_bad"]:
                raise DataError(path, problem + " (use --skip-bad to leave such views out)")
            self.skipped[path] = problem

    # -- the loop

    def loader(self) -> torch.utils.data.DataLoader:
        self.train_set.set_epoch(self.epoch)
        sampler = ResumableSampler(len(self.train_set), self.cfg["seed"], self.epoch,
                                   self.cfg["optim"]["batch_size"], self.batch_in_epoch,
                                   self.rank, self.world)
        workers = int(self.cfg["data"]["workers"])
        return torch.utils.data.DataLoader(
            self.train_set, batch_size=self.cfg["optim"]["batch_size"], sampler=sampler,
            num_workers=workers, collate_fn=collate, pin_memory=self.device.type == "cuda",
            generator=torch.Generator().manual_seed(self.cfg["seed"]),
            persistent_workers=False, prefetch_factor=4 if workers else None)

    def batches(self) -> Iterator[dict[str, Any]]:
        """Training batches from the current position on, epoch after epoch (bad views raised
        or counted, empty batches skipped); DataError when a whole epoch has no readable view."""
        while True:
            loaded, produced = 0, False
            for batch in self.loader():
                loaded += 1
                self.batch_in_epoch += 1
                self.check_bad(batch)
                if batch["image"] is not None:
                    produced = True
                    yield batch
            if loaded and not produced and loaded == self.batch_in_epoch:
                raise DataError(self.train_set.root, "a whole epoch without one readable view")
            self.epoch += 1
            self.batch_in_epoch = 0

    def at_stage_end(self) -> bool:
        return self.step in (self.s1, self.total)

    def run(self) -> dict[str, Any]:
        """Train to the end of the schedule (or schedule.stop_at_step); returns a summary dict."""
        for hook in self.hooks:
            hook.before_train(self)
        try:
            if self.step < self.total:
                for batch in self.batches():
                    if self.step == self.s1 and self.stage == "mask":
                        self.enter_stage("all")
                    terms = self.train_step(batch_to(batch, self.device))
                    self.step += 1
                    stop_at = self.cfg["schedule"]["stop_at_step"]
                    self.stop = self.step >= self.total or (stop_at is not None and self.step >= stop_at)
                    for hook in self.hooks:
                        hook.after_step(self, terms, len(batch["views"]) * self.world)
                    if self.stop:
                        break
        except TrainingDiverged:
            self.diverged = True      # the checkpoint hook drops what it has not written yet
            raise
        finally:
            for hook in self.hooks:
                hook.after_train(self)
        return {"steps": self.step, "output_dir": self.out_dir, "skipped": len(self.skipped),
                "best": self.best}
