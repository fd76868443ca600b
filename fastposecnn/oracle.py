"""The decoding ceiling: raw outputs built from the dense targets instead of the network.

`oracle_outputs(targets)` gives the network's raw-output format (contract.md) in which every
pixel says exactly what its label says: one-hot class logits, the instance's quaternion, the
unit vector to its projected centre, log t_z and metric size in the channels of its class.
Fed through `fastposecnn.postprocess.decode`, what is lost is what decoding loses (mask breaking
merging touching same-class objects, pixels lost to resizing, voting noise).
"""

import numpy as np
import torch

from nocs import categories
from nocs.dataset_io import read_mask
from nocs.errors import DataError
from fastposecnn.data.dataset import load_view_label, resize_view
from fastposecnn.data.targets import build_targets

ORACLE_LOGIT = 20.0


def oracle_outputs(targets, logit=ORACLE_LOGIT):
    """Dense targets, batched (B, ...) torch tensors with keys class_map (B, H, W),
    quaternion (B, 4, H, W), xy (B, 2, H, W), z (B, 1, H, W), scales (B, 3, H, W)
    -> raw outputs dict: mask (B, C, H, W), quaternion (B, 4K, ...), xy (B, 2K, ...),
    z (B, K, ...), scales (B, 3K, ...), float32, zero outside each pixel's class block."""
    class_map = targets["class_map"].long()
    B, H, W = class_map.shape
    C = categories.NUM_CLASSES_WITH_BG
    K = C - 1
    onehot = torch.nn.functional.one_hot(class_map, C).permute(0, 3, 1, 2).float()  # (B, C, H, W)
    out = {"mask": onehot * logit}
    obj = onehot[:, 1:, None]  # (B, K, 1, H, W)
    for key, n in (("quaternion", 4), ("xy", 2), ("z", 1), ("scales", 3)):
        field = targets[key].float()[:, None]  # (B, 1, n, H, W)
        out[key] = (obj * field).reshape(B, K * n, H, W)
    return out


def oracle_targets_for_views(prefixes, sizes_wh, Ks):
    """Targets of views read from disk at the sizes the images are processed at.

    prefixes: view prefixes (`<dir>/<view>`); sizes_wh: (W, H) per view (the image size given to
    decode); Ks: (3, 3) intrinsics per view at that size -> batched dict for `oracle_outputs`.
    DataError (naming the file) when a mask or label is missing or bad.
    """
    fields = {"class_map": [], "quaternion": [], "xy": [], "z": [], "scales": []}
    for prefix, size, K in zip(prefixes, sizes_wh, Ks):
        mask = read_mask(prefix + "_mask.png")
        label = load_view_label(prefix, mask)
        _, mask = resize_view(np.zeros(mask.shape + (3,), np.uint8), mask, tuple(size))
        t = build_targets(mask, label, np.asarray(K, np.float64))
        for key in fields:
            fields[key].append(torch.from_numpy(t[key]))
    return {k: torch.stack(v) for k, v in fields.items()}


def oracle_source(device="cpu"):
    """A raw-output source for fastposecnn.infer.run_inference (`source(batch) -> outputs`) that
    ignores the images and returns the oracle outputs of the batch's views (batch["prefixes"],
    batch["sizes_wh"], batch["K"]); needs dataset input (every item has a view prefix)."""
    dev = torch.device(device)

    def source(batch):
        prefixes = batch["prefixes"]
        missing = [p for p in zip(prefixes, batch["paths"]) if p[0] is None]
        if missing:
            raise DataError(missing[0][1], "the oracle needs dataset views (--dataset) with masks and labels")
        targets = oracle_targets_for_views(prefixes, batch["sizes_wh"], batch["K"])
        return {k: v.to(dev) for k, v in oracle_outputs(targets).items()}

    return source
