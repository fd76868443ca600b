"""Test fixture: toy NOCS-layout views for tests and smoke runs: posed boxes drawn as filled silhouettes.

Each object is a box of its category's typical extents at a random pose in front of the
camera; its mask is the convex hull of the projected corners, so labels and masks agree
geometrically (the projected centre lies inside). Not a renderer: use `datagen render` for data.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from typing import Any

import cv2
import numpy as np

from nocs import categories, dataset_io, label_io, pose
from nocs.atomic import atomic_write_bytes
from nocs.cameras import CAMERA, Intrinsics
from nocs.type_aliases import Array, StrPath

_EXTENTS = {1: (0.35, 0.9, 0.35), 2: (0.8, 0.4, 0.8), 3: (0.7, 0.5, 0.5), 4: (0.5, 0.8, 0.5),
            5: (0.8, 0.4, 0.6), 6: (0.7, 0.6, 0.5)}
_COLORS = {1: (40, 160, 60), 2: (200, 200, 40), 3: (30, 30, 30), 4: (180, 40, 40),
           5: (120, 120, 160), 6: (220, 120, 40)}


def toy_view(rng: np.random.Generator, size: tuple[int, int] = (160, 120), intrinsics: Intrinsics = CAMERA,
             n_objects: tuple[int, int] = (2, 4),
             class_ids: Iterable[int] | None = None) -> tuple[Array, Array, dict[str, Any]]:
    """-> (rgb (H, W, 3) uint8, mask (H, W) uint8, label dict) of one toy view of size (W, H)."""
    w, h = size
    K = intrinsics.resized(w, h).K
    rgb = (rng.integers(90, 140, (h, w, 3))).astype(np.uint8)
    mask = np.full((h, w), dataset_io.BACKGROUND_MASK_VALUE, np.uint8)
    n = int(rng.integers(n_objects[0], n_objects[1] + 1))
    classes = list(class_ids) if class_ids is not None else list(rng.integers(1, 7, n))
    label: dict[str, Any] = {k: [] for k in ("class_ids", "instance_ids", "scales", "rotations",
                                             "translations", "model_list", "sizes", "handle_visibility")}
    depths = np.sort(rng.uniform(0.6, 1.2, len(classes)))[::-1]  # far first, near drawn on top
    for i, (cid, tz) in enumerate(zip(classes, depths)):
        ext = np.array(_EXTENTS[int(cid)]) / np.linalg.norm(_EXTENTS[int(cid)])
        s = rng.uniform(0.15, 0.3)
        R = pose.rotation_x(rng.uniform(-1.2, -0.3)) @ pose.rotation_y(rng.uniform(0, 2 * np.pi))
        u, v = rng.uniform(0.2, 0.8) * w, rng.uniform(0.25, 0.75) * h
        t = np.linalg.inv(K) @ np.array([u, v, 1.0]) * tz
        corners = pose.project(K, pose.nocs_to_camera(pose.box_corners(ext) + 0.5, s, R, t))
        hull = cv2.convexHull(np.round(corners).astype(np.int32))
        inst_mask = np.zeros((h, w), np.uint8)
        cv2.fillConvexPoly(inst_mask, hull, 1)
        mask[inst_mask > 0] = i + 1
        rgb[inst_mask > 0] = _COLORS[int(cid)]
        for key, val in (("class_ids", int(cid)), ("instance_ids", i + 1), ("scales", s),
                         ("rotations", R), ("translations", t), ("sizes", ext),
                         ("model_list", f"toy_{categories.by_id(cid).name}"),
                         ("handle_visibility", 1)):
            label[key].append(val)
    keep = [j for j, inst in enumerate(label["instance_ids"]) if np.any(mask == inst)]
    label = {k: [v[j] for j in keep] for k, v in label.items()}
    label["bboxes"] = [pose.bbox_from_mask(mask == inst) for inst in label["instance_ids"]]
    for key in ("bboxes", "scales", "rotations", "translations", "sizes", "handle_visibility"):
        label[key] = np.asarray(label[key]).reshape((len(keep),) + {"bboxes": (4,), "rotations": (3, 3),
                                                                   "translations": (3,), "sizes": (3,)}.get(key, ()))
    return rgb, mask, label


def write_toy_dataset(root: StrPath, n_views: int, rng: np.random.Generator, size: tuple[int, int] = (160, 120),
                      views_per_scene: int = 10, **kwargs: Any) -> list[str]:
    """Write n_views toy views under root in the CAMERA layout, with a manifest.json recording
    their intrinsics (kwargs["intrinsics"] resized to `size`, CAMERA's by default); returns their
    prefixes."""
    intr = kwargs.get("intrinsics", CAMERA).resized(*size)
    os.makedirs(root, exist_ok=True)
    atomic_write_bytes(os.path.join(root, dataset_io.MANIFEST_NAME),
                       json.dumps({"format": "toy views (fastposecnn.testing.toy_views)",
                                   "intrinsics": intr.as_dict()}).encode())
    prefixes = []
    for i in range(n_views):
        rgb, mask, label = toy_view(rng, size, **kwargs)
        prefix = dataset_io.view_prefix(root, i // views_per_scene, i % views_per_scene)
        os.makedirs(os.path.dirname(prefix), exist_ok=True)
        for kind, data in (("_color.png", dataset_io.encode_color(rgb)),
                           ("_mask.png", dataset_io.encode_mask(mask))):
            with open(prefix + kind, "wb") as f:
                f.write(data)
        label_io.save_label(prefix + "_label.pkl", label)
        prefixes.append(prefix)
    return prefixes
