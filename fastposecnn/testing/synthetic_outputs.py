"""Test fixture: synthetic raw outputs with known instances, realistic work for post-processing
benchmarks and tests without a trained network (ellipse blobs, or given instance masks, with noisy fields)."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import torch

from nocs import categories
from nocs.pose import quaternion_from_matrix, rotation_x, rotation_y, rotation_z
from fastposecnn.model.outputs import channels, class_block
from nocs.type_aliases import Array


def ellipse_scene(height: int, width: int, n_objects: int, rng: np.random.Generator) -> tuple[Array, Array]:
    """(H, W) int64 instance map (0 = none, 1..n) of n random filled ellipses (later ones on top)
    and (n,) int64 random class ids 1..K. rng: numpy Generator."""
    inst = np.zeros((height, width), np.uint8)
    scale = min(height, width)
    for i in range(n_objects):
        c = (int(rng.uniform(0.15, 0.85) * width), int(rng.uniform(0.15, 0.85) * height))
        axes = (int(rng.uniform(0.06, 0.16) * scale), int(rng.uniform(0.06, 0.16) * scale))
        cv2.ellipse(inst, c, axes, float(rng.uniform(0, 180)), 0, 360, i + 1, -1)
    class_ids = rng.integers(1, categories.NUM_CLASSES + 1, n_objects)
    return inst.astype(np.int64), class_ids.astype(np.int64)


def raw_outputs_from_instances(instance_maps: Array, class_ids: Sequence[Array | Sequence[int]], rng: np.random.Generator,
                               noise: float = 0.05,
                               logit: float = 8.0) -> tuple[dict[str, torch.Tensor], list[dict[str, Array]]]:
    """Raw outputs (the model's format, full resolution, float32 tensors) for known instances.

    instance_maps (B, H, W) int (0 = none, j = instance j of that image); class_ids: list per image
    of (n_b,) class ids of instances 1..n_b. Each instance gets a random rotation, depth, size and
    its mask centroid as projected centre; fields get Gaussian noise of std `noise`.
    Returns (outputs dict, truth list per image of dicts with quaternions (n, 4), log_z (n,),
    sizes_m (n, 3), centroids (n, 2)).
    """
    B, H, W = instance_maps.shape
    C = categories.NUM_CLASSES_WITH_BG
    out = {name: np.zeros((B, channels(name, C), H, W), np.float32)
           for name in ("mask", "quaternion", "xy", "log_z", "sizes_m")}
    out["mask"][:, 0] = logit
    vv, uu = np.mgrid[0:H, 0:W].astype(np.float32)
    truth = []
    for b in range(B):
        n = len(class_ids[b])
        t = {"quaternions": np.zeros((n, 4)), "log_z": np.zeros(n), "sizes_m": np.zeros((n, 3)),
             "centroids": np.zeros((n, 2))}
        for j in range(n):
            m = instance_maps[b] == j + 1
            if not m.any():
                continue
            k = int(class_ids[b][j])
            R = rotation_y(rng.uniform(-np.pi, np.pi)) @ rotation_x(rng.uniform(-1, 1)) @ rotation_z(rng.uniform(-0.5, 0.5))
            q = quaternion_from_matrix(R)
            c = np.array([uu[m].mean(), vv[m].mean()])
            logz, size = np.log(rng.uniform(0.4, 1.2)), rng.uniform(0.05, 0.3, 3)
            t["quaternions"][j], t["log_z"][j], t["sizes_m"][j], t["centroids"][j] = q, logz, size, c
            out["mask"][b, 0][m] = 0.0
            out["mask"][b, k][m] = logit
            d = np.stack([c[0] - uu[m], c[1] - vv[m]])
            d /= np.maximum(np.linalg.norm(d, axis=0), 1e-6)
            for name, value in (("quaternion", q[:, None]), ("xy", d), ("log_z", logz),
                                ("sizes_m", size[:, None])):
                out[name][b, class_block(name, k)][:, m] = value
        truth.append(t)
    for key in ("quaternion", "xy", "log_z", "sizes_m"):
        out[key] += rng.normal(0, noise, out[key].shape).astype(np.float32)
    return {k: torch.from_numpy(v) for k, v in out.items()}, truth
