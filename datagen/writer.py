"""Writing scenes in the NOCS layout, atomically: a scene folder appears whole or not at all.

`<out>/<scene:05d>/<view:04d>_{color,mask,coord,depth}.png`, `_meta.txt`, `_label.pkl`, and
`<out>/<scene:05d>/scene.json` (the scene's seed and objects). A scene is built in a hidden
temporary folder `<out>/.tmp-<scene:05d>-*` and renamed into place when complete.
"""

import glob
import json
import os
import re
import shutil

import cv2
import numpy as np

from nocs.atomic import atomic_directory
from nocs.dataset_io import encode_color, encode_coord, encode_depth, encode_mask, format_meta
from nocs.label_io import encode_label

_TMP_PATTERN = re.compile(r"^\.tmp-(\d{5})-")


def scene_dir(out, scene_index):
    return os.path.join(out, f"{scene_index:05d}")


def view_files(view_index, labels, depth_m, rgb, png_compression):
    """The files of one view as {name: bytes}; depth is written in millimetres (uint16)."""
    # One fixed row filter (SUB) instead of libpng's per-row search: 1.5-3x faster to encode
    # at the same size for these images.
    params = [cv2.IMWRITE_PNG_COMPRESSION, int(png_compression),
              cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB]
    depth_mm = np.clip(np.rint(depth_m * 1000.0), 0, 65535).astype(np.uint16)
    prefix = f"{view_index:04d}"
    return {
        f"{prefix}_color.png": encode_color(rgb, params),
        f"{prefix}_mask.png": encode_mask(labels["mask"], params),
        f"{prefix}_coord.png": encode_coord(labels["coord"], params),
        f"{prefix}_depth.png": encode_depth(depth_mm, params),
        f"{prefix}_meta.txt": format_meta(labels["meta"]).encode(),
        f"{prefix}_label.pkl": encode_label(labels["label"]),
    }


def scene_record(scene):
    """JSON-able description of a scene: seed entropy and objects (for provenance)."""
    return {
        "scene": scene.index,
        "seed": list(scene.seed),
        "objects": [{"inst_id": o.inst_id, "class_id": o.class_id, "synset": o.synset,
                     "model_id": o.model_id, "scale_m": round(o.scale_m, 6),
                     "extents": [round(float(e), 6) for e in o.extents],
                     "t_obj2world_m": [round(float(v), 6) for v in o.t_obj2world_m]}
                    for o in scene.objects],
        "views": len(scene.cam2world),
    }


def write_scene(out, scene, files_per_view):
    """Write every view's files and scene.json into `<out>/<scene:05d>` atomically.

    files_per_view: iterable of {name: bytes} (consumed while the temporary folder is open).
    """
    with atomic_directory(scene_dir(out, scene.index)) as tmp:
        for files in files_per_view:
            for name, data in files.items():
                with open(os.path.join(tmp, name), "wb") as f:
                    f.write(data)
        with open(os.path.join(tmp, "scene.json"), "w") as f:
            json.dump(scene_record(scene), f, indent=1, sort_keys=True)


def remove_stale_temporaries(out, scene_indices):
    """Delete temporary folders left by a killed run, for the given scene indices only (so shards
    running side by side in the same folder do not touch each other's work)."""
    wanted = set(scene_indices)
    for path in glob.glob(os.path.join(out, ".tmp-*")):
        m = _TMP_PATTERN.match(os.path.basename(path))
        if m and int(m.group(1)) in wanted:
            shutil.rmtree(path, ignore_errors=True)
