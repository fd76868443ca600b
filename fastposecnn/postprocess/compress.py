"""Class compression: each foreground pixel keeps the channels of its argmax class, normalised.

The result is sparse: the dense class map plus, for the N foreground pixels in raster order,
their values as (N, n) tables; `dense_map` turns a table back into a (B, n, H, W) map.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch

from fastposecnn.model.outputs import OPTIONAL_NAMES, POSE_FIELDS, sample_pixels

EPS = 1e-8


def class_compression(outputs: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Raw outputs -> the argmax class of every pixel and, at the foreground pixels, its values.

    outputs: the model's dict (fastposecnn.model.outputs: "mask" (B, C, H, W) logits and the
    per-class pose fields, at H x W or in stride form; both give the same numbers).
    Returns dict: class_map (B, H, W) int64 0..K (0 = background); pixels (N,) int64 flat indices
    into B*H*W of the foreground pixels in raster order; and per foreground pixel:
    prob (N,) softmax probability of its class; quaternion (N, 4) unit (w, x, y, z);
    xy (N, 2) unit (du, dv); log_z (N, 1) log metres; sizes_m (N, 3) metres; and, where the
    outputs have a NOCS map, nocs (N, 3) in [0, 1].
    """
    logits = outputs["mask"]
    if logits.dtype in (torch.float16, torch.bfloat16):
        logits = logits.float()
    B, C, H, W = logits.shape
    top, class_map = logits.max(dim=1)
    pixels = torch.nonzero(class_map.reshape(-1) > 0).squeeze(1)
    b = pixels // (H * W)
    rem = pixels - b * (H * W)
    y = rem // W
    x = rem - y * W
    k = class_map.reshape(-1)[pixels]
    lg = logits.permute(0, 2, 3, 1).reshape(B * H * W, C).index_select(0, pixels)   # (N, C)
    out = {"class_map": class_map, "pixels": pixels,
           "prob": 1.0 / torch.exp(lg - top.reshape(-1)[pixels][:, None]).sum(dim=1)}
    fields = {name: outputs[name] if outputs[name].dtype not in (torch.float16, torch.bfloat16)
              else outputs[name].float()
              for name in POSE_FIELDS + tuple(n for n in OPTIONAL_NAMES if n in outputs)}
    fields["stride"] = outputs.get("stride")
    out.update(sample_pixels(fields, b, y, x, k, tuple(n for n in fields if n != "stride")))
    out["quaternion"] = out["quaternion"] / out["quaternion"].norm(dim=1, keepdim=True).clamp(min=EPS)
    out["xy"] = out["xy"] / out["xy"].norm(dim=1, keepdim=True).clamp(min=EPS)
    return out


def dense_map(compressed: dict[str, torch.Tensor], key: str) -> torch.Tensor:
    """A per-pixel table of class_compression's result -> (B, n, H, W) map, zero on background."""
    B, H, W = compressed["class_map"].shape
    vals = compressed[key]
    vals = vals[:, None] if vals.ndim == 1 else vals
    dense = torch.zeros(B * H * W, vals.shape[1], dtype=vals.dtype, device=vals.device)
    dense[compressed["pixels"]] = vals
    return dense.view(B, H, W, -1).permute(0, 3, 1, 2)
