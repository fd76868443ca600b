"""The SymQuaternion loss: log(1 - <q_gt, q>^2 + eps) - log(eps), minimised over the rotations
about the object's y axis that the instance is invariant under (right-multiplied: R_gt R_y(phi),
since a symmetry about the object's own axis acts on the object side of R_obj2cam)."""

from __future__ import annotations

import math

import torch

SYM_STEPS = 360


def quaternion_multiply(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Hamilton product (..., 4) x (..., 4) -> (..., 4), (w, x, y, z); R(q1 q2) = R(q1) R(q2)."""
    w1, x1, y1, z1 = q1.unbind(-1)
    w2, x2, y2, z2 = q2.unbind(-1)
    return torch.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], dim=-1)


def quaternion_from_rotation(R: torch.Tensor) -> torch.Tensor:
    """(M, 3, 3) rotations -> (M, 4) unit quaternions (w, x, y, z) (sign arbitrary, torch)."""
    m = R
    k = torch.stack([
        torch.stack([m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2], m[:, 2, 1] - m[:, 1, 2],
                     m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]], -1),
        torch.stack([m[:, 2, 1] - m[:, 1, 2], m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2],
                     m[:, 1, 0] + m[:, 0, 1], m[:, 0, 2] + m[:, 2, 0]], -1),
        torch.stack([m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] + m[:, 0, 1],
                     m[:, 1, 1] - m[:, 0, 0] - m[:, 2, 2], m[:, 2, 1] + m[:, 1, 2]], -1),
        torch.stack([m[:, 1, 0] - m[:, 0, 1], m[:, 0, 2] + m[:, 2, 0],
                     m[:, 2, 1] + m[:, 1, 2], m[:, 2, 2] - m[:, 0, 0] - m[:, 1, 1]], -1)], -2)
    return torch.linalg.eigh(k.double() / 3.0)[1][..., -1].to(R.dtype)


def symmetry_rotations(symmetry_orders: torch.Tensor, steps: int = SYM_STEPS) -> tuple[torch.Tensor, torch.Tensor]:
    """(M,) orders (0 continuous, n n-fold) -> (steps, 4) quaternions of R_y(2 pi j / steps) and
    a (M, steps) bool mask of the angles each instance is invariant under (j = 0 always)."""
    phi = torch.arange(steps, dtype=torch.float64, device=symmetry_orders.device) * (2 * math.pi / steps)
    zero = torch.zeros_like(phi)
    q_y = torch.stack([torch.cos(phi / 2), zero, torch.sin(phi / 2), zero], dim=-1)
    j = torch.arange(steps, device=symmetry_orders.device)
    order = symmetry_orders.long().clamp(min=0)
    period = torch.where(order == 0, torch.ones_like(order), steps // order.clamp(min=1))
    valid = (j[None, :] % period[:, None]) == 0
    return q_y, valid


def sym_quaternion_loss(q_pred: torch.Tensor, R_gt: torch.Tensor, symmetry_orders: torch.Tensor, eps: float = 0.1,
                        steps: int = SYM_STEPS) -> torch.Tensor:
    """SymQuaternion loss per instance (M,): min over symmetries phi of
    log(1 - <q(R_gt R_y(phi)), q_pred>^2 + eps) - log(eps); q_pred (M, 4) unit, R_gt (M, 3, 3)."""
    q_gt = quaternion_from_rotation(R_gt.double())
    q_y, valid = symmetry_rotations(symmetry_orders, steps)
    q_sym = quaternion_multiply(q_gt[:, None, :], q_y[None, :, :]).to(q_pred.dtype)  # (M, S, 4)
    dot = (q_sym * q_pred[:, None, :]).sum(-1)
    loss = torch.log(1 - dot.pow(2).clamp(max=1) + eps) - math.log(eps)
    return loss.masked_fill(~valid, float("inf")).min(dim=1).values
