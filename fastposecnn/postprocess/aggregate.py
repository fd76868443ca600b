"""Aggregation: per-instance means of the compressed maps (quaternion, log depth, size, score)."""

from __future__ import annotations

import torch

from fastposecnn.postprocess.instances import Instances

POWER_STEPS = 12


def average_quaternions(q: torch.Tensor, instance: torch.Tensor, count: int) -> torch.Tensor:
    """Sign-invariant mean rotation per group (Markley et al. 2007: the principal eigenvector of
    sum q q^T), found by power iteration (differentiable, same code on every device).

    q (P, 4) unit quaternions; instance (P,) 0..count-1 -> (count, 4) unit, w >= 0.
    """
    outer = (q[:, :, None] * q[:, None, :]).reshape(-1, 16)
    Mq = torch.zeros(count, 16, dtype=q.dtype, device=q.device).index_add(0, instance, outer)
    Mq = Mq.view(count, 4, 4)
    diag = torch.diagonal(Mq, dim1=1, dim2=2)
    v = torch.gather(Mq, 2, diag.argmax(dim=1)[:, None, None].expand(count, 4, 1))[..., 0]
    for _ in range(POWER_STEPS):
        v = torch.bmm(Mq, v[:, :, None])[..., 0]
        v = v / v.norm(dim=1, keepdim=True).clamp(min=1e-12)
    return torch.where(v[:, :1] < 0, -v, v)


def aggregate(compressed: dict[str, torch.Tensor], instances: Instances) -> dict[str, torch.Tensor]:
    """Per-instance values from class compression's maps.

    compressed: dict of class_compression (per-pixel tables at compressed["pixels"]);
    instances: Instances whose pixels are foreground pixels of `compressed` (from break_masks
    of its class map, or any instances, located through compressed["pixels"]).
    Returns dict of (M, .) tensors: quaternions (M, 4) (w, x, y, z) unit, w >= 0 (sign-invariant
    mean); log_z (M,) mean log depth (log metres); sizes_m (M, 3) mean metric size; scores (M,)
    mean class probability over the instance's pixels.
    """
    M = instances.count
    inst = instances.pixel_instance
    n = instances.areas.clamp(min=1)
    ref = compressed["log_z"]
    pixels = None if instances.pixel_rows is not None else compressed["pixels"]
    table = torch.cat([compressed["log_z"], compressed["sizes_m"],
                       compressed["prob"][:, None].to(ref.dtype), compressed["quaternion"]], dim=1)
    vals = instances.gather(table, pixels)
    means = torch.zeros(M, 5, dtype=ref.dtype, device=ref.device).index_add(0, inst, vals[:, :5])
    means = means / n[:, None].to(ref.dtype)
    quats = average_quaternions(vals[:, 5:], inst, M)
    return {"quaternions": quats, "log_z": means[:, 0], "sizes_m": means[:, 1:4],
            "scores": means[:, 4]}
