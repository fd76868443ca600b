"""Batching of NocsViews samples with a variable number of instances per image."""

from __future__ import annotations

from typing import Any

import torch

DENSE_KEYS = ("image", "K", "class_map", "instance_map", "quaternion", "xy", "log_z", "sizes_m")
OPTIONAL_KEYS = ("nocs",)       # stacked where the samples have them (a NOCS head's target)


def collate(samples: list[dict[str, Any]]) -> dict[str, Any]:
    """list of samples -> batch dict.

    Dense keys are stacked to (B, ...) ("image": (B, H, W, 3) uint8, see
    fastposecnn.preprocess.network_input); "instances" stays a list of B dicts of (N_b, ...)
    tensors; "views" lists the B view prefixes; "bad" lists (path, problem) of the samples that
    could not be read (left out of the batch, so B may be 0).
    """
    good = [s for s in samples if "bad" not in s]
    batch: dict[str, Any] = {"bad": [s["bad"] for s in samples if "bad" in s],
             "views": [s["view"] for s in good],
             "instances": [s["instances"] for s in good]}
    for key in DENSE_KEYS:
        batch[key] = torch.stack([s[key] for s in good]) if good else None
    for key in OPTIONAL_KEYS:
        if good and key in good[0]:
            batch[key] = torch.stack([s[key] for s in good])
    return batch


def batch_to(batch: dict[str, Any], device: torch.device | str) -> dict[str, Any]:
    """Copy the tensors of a batch to `device` (non_blocking); lists of dicts included."""
    out = dict(batch)
    for key in DENSE_KEYS + tuple(k for k in OPTIONAL_KEYS if k in out):
        if out[key] is not None:
            out[key] = out[key].to(device, non_blocking=True)
    out["instances"] = [{k: v.to(device, non_blocking=True) for k, v in inst.items()}
                        for inst in batch["instances"]]
    return out
