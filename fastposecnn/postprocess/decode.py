"""The whole post-processing chain: raw network outputs -> per-image detections."""

from dataclasses import dataclass, fields

import torch

from fastposecnn.postprocess.aggregate import aggregate
from fastposecnn.postprocess.components import break_masks
from fastposecnn.postprocess.compress import class_compression
from fastposecnn.postprocess.pose import instance_bboxes, recover_pose
from fastposecnn.postprocess.voting import vote_centroids

DECODE_DEFAULTS = {
    "min_area": 64,            # pixels; smaller components are dropped
    "num_hypotheses": 128,     # voting hypotheses (pixel pairs) per instance
    "num_voters": 256,         # pixels per instance that score the hypotheses
    "cos_threshold": 0.99,     # inlier: cos(angle(d_p, h - p)) >= this
    "min_score": 0.0,          # detections below this mean class probability are dropped
    "seed": 0,                 # voting's random generator (per decode call)
    "masks": True,             # return (M, H, W) instance masks
}


@dataclass
class Detections:
    """Detections of one image (torch tensors on the decode device), M instances.

    class_ids (M,) int64 1..K; scores (M,) mean class probability; RTs (M, 4, 4) [[sR, t], [0, 1]]
    (t metres); extents (M, 3) NOCS units; sizes_m (M, 3) metric size; rotations (M, 3, 3)
    R_obj2cam; translations (M, 3) metres; bboxes (M, 4) int64 [y1, x1, y2, x2] (y2, x2 exclusive);
    centroids (M, 2) (u, v) px; masks (M, H, W) bool (or None).
    """

    class_ids: torch.Tensor
    scores: torch.Tensor
    RTs: torch.Tensor
    extents: torch.Tensor
    sizes_m: torch.Tensor
    rotations: torch.Tensor
    translations: torch.Tensor
    bboxes: torch.Tensor
    centroids: torch.Tensor
    masks: torch.Tensor = None

    def __len__(self):
        return int(self.class_ids.numel())

    def numpy(self):
        """dict of numpy arrays (float64 for the float fields)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                out[f.name] = None
                continue
            v = v.detach().cpu()
            out[f.name] = (v.double() if v.is_floating_point() else v).numpy()
        return out


def decode_config(config=None):
    """DECODE_DEFAULTS updated by `config` (unknown keys raise KeyError)."""
    cfg = dict(DECODE_DEFAULTS)
    for k, v in (config or {}).items():
        if k not in cfg:
            raise KeyError(f"unknown decode config key {k!r} (known: {', '.join(cfg)})")
        cfg[k] = v
    return cfg


def make_generator(device, seed):
    """torch.Generator on `device` seeded with `seed`."""
    g = torch.Generator(device=torch.device(device))
    g.manual_seed(int(seed))
    return g


def split_detections(instances, agg, votes, pose, bboxes, with_masks, min_score):
    """Per-instance tensors of the batch -> list of Detections, one per image."""
    B = instances.labels.shape[0]
    keep = agg["scores"] >= min_score
    out = []
    for b in range(B):
        sel = torch.nonzero((instances.batch_index == b) & keep).squeeze(1)
        masks = None
        if with_masks:
            masks = instances.labels[b][None] == (sel + 1)[:, None, None]
        out.append(Detections(
            class_ids=instances.class_ids[sel], scores=agg["scores"][sel], RTs=pose["RTs"][sel],
            extents=pose["extents"][sel], sizes_m=pose["sizes_m"][sel],
            rotations=pose["rotations"][sel], translations=pose["translations"][sel],
            bboxes=bboxes[sel], centroids=votes["centroids"][sel], masks=masks))
    return out


def decode(outputs, K, config=None, generator=None):
    """Raw network outputs -> list[Detections], one per image.

    outputs: the model's dict (full resolution, or stride form, see class_compression);
    K (B, 3, 3) intrinsics of the images at the outputs' resolution (tensor or array);
    config: keys of DECODE_DEFAULTS. Stages: class_compression -> break_masks ->
    vote_centroids -> aggregate -> recover_pose.
    """
    cfg = decode_config(config)
    mask = outputs["mask"]
    device = mask.device
    K = torch.as_tensor(K, device=device, dtype=torch.float32)
    if K.ndim == 2:
        K = K.expand(mask.shape[0], 3, 3)
    if generator is None:
        generator = make_generator(device, cfg["seed"])
    comp = class_compression({k: (v.float() if torch.is_tensor(v) else v) for k, v in outputs.items()})
    inst = break_masks(comp["class_map"], cfg["min_area"])
    votes = vote_centroids(comp["xy"], inst, cfg["num_hypotheses"], cfg["num_voters"],
                           cfg["cos_threshold"], generator)
    agg = aggregate(comp, inst)
    pose = recover_pose(agg["quaternions"], agg["log_z"], agg["sizes_m"], votes["centroids"], K,
                        inst.batch_index)
    bboxes = instance_bboxes(inst)
    return split_detections(inst, agg, votes, pose, bboxes, cfg["masks"], cfg["min_score"])
