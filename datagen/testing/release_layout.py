"""The NOCS release's layout made from a datagen render whose truth is known (a stand-in for
`datagen labels`' tests and benchmark): the views' color / coord / depth / mask / meta files and
obj_models only, no labels and no manifest; CAMERA-style (`<scene>/<view>_*`,
obj_models/train/<synset>/<id>/model.obj) or REAL-style (`scene_<n>/<view>_*`, `inst class name`
meta lines, flat metric obj_models/real_train/<name>.{obj,txt}), with clean or sensor-like depth."""

from __future__ import annotations

import json
import os
import shutil

import cv2
import numpy as np

from nocs.dataset_io import read_depth, read_meta
from nocs.type_aliases import Array, StrPath


def sensor_noise(depth_mm: Array, rng: np.random.Generator) -> Array:
    """(H, W) uint16 mm depth with axial Gaussian noise of 1.5 mm at 1 m growing with z^2, 3 %
    dropouts and four 6x6 holes (rng: numpy Generator)."""
    z = depth_mm.astype(np.float64)
    noisy = z + rng.normal(size=z.shape) * 1.5 * (z / 1000.0) ** 2
    noisy[rng.random(z.shape) < 0.03] = 0
    h, w = z.shape
    for _ in range(4):
        y, x = rng.integers(0, h - 6), rng.integers(0, w - 6)
        noisy[y:y + 6, x:x + 6] = 0
    return np.where(z > 0, np.clip(np.rint(noisy), 0, 65535), 0).astype(np.uint16)


def strip_to_release(render_dir: StrPath, out: StrPath, layout: str, noise: bool = False) -> str:
    """Write the release layout of the render `render_dir` into `out` -> its obj_models folder:
    CAMERA `<scene>/<view>_*` + obj_models/train/..., or REAL
    `scene_<n>/<view>_*` with `inst class name` meta lines + obj_models/real_train/<name>.{obj,txt}
    (metric, as REAL's scanned models)."""
    rng = np.random.default_rng(5)
    scales: dict[str, float] = {}
    for scene in sorted(d for d in os.listdir(render_dir) if d.isdigit()):
        with open(os.path.join(render_dir, scene, "scene.json")) as f:
            for o in json.load(f)["objects"]:
                assert scales.setdefault(o["model_id"], o["scale_m"]) == o["scale_m"]
        target = os.path.join(out, scene if layout == "camera" else f"scene_{int(scene) + 1}")
        os.makedirs(target)
        for name in sorted(os.listdir(os.path.join(render_dir, scene))):
            src = os.path.join(render_dir, scene, name)
            if name.endswith(("_color.png", "_coord.png", "_mask.png")):
                shutil.copy(src, target)
            elif name.endswith("_depth.png"):
                depth = read_depth(src)
                cv2.imwrite(os.path.join(target, name), sensor_noise(depth, rng) if noise else depth)
            elif name.endswith("_meta.txt") and layout == "camera":
                shutil.copy(src, target)
            elif name.endswith("_meta.txt"):
                lines = [f"{m.inst_id} {m.class_id} {m.model.split('/')[1]}\n" for m in read_meta(src)]
                with open(os.path.join(target, name), "w") as f:
                    f.writelines(lines)
    models = os.path.join(out, "obj_models")
    if layout == "camera":
        shutil.copytree(os.path.join(render_dir, "obj_models"), models)
        return models
    os.makedirs(os.path.join(models, "real_train"))
    for folder, _, files in os.walk(os.path.join(render_dir, "obj_models")):
        if "model.obj" not in files:
            continue
        name = os.path.basename(folder)
        with open(os.path.join(folder, "model.obj")) as f:
            v = np.array([l.split()[1:4] for l in f if l.startswith("v ")], float) * [1, 1, -1]
        v *= scales[name]
        with open(os.path.join(models, "real_train", name + ".obj"), "w") as f:
            f.writelines(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v)
        np.savetxt(os.path.join(models, "real_train", name + ".txt"), v.max(0) - v.min(0))
    return models
