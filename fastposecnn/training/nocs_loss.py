"""The NOCS map loss, symmetry-aware as NOCS trains it (Wang et al. 2019, sec. 4.3): per GT instance,
the mean smooth-L1 distance between the predicted and the true NOCS coordinates over its pixels,
minimised over the rotations about the object's y axis that the instance is invariant under
(a continuous symmetry: `steps` rotations 2 pi j / steps, as NOCS discretises it; n-fold: its n;
none: the identity). A rotation R_y(phi) of the object frame maps a coordinate n to
R_y(phi) (n - 0.5) + 0.5; the set of rotations is a group, so the side does not matter.
"""

import math
from typing import Any

import torch
import torch.nn.functional as F

from fastposecnn.model.outputs import sample_pixels

SMOOTH_L1_BETA = 0.1           # NOCS's soft-L1 threshold (NOCS units)


def symmetry_angles(symmetry_orders: torch.Tensor, steps: int = 12) -> tuple[torch.Tensor, torch.Tensor]:
    """(M,) orders (0 continuous, 1 none, n n-fold) -> angles (M, S) radians and a (M, S) bool
    mask of the rotations each instance is minimised over (column 0, angle 0, always)."""
    order = symmetry_orders.long()
    count = torch.where(order == 0, torch.full_like(order, steps), order.clamp(min=1))
    S = int(count.max()) if count.numel() else 1
    j = torch.arange(S, device=order.device)
    angles = 2 * math.pi * j[None, :].double() / count[:, None].double()
    return angles, j[None, :] < count[:, None]


def rotate_about_y(coords: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """(P, 3) NOCS coordinates in [0, 1], (P, S) angles -> (P, S, 3): R_y(angle) (n - 0.5) + 0.5."""
    c = coords[:, None, :] - 0.5
    cos, sin = torch.cos(angles).to(coords.dtype), torch.sin(angles).to(coords.dtype)
    x = cos * c[..., 0] + sin * c[..., 2]
    z = -sin * c[..., 0] + cos * c[..., 2]
    return torch.stack([x, c[..., 1].expand_as(x), z], -1) + 0.5


def symmetric_nocs_loss(pred: torch.Tensor, target: torch.Tensor, instance: torch.Tensor,
                        class_orders: torch.Tensor, steps: int = 12, beta: float = SMOOTH_L1_BETA) -> torch.Tensor:
    """Per-instance loss (M,): pred, target (P, 3) NOCS coordinates of the instances' pixels,
    instance (P,) 0..M-1, class_orders (M,) symmetry orders -> min over the instance's symmetry
    rotations of the mean over its pixels of smooth-L1 (mean over x, y, z); inf for an
    instance without pixels."""
    M = class_orders.numel()
    angles, valid = symmetry_angles(class_orders, steps)
    rotated = rotate_about_y(target, angles[instance])                      # (P, S, 3)
    per_pixel = F.smooth_l1_loss(pred[:, None, :].expand_as(rotated), rotated, reduction="none",
                                 beta=beta).mean(-1)                          # (P, S)
    sums = torch.zeros(M, per_pixel.shape[1], dtype=per_pixel.dtype,
                       device=per_pixel.device).index_add(0, instance, per_pixel)
    n = torch.bincount(instance, minlength=M).to(per_pixel.dtype)
    mean = sums / n.clamp(min=1)[:, None]
    mean = mean.masked_fill(~valid | (n[:, None] == 0), float("inf"))
    return mean.min(dim=1).values


def nocs_map_loss(outputs: dict[str, torch.Tensor], batch: dict[str, Any], steps: int = 12) -> torch.Tensor:
    """Mean symmetric NOCS loss over the GT instances of the batch with NOCS pixels.

    outputs: raw network dict with "nocs" (either form); batch: collated targets with "nocs"
    (B, 3, H, W) (fastposecnn.data.targets), "instance_map" and "instances" (class_ids,
    symmetry_orders). The prediction is read in the GT class's channel block at the GT pixels;
    pixels whose NOCS target is 0 (no coordinate) are left out. A scalar (0 without pixels)."""
    device = outputs["nocs"].device
    inst_map = batch["instance_map"]
    counts = [len(inst["class_ids"]) for inst in batch["instances"]]
    offsets = torch.tensor([0] + counts[:-1], device=device).cumsum(0)
    b, v, u = torch.nonzero(inst_map > 0, as_tuple=True)
    target = batch["nocs"][b, :, v, u].float()
    keep = target.abs().sum(1) > 0
    b, v, u, target = b[keep], v[keep], u[keep], target[keep]
    if b.numel() == 0:
        return outputs["nocs"].sum() * 0.0
    instance = offsets[b] + inst_map[b, v, u] - 1
    cls = torch.cat([inst["class_ids"] for inst in batch["instances"]]).to(device).long()
    orders = torch.cat([inst["symmetry_orders"] for inst in batch["instances"]]).to(device)
    pred = sample_pixels(outputs, b, v, u, cls[instance], ("nocs",))["nocs"].float()
    loss = symmetric_nocs_loss(pred, target, instance, orders, steps)
    return loss[torch.isfinite(loss)].mean()
