"""Pairing of GT instances with predicted instances by 2-D mask IoU (the training losses' matching)."""

from __future__ import annotations

import torch


def match_instances(pred_labels: torch.Tensor, instance_map: torch.Tensor,
                    num_gt: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Pair each GT instance with the predicted instance of highest 2-D mask IoU.

    pred_labels (H, W) int (0 = background, any positive ids); instance_map (H, W) int
    (0 = none, i + 1 = GT i); -> (match (N, H, W) bool predicted masks, iou (N,)).
    A GT without any overlapping prediction gets an empty mask and IoU 0.
    """
    ids, compact = torch.unique(pred_labels, return_inverse=True)
    if ids[0] != 0:
        compact = compact + 1
    n_pred = int(compact.max()) + 1
    joint = torch.bincount((instance_map * n_pred + compact).flatten(),
                           minlength=(num_gt + 1) * n_pred).reshape(num_gt + 1, n_pred)
    inter = joint[1:, 1:].double()
    area_gt = joint[1:].sum(1, keepdim=True).double()
    area_pred = joint[:, 1:].sum(0, keepdim=True).double()
    iou = inter / (area_gt + area_pred - inter).clamp(min=1)
    if iou.shape[1] == 0:
        return torch.zeros((num_gt,) + pred_labels.shape, dtype=torch.bool, device=pred_labels.device), \
            torch.zeros(num_gt, dtype=torch.float64, device=pred_labels.device)
    best_iou, best = iou.max(dim=1)
    masks = compact[None] == (best + 1)[:, None, None]
    return masks & (best_iou > 0)[:, None, None], best_iou
