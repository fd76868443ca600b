"""The two training stages of FastPoseCNN: "mask" (the encoder and the mask branch only, pose
decoders frozen and not run) and "all" (everything)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch import nn

from fastposecnn.training.state import ResumableSampler

MASK_STAGE_OUTPUTS = ("mask",)


def stage_steps(schedule: Mapping[str, Any], n_train: int, batch_size: int, world: int = 1) -> tuple[int, int]:
    """-> (stage1_steps, stage2_steps) from explicit steps or epochs x batches per epoch."""
    per_epoch = ResumableSampler.batches_per_epoch(n_train, batch_size, world)
    s1 = schedule["stage1_steps"] if schedule["stage1_steps"] is not None else round(schedule["stage1_epochs"] * per_epoch)
    s2 = schedule["stage2_steps"] if schedule["stage2_steps"] is not None else round(schedule["stage2_epochs"] * per_epoch)
    return int(s1), int(s2)


def trained_parts(model: nn.Module, stage: str) -> list[nn.Module]:
    """The modules whose parameters train in `stage`."""
    if stage == "mask":
        return [model.encoder, model.decoders["mask"], model.heads["mask"]]
    return [model]


def set_stage(model: nn.Module, stage: str) -> None:
    """requires_grad on exactly the parameters of trained_parts(model, stage)."""
    model.requires_grad_(False)
    for part in trained_parts(model, stage):
        part.requires_grad_(True)


def train_mode(model: nn.Module, stage: str) -> None:
    """model.train(), with the frozen pose branches of stage "mask" in eval mode (their
    batch-norm statistics and dropout stay untouched)."""
    model.train()
    if stage == "mask":
        for name in model.decoders:
            if name != "mask":
                model.decoders[name].eval()
                model.heads[name].eval()


def stage_forward(net: nn.Module, images: torch.Tensor, stage: str,
                  K: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """The forward pass of a stage: mask logits only in "mask", the stride form in "all".
    K (B, 3, 3): the images' intrinsics (canonical-depth models need them)."""
    if stage == "mask":
        return net(images, outputs=MASK_STAGE_OUTPUTS)
    return net(images, full_resolution=False, K=K)
