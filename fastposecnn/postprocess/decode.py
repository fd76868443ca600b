"""The whole post-processing chain: raw network outputs -> per-image detections."""

from __future__ import annotations

import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import torch

from fastposecnn.config import DECODE, DECODE_FALLBACK
from fastposecnn.postprocess.aggregate import aggregate
from fastposecnn.postprocess.components import break_masks
from fastposecnn.postprocess.compress import class_compression, dense_map
from fastposecnn.postprocess.instances import Instances
from fastposecnn.postprocess.pose import instance_bboxes, recover_pose
from fastposecnn.postprocess.voting import vote_centroids
from nocs.type_aliases import ArrayLike

@dataclass
class Detections:
    """Detections of one image (torch tensors on the decode device), M instances.

    class_ids (M,) int64 1..K; scores (M,) mean class probability; RTs (M, 4, 4) [[sR, t], [0, 1]]
    (t metres); extents (M, 3) NOCS units; sizes_m (M, 3) metric size; rotations (M, 3, 3)
    R_obj2cam; translations (M, 3) metres; bboxes (M, 4) int64 [y1, x1, y2, x2] (y2, x2 exclusive);
    centroids (M, 2) (u, v) px; masks (M, H, W) bool (or None); nocs_map (3, H, W) the image's
    NOCS map at its foreground pixels, 0 elsewhere (with masks, from a model with a NOCS head;
    else None).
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
    masks: torch.Tensor | None = None
    nocs_map: torch.Tensor | None = None

    def __len__(self) -> int:
        return int(self.class_ids.numel())

    def numpy(self) -> dict[str, Any]:
        """dict of numpy arrays (float64 for the float fields)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                out[f.name] = None
                continue
            v = v.detach().cpu()
            out[f.name] = (v.double() if v.is_floating_point() else v).numpy()
        return out


def make_generator(device: torch.device | str, seed: int) -> torch.Generator:
    """torch.Generator on `device` seeded with `seed`."""
    g = torch.Generator(device=torch.device(device))
    g.manual_seed(int(seed))
    return g


def image_generator(device: torch.device | str, seed: int, key: str) -> torch.Generator:
    """torch.Generator on `device` for one image, seeded from (seed, key), key a str naming the
    image: its voting draws then depend neither on the batch it is decoded in nor on the other
    images of the run."""
    state = np.random.SeedSequence([int(seed), zlib.crc32(key.encode())]).generate_state(1, np.uint64)
    return make_generator(device, int(state[0]))


def split_detections(instances: Instances, agg: dict[str, torch.Tensor], votes: dict[str, torch.Tensor],
                     pose: dict[str, torch.Tensor], bboxes: torch.Tensor, with_masks: bool, min_score: float,
                     nocs_maps: torch.Tensor | None = None) -> list[Detections]:
    """Per-instance tensors of the batch -> list of Detections, one per image (nocs_maps
    (B, 3, H, W): each image's NOCS map, kept with the masks)."""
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
            bboxes=bboxes[sel], centroids=votes["centroids"][sel], masks=masks,
            nocs_map=nocs_maps[b] if with_masks and nocs_maps is not None else None))
    return out


STAGES = ("class compression", "mask breaking", "hough voting", "aggregation", "RT calculation")


def decode(outputs: Mapping[str, torch.Tensor], K: torch.Tensor | ArrayLike, *,
           min_area: int | None = DECODE_FALLBACK["min_area"], num_hypotheses: int = DECODE["num_hypotheses"],
           num_voters: int = DECODE["num_voters"], cos_threshold: float = DECODE["cos_threshold"],
           min_score: float | None = DECODE_FALLBACK["min_score"], seed: int = DECODE["seed"],
           masks: bool = DECODE["masks"], generator: torch.Generator | Sequence[torch.Generator] | None = None,
           on_stage: Callable[[str], object] | None = None) -> list[Detections]:
    """Raw network outputs -> list[Detections], one per image.

    outputs: the model's dict (full resolution, or stride form, see fastposecnn.model.outputs);
    K (B, 3, 3) intrinsics of the images at the outputs' resolution (tensor or array). Keyword
    settings: fastposecnn.config.DECODE (min_area, min_score None: DECODE_FALLBACK's; generator:
    a torch.Generator for voting, or a list of one per image (image_generator); None = a new one
    seeded with `seed`). Stages (STAGES): class_compression -> break_masks ->
    vote_centroids -> aggregate -> recover_pose; on_stage(name), when given, is called as each
    stage ends (benchmarks time them).
    """
    done = on_stage or (lambda name: None)
    min_area = DECODE_FALLBACK["min_area"] if min_area is None else min_area
    min_score = DECODE_FALLBACK["min_score"] if min_score is None else min_score
    mask = outputs["mask"]
    device = mask.device
    K = torch.as_tensor(K, device=device, dtype=torch.float32)
    if K.ndim == 2:
        K = K.expand(mask.shape[0], 3, 3)
    if generator is None:
        generator = make_generator(device, seed)
    comp = class_compression({k: (v.float() if torch.is_tensor(v) else v) for k, v in outputs.items()})
    done(STAGES[0])
    inst = break_masks(comp["class_map"], min_area)
    done(STAGES[1])
    votes = vote_centroids(comp["xy"], inst, num_hypotheses, num_voters, cos_threshold, generator)
    done(STAGES[2])
    agg = aggregate(comp, inst)
    done(STAGES[3])
    pose = recover_pose(agg["quaternions"], agg["log_z"], agg["sizes_m"], votes["centroids"], K,
                        inst.batch_index)
    bboxes = instance_bboxes(inst)
    nocs_maps = dense_map(comp, "nocs") if masks and "nocs" in comp else None
    detections = split_detections(inst, agg, votes, pose, bboxes, masks, min_score, nocs_maps)
    done(STAGES[4])
    return detections
