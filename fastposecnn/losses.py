"""FastPoseCNN training losses (batched torch).

Mask: cross-entropy + focal on the class logits. Instance losses, on GT instances each paired
with the predicted instance (connected component of the predicted class map) of highest 2-D
mask IoU: SymQuaternion (min over rotations about the object's y axis, right-multiplied, for
symmetric instances; a visible mug handle breaks the symmetry) on the sign-invariant mean
quaternion, L1 on the least-squares voted centre (pixels, postprocess.voting's refinement over
all the instance's pixels) and on the raw dense vectors against the unit targets (GT pixels),
L1 on log z, L1 on the metric sizes. Pose values are aggregated in the GT class's channels
(class k uses channel block k - 1 of each head, as in the network's output contract).
"""

import math

import torch
import torch.nn.functional as F

from fastposecnn.postprocess.aggregate import average_quaternions
from fastposecnn.postprocess.voting import least_squares_centroid

DEFAULT_WEIGHTS = {"mask_ce": 1.0, "mask_focal": 1.0, "quaternion": 0.1, "xy_voted": 0.01,
                   "xy_dense": 0.1, "z": 0.1, "scales": 0.1}
SYM_STEPS = 360


def focal_loss(logits, target, alpha=0.5, gamma=2.0):
    """Mean over pixels of -alpha (1 - p_t)^gamma log p_t; logits (B, C, H, W), target (B, H, W)."""
    logp_t = torch.log_softmax(logits.float(), dim=1).gather(1, target[:, None]).squeeze(1)
    return (-alpha * (1 - logp_t.exp()).pow(gamma) * logp_t).mean()


def mask_losses(logits, class_map, alpha=0.5, gamma=2.0):
    """-> {"mask_ce", "mask_focal"} scalars for logits (B, C, H, W) and class_map (B, H, W) int64."""
    return {"mask_ce": F.cross_entropy(logits.float(), class_map),
            "mask_focal": focal_loss(logits, class_map, alpha, gamma)}


def quaternion_multiply(q1, q2):
    """Hamilton product (..., 4) x (..., 4) -> (..., 4), (w, x, y, z); R(q1 q2) = R(q1) R(q2)."""
    w1, x1, y1, z1 = q1.unbind(-1)
    w2, x2, y2, z2 = q2.unbind(-1)
    return torch.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], dim=-1)


def quaternion_from_rotation(R):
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


def symmetry_rotations(symmetry_orders, steps=SYM_STEPS):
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


def sym_quaternion_loss(q_pred, R_gt, symmetry_orders, eps=0.1, steps=SYM_STEPS):
    """SymQuaternion loss per instance (M,): min over symmetries phi of
    log(1 - <q(R_gt R_y(phi)), q_pred>^2 + eps) - log(eps); q_pred (M, 4) unit, R_gt (M, 3, 3)."""
    q_gt = quaternion_from_rotation(R_gt.double())
    q_y, valid = symmetry_rotations(symmetry_orders, steps)
    q_sym = quaternion_multiply(q_gt[:, None, :], q_y[None, :, :]).to(q_pred.dtype)  # (M, S, 4)
    dot = (q_sym * q_pred[:, None, :]).sum(-1)
    loss = torch.log(1 - dot.pow(2).clamp(max=1) + eps) - math.log(eps)
    return loss.masked_fill(~valid, float("inf")).min(dim=1).values


def match_instances(pred_labels, instance_map, num_gt):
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


def _pixels(field, width, b, k, v, u):
    """Values (P, width) of class block k (0-based) of field (B, width*K, H, W) at pixels (b, v, u)."""
    ch = k[:, None] * width + torch.arange(width, device=field.device)[None]
    return field[b[:, None], ch, v[:, None], u[:, None]].float()


def _group_mean(values, group, count):
    """(P, n) values, (P,) group ids 0..count-1 -> (count, n) means (0 for empty groups)."""
    sums = torch.zeros(count, values.shape[1], dtype=values.dtype, device=values.device).index_add(0, group, values)
    n = torch.bincount(group, minlength=count).clamp(min=1).to(values.dtype)
    return sums / n[:, None]


def instance_losses(outputs, batch, pred_labels=None, min_iou=0.0, fallback_to_gt=True, eps=0.1):
    """Per-term mean instance losses -> dict of scalars (+ "num_instances", "matched_fraction").

    outputs: raw network dict (B, ...); batch: collated targets; pred_labels (B, H, W) int
    predicted instances (None: aggregate over the GT masks). Each GT instance is paired with the
    predicted instance of highest mask IoU; its pose values are aggregated over that predicted
    mask, in the GT class's channels. GT instances whose best IoU is <= min_iou use their GT
    mask when fallback_to_gt, else are left out. The dense vector loss uses the GT masks.
    """
    device = outputs["mask"].device
    b_idx, supports, gt, matched = [], [], [], []
    for b, inst in enumerate(batch["instances"]):
        n = len(inst["class_ids"])
        if n == 0:
            continue
        gt_masks = inst["masks"].to(device)
        if pred_labels is None:
            sup, ok = gt_masks, torch.ones(n, dtype=torch.bool, device=device)
        else:
            sup, iou = match_instances(pred_labels[b], batch["instance_map"][b], n)
            ok = iou > min_iou
            sup = torch.where(ok[:, None, None], sup, gt_masks) if fallback_to_gt else sup
        keep = ok if not fallback_to_gt else torch.ones_like(ok)
        b_idx.append(torch.full((int(keep.sum()),), b, device=device, dtype=torch.long))
        supports.append(sup[keep])
        gt.append({k: v.to(device)[keep] for k, v in inst.items()})
        matched.append(ok.float())
    zero = outputs["mask"].sum() * 0.0
    names = ("quaternion", "xy_voted", "xy_dense", "z", "scales")
    if not b_idx or sum(len(x) for x in b_idx) == 0:
        return {**{k: zero for k in names}, "num_instances": 0,
                "matched_fraction": float(torch.cat(matched).mean()) if matched else 0.0}
    b_idx = torch.cat(b_idx)
    gt = {k: torch.cat([g[k] for g in gt]) for k in gt[0]}
    M = len(b_idx)
    cls0 = gt["class_ids"].long() - 1

    m, v, u = torch.nonzero(torch.cat(supports), as_tuple=True)  # support pixels, grouped by m
    b, k = b_idx[m], cls0[m]
    q = F.normalize(_pixels(outputs["quaternion"], 4, b, k, v, u), dim=1, eps=1e-8)
    q_inst = average_quaternions(q, m, M)
    loss_q = sym_quaternion_loss(q_inst, gt["rotations"].float(), gt["symmetry_orders"], eps).mean()

    dirs = F.normalize(_pixels(outputs["xy"], 2, b, k, v, u), dim=1, eps=1e-8)
    centre, solvable = least_squares_centroid(torch.stack([u, v], 1).float(), dirs,
                                              torch.ones_like(m, dtype=torch.float32), m, M)
    err = (centre - gt["centroids_px"].float()).abs().sum(1)
    loss_voted = (err * solvable).sum() / solvable.sum().clamp(min=1)

    z_inst = _group_mean(_pixels(outputs["z"], 1, b, k, v, u), m, M)[:, 0]
    loss_z = (z_inst - torch.log(gt["translations"][:, 2].float())).abs().mean()
    s_inst = _group_mean(_pixels(outputs["scales"], 3, b, k, v, u), m, M)
    s_gt = gt["scales"].float()[:, None] * gt["sizes"].float()
    loss_s = (s_inst - s_gt).abs().mean(1).mean()

    gm, gv, gu = torch.nonzero(gt["masks"], as_tuple=True)
    gb = b_idx[gm]
    graw = _pixels(outputs["xy"], 2, gb, cls0[gm], gv, gu)  # raw vectors: stable gradients (PVNet)
    target = batch["xy"][gb, :, gv, gu].float()
    loss_dense = _group_mean((graw - target).abs().sum(1, keepdim=True), gm, M)[:, 0].mean()
    return {"quaternion": loss_q, "xy_voted": loss_voted, "xy_dense": loss_dense,
            "z": loss_z, "scales": loss_s, "num_instances": int(M),
            "matched_fraction": float(torch.cat(matched).mean())}


def total_loss(outputs, batch, stage="all", weights=None, pred_labels=None, focal_alpha=0.5,
               focal_gamma=2.0, min_iou=0.0, fallback_to_gt=True, quaternion_eps=0.1):
    """Weighted sum -> (loss scalar, dict of float terms). stage "mask": mask terms only."""
    wts = dict(DEFAULT_WEIGHTS, **(weights or {}))
    terms = mask_losses(outputs["mask"], batch["class_map"], focal_alpha, focal_gamma)
    if stage != "mask":
        terms.update(instance_losses(outputs, batch, pred_labels, min_iou, fallback_to_gt, quaternion_eps))
    loss = sum(wts[k] * v for k, v in terms.items() if k in wts)
    logged = {k: float(v.detach()) if torch.is_tensor(v) else float(v) for k, v in terms.items()}
    logged["loss"] = float(loss.detach())
    return loss, logged
