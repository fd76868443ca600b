"""Writing scenes in the NOCS layout, atomically: a scene folder appears whole or not at all.

`<out>/<scene:05d>/<view:04d>_{color,mask,coord,depth}.png`, `_meta.txt`, `_label.pkl`,
`<out>/<scene:05d>/scene.json` (the scene's seed and objects) and `files.json`, the scene's
done-record: the name and size of each of its files and of its models' files (obj_models/), so
that a rerun tells a finished scene from a damaged one cheaply (`scene_damage`). A scene is built
in a hidden temporary folder `<out>/.tmp-<scene:05d>-*` and renamed into place when complete. PNG encoding
and file writes run on one background thread (ISA-L's deflate releases the GIL), overlapping the
rendering of the next view; the bytes do not depend on it.
"""

from __future__ import annotations

import collections
import concurrent.futures
import glob
import json
import os
import re
from collections.abc import Callable, Iterable
from typing import Any, Protocol

import numpy as np

from nocs.atomic import atomic_directory, remove_stale_directories
from nocs.dataset_io import encode_color, encode_coord, encode_depth, encode_mask, format_meta
from nocs.label_io import encode_label
from nocs.type_aliases import Array, StrPath

_TMP_PATTERN = re.compile(r"^\.tmp-(\d{5})-")
SCENE_RECORD = "scene.json"
FILES_RECORD = "files.json"
VIEW_FILE_KINDS = ("color.png", "mask.png", "coord.png", "depth.png", "meta.txt", "label.pkl")
MAX_PENDING_VIEWS = 2  # views encoded ahead of the writer thread (bounds the memory held)


class RecordedObject(Protocol):
    """What scene.json records of an object: a datagen.scene SceneObject (output stands below scene)."""

    @property
    def inst_id(self) -> int: ...
    @property
    def class_id(self) -> int: ...
    @property
    def synset(self) -> str: ...
    @property
    def model_id(self) -> str: ...
    @property
    def scale_m(self) -> float: ...
    @property
    def extents(self) -> Array: ...
    @property
    def R_obj2world(self) -> Array: ...
    @property
    def t_obj2world_m(self) -> Array: ...


class RecordedScene(Protocol):
    """What scene.json records of a scene: a datagen.scene Scene, or an RGB-D scene with its `views`
    (datagen.rgbd.mixed_reality)."""

    @property
    def index(self) -> int: ...
    @property
    def seed(self) -> tuple: ...
    @property
    def cam2world(self) -> tuple: ...
    @property
    def objects(self) -> tuple: ...


def scene_dir(out: StrPath, scene_index: int) -> str:
    return os.path.join(out, f"{scene_index:05d}")


def depth_to_mm(depth_m: Array) -> Array:
    """(H, W) float metres -> (H, W) uint16 millimetres, rounded, clipped to 0..65535."""
    mm = np.multiply(depth_m, 1000.0, dtype=np.float32)
    np.rint(mm, out=mm)
    np.clip(mm, 0, 65535, out=mm)
    return mm.astype(np.uint16)


def view_files(view_index: int, labels: dict[str, Any], depth_m: Array, rgb: Array, png_level: int) -> dict[str, bytes]:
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


def _object_record(o: RecordedObject) -> dict[str, Any]:
    return {"inst_id": o.inst_id, "class_id": o.class_id, "synset": o.synset,
            "model_id": o.model_id, "scale_m": round(o.scale_m, 6),
            "extents": [round(float(e), 6) for e in o.extents]}


def _placement_record(o: RecordedObject) -> dict[str, Any]:
    yaw = float(np.degrees(np.arctan2(o.R_obj2world[0, 2], o.R_obj2world[0, 0])))
    return {"inst_id": o.inst_id, "t_obj2world_m": [round(float(v), 6) for v in o.t_obj2world_m],
            "yaw_deg": round(yaw, 4)}


def scene_record(scene: RecordedScene, frames_root: StrPath | None = None) -> dict[str, Any]:
    """JSON-able description of a scene: seed entropy and objects (for provenance); for a scene on
    RGB-D frames (datagen.rgbd.mixed_reality) also each view's frame, plane and placements."""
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


def _write_files(folder: StrPath, files: dict[str, bytes]) -> None:
    for name, data in files.items():
        with open(os.path.join(folder, name), "wb") as f:
            f.write(data)


def _write_view(folder: StrPath, job: Callable[[], dict[str, bytes]]) -> None:
    _write_files(folder, job())


def files_record(folder: StrPath, out: StrPath, model_files: Iterable[str] = ()) -> dict[str, dict[str, int]]:
    """The done-record of a scene folder: {"files": {name: bytes}} of the files in it and
    {"models": {path relative to out: bytes}} of `model_files` (paths relative to out)."""
    files = {e.name: e.stat().st_size for e in os.scandir(folder) if e.is_file()}
    models = {rel: os.path.getsize(os.path.join(out, rel)) for rel in model_files}
    return {"files": dict(sorted(files.items())), "models": dict(sorted(models.items()))}


def scene_damage(out: StrPath, scene_index: int, n_views: int) -> str | None:
    """Why the finished scene folder `<out>/<scene:05d>` is not whole, or None when it is: a file
    (or model file) of its done-record missing or of another size, an unreadable scene.json or
    record. A folder without a record (an older render) is checked by its file names only."""
    folder = scene_dir(out, scene_index)
    try:
        sizes = {e.name: e.stat().st_size for e in os.scandir(folder) if e.is_file()}
    except OSError as err:
        return f"unreadable folder ({err.strerror})"
    try:
        with open(os.path.join(folder, SCENE_RECORD)) as f:
            json.load(f)
    except FileNotFoundError:
        return f"{SCENE_RECORD} missing"
    except (OSError, ValueError) as err:
        return f"unreadable {SCENE_RECORD} ({type(err).__name__})"
    if FILES_RECORD not in sizes:
        expected = {f"{v:04d}_{k}" for v in range(n_views) for k in VIEW_FILE_KINDS}
        missing = sorted(expected - set(sizes))
        return f"{missing[0]} missing" if missing else None
    try:
        with open(os.path.join(folder, FILES_RECORD)) as f:
            record = json.load(f)
        files, models = dict(record["files"]), dict(record.get("models", {}))
    except (OSError, ValueError, KeyError, TypeError) as err:
        return f"unreadable {FILES_RECORD} ({type(err).__name__})"
    for name, size in files.items():
        if name not in sizes:
            return f"{name} missing"
        if sizes[name] != size:
            return f"{name} has {sizes[name]} bytes, {size} when it was written"
    for rel, size in models.items():
        try:
            found = os.path.getsize(os.path.join(out, rel))
        except OSError:
            return f"{rel} missing"
        if found != size:
            return f"{rel} has {found} bytes, {size} when it was written"
    return None


def damaged_model_files(out: StrPath, scene_index: int) -> list[str]:
    """Paths (absolute) of the model files a scene's done-record lists whose size differs."""
    try:
        with open(os.path.join(scene_dir(out, scene_index), FILES_RECORD)) as f:
            models = dict(json.load(f).get("models", {}))
    except (OSError, ValueError, TypeError, AttributeError):
        return []
    paths = [os.path.join(out, rel) for rel in models]
    return [p for p, size in zip(paths, models.values())
            if os.path.isfile(p) and os.path.getsize(p) != size]


def write_scene(out: StrPath, scene: RecordedScene, view_jobs: Iterable[Callable[[], dict[str, bytes]]],
                frames_root: StrPath | None = None, first_jobs: Iterable[Callable[[], object]] = (),
                model_files: Iterable[str] = ()) -> None:
    """Write every view's files, scene.json and the done-record (files.json, listing also
    `model_files`, paths relative to out) into `<out>/<scene:05d>` atomically.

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
                    pending.append(pool.submit(_write_view, tmp, job))
                    while len(pending) > MAX_PENDING_VIEWS:
                        pending.popleft().result()
                while pending:
                    pending.popleft().result()
            finally:
                for future in pending:
                    future.cancel()
        with open(os.path.join(tmp, SCENE_RECORD), "w") as f:
            json.dump(scene_record(scene, frames_root), f, indent=1, sort_keys=True)
        record = files_record(tmp, out, model_files)
        with open(os.path.join(tmp, FILES_RECORD), "w") as f:
            json.dump(record, f, indent=1)


def remove_stale_temporaries(out: StrPath, scene_indices: Iterable[int]) -> None:
    """Delete temporary folders left by a killed run, for the given scene indices only, and only
    those whose writer is gone (nocs.atomic.remove_stale_directories): shards and concurrent runs
    side by side in the same folder keep their work in progress."""
    wanted = set(scene_indices)
    stale = [path for path in glob.glob(os.path.join(out, ".tmp-*"))
             if (m := _TMP_PATTERN.match(os.path.basename(path))) and int(m.group(1)) in wanted]
    remove_stale_directories(stale)
