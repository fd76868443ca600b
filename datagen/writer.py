"""Writing scenes in the NOCS layout, atomically: a scene folder appears whole or not at all.

`<out>/<scene:05d>/<view:04d>_{color,mask,coord,depth}.png`, `_meta.txt`, `_label.pkl`, and
`<out>/<scene:05d>/scene.json` (the scene's seed and objects). A scene is built in a hidden
temporary folder `<out>/.tmp-<scene:05d>-*` and renamed into place when complete. PNG encoding
and file writes run on one background thread (ISA-L's deflate releases the GIL), overlapping the
rendering of the next view; the bytes do not depend on it.
"""

import collections
import concurrent.futures
import glob
import json
import os
import re

import numpy as np

from nocs.atomic import atomic_directory, remove_stale_directories
from nocs.dataset_io import encode_color, encode_coord, encode_depth, encode_mask, format_meta
from nocs.label_io import encode_label

_TMP_PATTERN = re.compile(r"^\.tmp-(\d{5})-")
MAX_PENDING_VIEWS = 2  # views encoded ahead of the writer thread (bounds the memory held)


def scene_dir(out, scene_index):
    return os.path.join(out, f"{scene_index:05d}")


def depth_to_mm(depth_m):
    """(H, W) float metres -> (H, W) uint16 millimetres, rounded, clipped to 0..65535."""
    mm = np.multiply(depth_m, 1000.0, dtype=np.float32)
    np.rint(mm, out=mm)
    np.clip(mm, 0, 65535, out=mm)
    return mm.astype(np.uint16)


def view_files(view_index, labels, depth_m, rgb, png_level):
    """The files of one view as {name: bytes}; depth is written in millimetres (uint16); PNGs by
    nocs.png at ISA-L deflate level `png_level` (0-3)."""
    prefix = f"{view_index:04d}"
    return {
        f"{prefix}_color.png": encode_color(rgb, png_level),
        f"{prefix}_mask.png": encode_mask(labels["mask"], png_level),
        f"{prefix}_coord.png": encode_coord(labels["coord"], png_level, labels.get("coord_foreground")),
        f"{prefix}_depth.png": encode_depth(depth_to_mm(depth_m), png_level),
        f"{prefix}_meta.txt": format_meta(labels["meta"]).encode(),
        f"{prefix}_label.pkl": encode_label(labels["label"]),
    }


def _object_record(o):
    return {"inst_id": o.inst_id, "class_id": o.class_id, "synset": o.synset,
            "model_id": o.model_id, "scale_m": round(o.scale_m, 6),
            "extents": [round(float(e), 6) for e in o.extents]}


def _placement_record(o):
    yaw = float(np.degrees(np.arctan2(o.R_obj2world[0, 2], o.R_obj2world[0, 0])))
    return {"inst_id": o.inst_id, "t_obj2world_m": [round(float(v), 6) for v in o.t_obj2world_m],
            "yaw_deg": round(yaw, 4)}


def scene_record(scene, frames_root=None):
    """JSON-able description of a scene: seed entropy and objects (for provenance); for a scene on
    RGB-D frames (datagen.mixed_reality) also each view's frame, plane and placements."""
    record = {"scene": scene.index, "seed": list(scene.seed), "views": len(scene.cam2world)}
    if hasattr(scene, "views"):
        record["objects"] = [_object_record(o) for o in scene.objects]
        record["frames"] = [{
            "color": os.path.relpath(v.frame.entry.color_path, frames_root or "/"),
            "plane_normal": [round(float(x), 6) for x in v.frame.plane.normal],
            "plane_offset_m": round(float(v.frame.plane.offset_m), 6),
            "placed": [_placement_record(o) for o in v.scene.objects]} for v in scene.views]
    else:
        record["objects"] = [_object_record(o) | {"t_obj2world_m": [round(float(v), 6)
                                                                    for v in o.t_obj2world_m]}
                             for o in scene.objects]
    return record


def _write_files(folder, files):
    for name, data in files.items():
        with open(os.path.join(folder, name), "wb") as f:
            f.write(data)


def write_scene(out, scene, view_jobs, frames_root=None, first_jobs=()):
    """Write every view's files and scene.json into `<out>/<scene:05d>` atomically.

    view_jobs: iterable of zero-argument callables returning {name: bytes}, one per view (pulling
    the next one renders the next view); they run on a background thread, at most
    MAX_PENDING_VIEWS ahead, after `first_jobs` (zero-argument callables, e.g. the scene's
    obj_models files). The scene folder appears only after all of them are done; an error in any
    removes the temporary folder and is raised.
    """
    with atomic_directory(scene_dir(out, scene.index)) as tmp:
        with concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="datagen-writer") as pool:
            pending = collections.deque(pool.submit(job) for job in first_jobs)
            try:
                for job in view_jobs:
                    pending.append(pool.submit(lambda j=job: _write_files(tmp, j())))
                    while len(pending) > MAX_PENDING_VIEWS:
                        pending.popleft().result()
                while pending:
                    pending.popleft().result()
            finally:
                for future in pending:
                    future.cancel()
        with open(os.path.join(tmp, "scene.json"), "w") as f:
            json.dump(scene_record(scene, frames_root), f, indent=1, sort_keys=True)


def remove_stale_temporaries(out, scene_indices):
    """Delete temporary folders left by a killed run, for the given scene indices only, and only
    those whose writer is gone (nocs.atomic.remove_stale_directories): shards and concurrent runs
    side by side in the same folder keep their work in progress."""
    wanted = set(scene_indices)
    stale = [path for path in glob.glob(os.path.join(out, ".tmp-*"))
             if (m := _TMP_PATTERN.match(os.path.basename(path))) and int(m.group(1)) in wanted]
    remove_stale_directories(stale)
