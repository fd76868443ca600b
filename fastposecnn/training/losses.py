"""FastPoseCNN training losses (batched torch).

Mask: cross-entropy + focal on the class logits. Instance losses, on GT instances each paired
with the predicted instance (connected component of the predicted class map) of highest 2-D mask
IoU: SymQuaternion on the sign-invariant mean quaternion, L1 on the least-squares voted centre
(pixels, postprocess.voting's refinement over all the instance's pixels) and on the raw dense
vectors against the unit targets (GT pixels), L1 on log z, L1 on the metric sizes. Pose values
are read in the GT class's channel block (fastposecnn.model.outputs), at full-resolution pixels
of the outputs in either form (stride form: bilinear samples, no full-size upsampling). A model
with a NOCS head adds the symmetric NOCS map loss (fastposecnn.training.nocs_loss) on the GT pixels.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F

from fastposecnn.config import LOSS_WEIGHTS, TRAIN
from fastposecnn.model.outputs import sample_pixels
from fastposecnn.postprocess.aggregate import average_quaternions
from fastposecnn.postprocess.components import break_masks
from fastposecnn.postprocess.voting import least_squares_centroid
from fastposecnn.training.matching import match_instances
from fastposecnn.training.nocs_loss import nocs_map_loss
from fastposecnn.training.rotation_loss import sym_quaternion_loss

MASK_TERMS = ("mask_ce", "mask_focal")
INSTANCE_TERMS = ("quaternion", "xy_voted", "xy_dense", "log_z", "sizes_m")
_LOSS = TRAIN["loss"]


def focal_loss(logits: torch.Tensor, target: torch.Tensor, alpha: float = 0.5, gamma: float = 2.0) -> torch.Tensor:
    """Mean over pixels of -alpha (1 - p_t)^gamma log p_t; logits (B, C, H, W), target (B, H, W)."""
    logp_t = torch.log_softmax(logits.float(), dim=1).gather(1, target[:, None]).squeeze(1)
    return (-alpha * (1 - logp_t.exp()).pow(gamma) * logp_t).mean()


def mask_losses(logits: torch.Tensor, class_map: torch.Tensor, alpha: float = 0.5,
                gamma: float = 2.0) -> dict[str, torch.Tensor]:
    """-> {"mask_ce", "mask_focal"} scalars for logits (B, C, H, W) and class_map (B, H, W) int64."""
    return {"mask_ce": F.cross_entropy(logits.float(), class_map),
            "mask_focal": focal_loss(logits, class_map, alpha, gamma)}


def predicted_instances(mask_logits: torch.Tensor, min_area: int) -> torch.Tensor:
    """(B, C, H, W) logits -> (B, H, W) int64 labels (0 = none) of the predicted instances:
    4-connected same-class components of the argmax map with >= min_area pixels."""
    return break_masks(mask_logits.detach().max(dim=1).indices, min_area).labels


def _group_mean(values: torch.Tensor, group: torch.Tensor, count: int) -> torch.Tensor:
    """(P, n) values, (P,) group ids 0..count-1 -> (count, n) means (0 for empty groups)."""
    sums = torch.zeros(count, values.shape[1], dtype=values.dtype, device=values.device).index_add(0, group, values)
    n = torch.bincount(group, minlength=count).clamp(min=1).to(values.dtype)
    return sums / n[:, None]


def _supports(batch: dict[str, Any], pred_labels: torch.Tensor | None, min_iou: float, fallback_to_gt: bool,
              device: torch.device) -> tuple[Any, Any, Any, list[torch.Tensor]]:
    """Per GT instance of the batch: the mask its pose values are aggregated over.

    -> (image index (M,), support masks (M, H, W), GT fields {name: (M, ...)}, matched (N_all,)
    float: 1 where the GT found a predicted instance of IoU > min_iou).
    """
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
        keep = torch.ones_like(ok) if fallback_to_gt else ok
        b_idx.append(torch.full((int(keep.sum()),), b, device=device, dtype=torch.long))
        supports.append(sup[keep])
        gt.append({k: v.to(device)[keep] for k, v in inst.items()})
        matched.append(ok.float())
    if not b_idx:
        return None, None, None, matched
    return (torch.cat(b_idx), torch.cat(supports), {k: torch.cat([g[k] for g in gt]) for k in gt[0]},
            matched)


def instance_losses(outputs: dict[str, torch.Tensor], batch: dict[str, Any],
                    pred_labels: torch.Tensor | None = None, min_iou: float = 0.0, fallback_to_gt: bool = True,
                    eps: float = 0.1) -> dict[str, Any]:
    """Per-term mean instance losses -> dict of INSTANCE_TERMS scalars (+ "num_instances",
    "matched_fraction").

    outputs: raw network dict (either form); batch: collated targets; pred_labels (B, H, W) int
    predicted instances (None: aggregate over the GT masks). Each GT instance is paired with the
    predicted instance of highest mask IoU; its pose values are aggregated over that predicted
    mask, in the GT class's channels. GT instances whose best IoU is <= min_iou use their GT
    mask when fallback_to_gt, else are left out. The dense vector loss uses the GT masks.
    """
    device = outputs["mask"].device
    b_idx, support, gt, matched = _supports(batch, pred_labels, min_iou, fallback_to_gt, device)
    matched_fraction = float(torch.cat(matched).mean()) if matched else 0.0
    if b_idx is None or len(b_idx) == 0:
        zero = outputs["mask"].sum() * 0.0
        return {**{k: zero for k in INSTANCE_TERMS}, "num_instances": 0, "matched_fraction": matched_fraction}
    M = len(b_idx)
    cls = gt["class_ids"].long()

    m, v, u = torch.nonzero(support, as_tuple=True)          # support pixels, grouped by m
    vals = {k: x.float() for k, x in sample_pixels(outputs, b_idx[m], v, u, cls[m]).items()}
    q_inst = average_quaternions(F.normalize(vals["quaternion"], dim=1, eps=1e-8), m, M)
    loss_q = sym_quaternion_loss(q_inst, gt["rotations"].float(), gt["symmetry_orders"], eps).mean()

    dirs = F.normalize(vals["xy"], dim=1, eps=1e-8)
    centre, solvable = least_squares_centroid(torch.stack([u, v], 1).float(), dirs,
                                              torch.ones_like(m, dtype=torch.float32), m, M)
    err = (centre - gt["centroids_px"].float()).abs().sum(1)
    loss_voted = (err * solvable).sum() / solvable.sum().clamp(min=1)

    log_z = _group_mean(vals["log_z"], m, M)[:, 0]
    loss_z = (log_z - torch.log(gt["translations_m"][:, 2].float())).abs().mean()
    size_gt = gt["diagonals_m"].float()[:, None] * gt["extents"].float()
    loss_size = (_group_mean(vals["sizes_m"], m, M) - size_gt).abs().mean(1).mean()

    gm, gv, gu = torch.nonzero(gt["masks"], as_tuple=True)
    gb = b_idx[gm]
    raw = sample_pixels(outputs, gb, gv, gu, cls[gm], ("xy",))["xy"].float()  # raw: stable gradients (PVNet)
    target = batch["xy"][gb, :, gv, gu].float()
    loss_dense = _group_mean((raw - target).abs().sum(1, keepdim=True), gm, M)[:, 0].mean()
    return {"quaternion": loss_q, "xy_voted": loss_voted, "xy_dense": loss_dense,
            "log_z": loss_z, "sizes_m": loss_size, "num_instances": int(M),
            "matched_fraction": matched_fraction}


class FastPoseLoss:
    """The weighted training loss: `loss(outputs, batch, stage) -> (scalar, {term: float})`.

    stage "mask": mask terms only; "all": mask + instance terms, GT instances paired with the
    predicted components (>= min_instance_area pixels) of the mask logits, and "nocs" where the
    outputs have a NOCS map (nocs_symmetry_steps: fastposecnn.training.nocs_loss). Defaults:
    fastposecnn.config.TRAIN["loss"] (weights: LOSS_WEIGHTS, missing terms keep their default).
    """

    def __init__(self, *, weights: dict[str, float] | None = None, focal_alpha: float = _LOSS["focal_alpha"],
                 focal_gamma: float = _LOSS["focal_gamma"], quaternion_eps: float = _LOSS["quaternion_eps"],
                 match_min_iou: float = _LOSS["match_min_iou"], unmatched_use_gt: bool = _LOSS["unmatched_use_gt"],
                 min_instance_area: int = _LOSS["min_instance_area"],
                 nocs_symmetry_steps: int = _LOSS["nocs_symmetry_steps"]) -> None:
        self.weights = dict(LOSS_WEIGHTS, **(weights or {}))
        self.focal_alpha, self.focal_gamma = focal_alpha, focal_gamma
        self.quaternion_eps = quaternion_eps
        self.match_min_iou, self.unmatched_use_gt = match_min_iou, unmatched_use_gt
        self.min_instance_area = min_instance_area
        self.nocs_symmetry_steps = nocs_symmetry_steps

    def terms(self, outputs: dict[str, torch.Tensor], batch: dict[str, Any], stage: str = "all",
              pred_labels: torch.Tensor | None = None) -> dict[str, Any]:
        """-> dict of the loss terms (tensors) and counters of one batch; pred_labels (B, H, W)
        replaces the predicted instances (tests, oracles)."""
        terms = mask_losses(outputs["mask"], batch["class_map"], self.focal_alpha, self.focal_gamma)
        if stage != "mask":
            if pred_labels is None:
                pred_labels = predicted_instances(outputs["mask"], self.min_instance_area)
            terms.update(instance_losses(outputs, batch, pred_labels, self.match_min_iou,
                                         self.unmatched_use_gt, self.quaternion_eps))
            if "nocs" in outputs:
                if "nocs" not in batch:
                    raise ValueError("a NOCS head's outputs with a batch of no NOCS maps "
                                     "(NocsViews(..., nocs=True) reads them)")
                terms["nocs"] = nocs_map_loss(outputs, batch, self.nocs_symmetry_steps)
        return terms

    def __call__(self, outputs: dict[str, torch.Tensor], batch: dict[str, Any], stage: str = "all",
                 pred_labels: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, float]]:
        terms = self.terms(outputs, batch, stage, pred_labels)
        loss = sum(self.weights[k] * v for k, v in terms.items() if k in self.weights)
        logged = {k: float(v.detach()) if torch.is_tensor(v) else float(v) for k, v in terms.items()}
        logged["loss"] = float(loss.detach())
        return loss, logged
