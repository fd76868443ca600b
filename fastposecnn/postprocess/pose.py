"""Pose recovery: rotation from the quaternion, translation from depth, centroid and intrinsics."""

from __future__ import annotations

import torch

from fastposecnn.postprocess.instances import Instances

MIN_SIZE_M = 1e-3


def matrix_from_quaternion(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) quaternions (w, x, y, z), any norm > 0 -> (..., 3, 3) rotations (torch)."""
    q = q / q.norm(dim=-1, keepdim=True).clamp(min=1e-12)
    w, x, y, z = q.unbind(-1)
    return torch.stack([
        torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def recover_pose(quaternions: torch.Tensor, log_z: torch.Tensor, sizes_m: torch.Tensor, centroids: torch.Tensor,
                 K: torch.Tensor, batch_index: torch.Tensor) -> dict[str, torch.Tensor]:
    """Per-instance NOCS-convention pose.

    quaternions (M, 4) R_obj2cam; log_z (M,) log metres; sizes_m (M, 3) metric box size
    (clamped to >= 1 mm per axis); centroids (M, 2) (u, v) px; K (B, 3, 3) intrinsics of each
    image; batch_index (M,).
    Returns dict: rotations (M, 3, 3), translations (M, 3) metres t = z K^-1 [u, v, 1],
    diagonals_m (M,) s = ||size|| metres, sizes_m (M, 3) the clamped sizes, extents (M, 3) NOCS
    units (size / s, norm 1),
    RTs (M, 4, 4) [[s R, t], [0 0 0 1]].
    """
    dtype = quaternions.dtype
    R = matrix_from_quaternion(quaternions)
    z = torch.exp(log_z)
    Kinv = torch.linalg.inv(K.to(dtype))[batch_index]                       # (M, 3, 3)
    uv1 = torch.cat([centroids.to(dtype), torch.ones_like(centroids[:, :1], dtype=dtype)], 1)
    t = torch.bmm(Kinv, uv1[:, :, None])[..., 0] * z[:, None]
    size = sizes_m.clamp(min=MIN_SIZE_M)
    s = size.norm(dim=1)
    RT = torch.zeros(R.shape[0], 4, 4, dtype=dtype, device=R.device)
    RT[:, :3, :3] = R * s[:, None, None]
    RT[:, :3, 3] = t
    RT[:, 3, 3] = 1
    return {"rotations": R, "translations": t, "diagonals_m": s, "sizes_m": size,
            "extents": size / s[:, None], "RTs": RT}


def instance_bboxes(instances: Instances) -> torch.Tensor:
    """(M, 4) int64 [y1, x1, y2, x2] pixel bounds of each instance's pixels, y2 and x2 exclusive
    (one past the last row / column), as nocs.pose.bbox_from_mask."""
    M = instances.count
    uv = instances.pixel_uv().long()
    inst = instances.pixel_instance
    big = torch.iinfo(torch.int64).max
    lo = torch.full((M, 2), big, dtype=torch.int64, device=uv.device)
    hi = torch.full((M, 2), -1, dtype=torch.int64, device=uv.device)
    idx = inst[:, None].expand(-1, 2)
    lo.scatter_reduce_(0, idx, uv, "amin")
    hi.scatter_reduce_(0, idx, uv, "amax")
    return torch.stack([lo[:, 1], lo[:, 0], hi[:, 1] + 1, hi[:, 0] + 1], dim=1)
