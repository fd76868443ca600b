"""Optimiser and learning-rate schedule of a training stage: RAdam with weight decay, and either
ReduceLROnPlateau on the validation loss or a linear warm-up followed by a cosine decay."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import torch


def cosine_factor(step: int, warmup_steps: int, total_steps: int, floor: float) -> float:
    """Learning-rate factor at `step` of a stage: linear warm-up to 1 over warmup_steps, then a
    cosine decay to `floor` at total_steps (and `floor` beyond)."""
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    span = max(total_steps - warmup_steps, 1)
    progress = min(1.0, (step - warmup_steps) / span)
    return floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * progress))


def make_optimizer(params: Iterable[Any], optim: Mapping[str, Any],
                   stage_total_steps: int) -> tuple[torch.optim.Optimizer, Any, bool]:
    """RAdam over `params` and the stage's scheduler, from the config's `optim` section.

    -> (optimizer, scheduler, per_step): per_step is True when the scheduler steps after every
    training step (cosine), False when it steps on validation losses (plateau).
    """
    optimizer = torch.optim.RAdam(params, lr=optim["lr"], weight_decay=optim["weight_decay"])
    if optim["lr_schedule"] == "cosine":
        floor = min(1.0, optim["min_lr"] / optim["lr"])
        warm, total = int(optim["warmup_steps"]), max(int(stage_total_steps), 1)
        scheduler = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda t: cosine_factor(t, warm, total, floor))
        return optimizer, scheduler, True
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
        optimizer, mode="min", factor=optim["plateau_factor"], patience=optim["plateau_patience"],
        min_lr=optim["min_lr"])
    return optimizer, scheduler, False
