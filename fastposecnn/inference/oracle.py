"""The decoding ceiling: raw outputs built from the dense targets instead of the network.

`oracle_outputs(targets)` gives the network's raw-output format (fastposecnn.model.outputs) in
which every pixel says exactly what its label says: one-hot class logits, the instance's
quaternion, the unit vector to its projected centre, log t_z and metric size in the channel
block of its class. Fed through `fastposecnn.postprocess.decode`, what is lost is what decoding
loses (mask breaking merging touching same-class objects, pixels lost to resizing, voting noise).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch

from nocs import categories
from nocs.dataset_io import read_mask
from nocs.errors import DataError
from nocs.label_io import load_view_label
from nocs.resize import resize_nearest
from fastposecnn.data.targets import build_targets
from fastposecnn.model.outputs import POSE_FIELDS, channels, class_block
from nocs.type_aliases import ArrayLike

ORACLE_LOGIT = 20.0


def oracle_outputs(targets: dict[str, torch.Tensor], logit: float = ORACLE_LOGIT,
                   num_classes: int = categories.NUM_CLASSES_WITH_BG) -> dict[str, torch.Tensor]:
    """Dense targets, batched (B, ...) torch tensors with keys class_map (B, H, W) and the pose
    fields without class blocks (quaternion (B, 4, H, W), xy, log_z, sizes_m) -> raw outputs
    dict at full resolution, float32, zero outside each pixel's class block."""
    class_map = targets["class_map"].long()
    B, H, W = class_map.shape
    onehot = torch.nn.functional.one_hot(class_map, num_classes).permute(0, 3, 1, 2).float()
    out = {"mask": onehot * logit}
    for name in POSE_FIELDS:
        field = targets[name].float()
        value = torch.zeros(B, channels(name, num_classes), H, W)
        for k in range(1, num_classes):
            value[:, class_block(name, k)] = field * onehot[:, k:k + 1]
        out[name] = value
    return out


def oracle_targets_for_views(prefixes: Sequence[str], sizes_wh: Sequence[tuple[int, int]], Ks: Sequence[ArrayLike],
                             table: categories.CategoryTable = categories.NOCS) -> dict[str, torch.Tensor]:
    """Targets of views read from disk at the sizes the images are processed at.

    prefixes: view prefixes (`<dir>/<view>`); sizes_wh: (W, H) per view (the image size given to
    decode); Ks: (3, 3) intrinsics per view at that size; table: the dataset's category table
    -> batched dict for `oracle_outputs`.
    DataError (naming the file) when a mask or label is missing or bad.
    """
    fields: dict[str, list[torch.Tensor]] = {name: [] for name in ("class_map",) + POSE_FIELDS}
    for prefix, size, K in zip(prefixes, sizes_wh, Ks):
        mask = read_mask(prefix + "_mask.png")
        label = load_view_label(prefix, mask, table)
        t = build_targets(resize_nearest(mask, tuple(size)), label, np.asarray(K, np.float64))
        for key in fields:
            fields[key].append(torch.from_numpy(t[key]))
    return {k: torch.stack(v) for k, v in fields.items()}


def oracle_source(device: torch.device | str = "cpu", table: categories.CategoryTable = categories.NOCS
                  ) -> Callable[[dict[str, Any]], dict[str, torch.Tensor]]:
    """A raw-output source for fastposecnn.inference.infer.run_inference (`source(batch) ->
    outputs`) that ignores the images and returns the oracle outputs of the batch's views
    (batch["prefixes"], batch["sizes_wh"], batch["K"]); needs dataset input (view prefixes)."""
    dev = torch.device(device)

    def source(batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        prefixes = batch["prefixes"]
        missing = [p for p in zip(prefixes, batch["paths"]) if p[0] is None]
        if missing:
            raise DataError(missing[0][1], "the oracle needs dataset views (--dataset) with masks and labels")
        targets = oracle_targets_for_views(prefixes, batch["sizes_wh"], batch["K"], table)
        return {k: v.to(dev) for k, v in oracle_outputs(targets, num_classes=table.num_classes + 1).items()}

    return source
