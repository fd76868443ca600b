"""From rendered passes to NOCS labels: NOCS map, mask, meta lines and the label dict.

The NOCS map is computed from the exact (single-sampled) depth and the pose, so it is exact at
object edges: p_cam = K^-1 [u, v, 1] z, nocs = R^T (p_cam - t) / s + 0.5. Each object's pixels are
found inside its bounding box (one scipy.ndimage.find_objects pass over the instance image).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import ndimage

from nocs import categories
from nocs.dataset_io import BACKGROUND_MASK_VALUE, MetaLine
from nocs.pose import backproject_pixels, camera_to_nocs, make_RT
from datagen.scene.description import SceneObject
from nocs.type_aliases import Array


def object_pose_in_camera(obj: SceneObject, cam2world: Array) -> tuple[Array, Array]:
    """-> (R_obj2cam (3, 3), t_obj2cam_m (3,)) in OpenCV axes for one SceneObject."""
    world2cam = np.linalg.inv(cam2world)
    return world2cam[:3, :3] @ obj.R_obj2world, world2cam[:3, :3] @ obj.t_obj2world_m + world2cam[:3, 3]


def instance_boxes(instance: Array, max_id: int) -> dict[int, tuple[slice, slice]]:
    """{inst_id: (slice rows, slice cols)} of the ids 1..max_id present in `instance` (H, W)."""
    found = ndimage.find_objects(instance, max_label=max_id)
    return {i + 1: box for i, box in enumerate(found) if box is not None}


def nocs_map(depth_m: Array, instance: Array, objects: Sequence[SceneObject], poses: dict[int, tuple[Array, Array]],
             K: Array, boxes: dict[int, tuple[slice, slice]] | None = None, foreground: Array | None = None) -> Array:
    """(H, W, 3) float32 NOCS coordinates of every object pixel (0 elsewhere).

    depth_m (H, W) metres, instance (H, W) ids, poses {inst_id: (R_obj2cam, t_obj2cam_m)},
    boxes: instance_boxes(instance, ...) if already computed; foreground: an (H, W) bool array
    to mark the pixels given coordinates in.
    """
    out = np.zeros(depth_m.shape + (3,), np.float32)
    if boxes is None:
        boxes = instance_boxes(instance, max((o.inst_id for o in objects), default=0))
    for obj in objects:
        if obj.inst_id not in boxes:
            continue
        rows, cols = boxes[obj.inst_id]
        v, u = np.nonzero(instance[rows, cols] == obj.inst_id)
        v, u = v + rows.start, u + cols.start
        points = backproject_pixels(K, u, v, depth_m[v, u].astype(np.float64))
        R, t = poses[obj.inst_id]
        out[v, u] = camera_to_nocs(points, obj.scale_m, R, t)
        if foreground is not None:
            foreground[v, u] = True
    return out


def handle_visible(obj: SceneObject, passes: dict[str, Array], min_handle_pixels: int,
                   box: tuple[slice, slice] | None = None, table: categories.CategoryTable = categories.NOCS) -> int:
    """1 if the camera sees at least `min_handle_pixels` of the 'handle' part of an object of a
    category with the handle rule (the mug's, nocs.categories), else 0.

    Other categories get 1 (as in REAL275's labels); so does a model without a part named
    'handle' (a user's single-part mesh), since its handle cannot be told apart.
    box: the object's (rows, cols) slices in the instance image, to count inside it only.
    """
    if not table.by_id(obj.class_id).handle:
        return 1
    if not any(name == "handle" for name, _ in obj.parts):
        return 1
    box = box if box is not None else (slice(None), slice(None))
    count = np.count_nonzero(passes["handle"][box] & (passes["instance"][box] == obj.inst_id))
    return int(count >= min_handle_pixels)


def view_labels(passes: dict[str, Array], objects: Sequence[SceneObject], cam2world: Array, K: Array,
                min_handle_pixels: int, scene_objects: Sequence[SceneObject] | None = None,
                table: categories.CategoryTable = categories.NOCS) -> dict[str, Any]:
    """Labels of one view. Returns dict with 'coord' (H, W, 3), 'coord_foreground' (H, W) bool (the
    pixels with coordinates), 'mask' (H, W) uint8 (255 = none), 'meta' (list of MetaLine) and
    'label' (the `_label.pkl` dict).

    objects: the SceneObjects drawn in this view; scene_objects: every instance of the scene
    (default: `objects`); table: the category table of the class ids. The meta lines hold every instance of the scene, in id order, visible or
    not (NOCS's loader looks sizes up by inst_id - 1 in line order); the mask and the label hold
    the visible ones; distractors (class 0) appear in the mask and the meta lines only. The label
    carries SPD's `poses` (s R, t) and `size` (= sizes) beside this project's keys.
    """
    instance = passes["instance"]
    scene_objects = objects if scene_objects is None else scene_objects
    boxes = instance_boxes(instance, max((o.inst_id for o in scene_objects), default=0))
    visible = [o for o in objects if o.inst_id in boxes]
    poses = {o.inst_id: object_pose_in_camera(o, cam2world) for o in visible}
    foreground = np.zeros(instance.shape, bool)
    coord = nocs_map(passes["depth_m"], instance, [o for o in visible if o.class_id > 0], poses, K, boxes,
                     foreground)
    mask = np.where(instance > 0, instance, BACKGROUND_MASK_VALUE).astype(np.uint8)
    meta = [MetaLine(o.inst_id, o.class_id, f"{o.synset}/{o.model_id}")
            for o in sorted(scene_objects, key=lambda o: o.inst_id)]
    labelled = [o for o in visible if o.class_id > 0]
    handles = [handle_visible(o, passes, min_handle_pixels, boxes[o.inst_id], table) for o in labelled]
    n = len(labelled)
    bboxes = [(r.start, c.start, r.stop, c.stop) for r, c in (boxes[o.inst_id] for o in labelled)]
    sizes = np.array([o.extents for o in labelled], np.float32).reshape(n, 3)
    label = {
        "class_ids": [o.class_id for o in labelled],
        "instance_ids": [o.inst_id for o in labelled],
        "bboxes": np.array(bboxes, np.int32).reshape(n, 4),
        "scales": np.array([o.scale_m for o in labelled], np.float32),
        "rotations": np.array([poses[o.inst_id][0] for o in labelled], np.float32).reshape(n, 3, 3),
        "translations": np.array([poses[o.inst_id][1] for o in labelled], np.float32).reshape(n, 3),
        "model_list": [o.model_id for o in labelled],
        "sizes": sizes,
        "size": sizes.copy(),
        "poses": np.array([make_RT(o.scale_m, *poses[o.inst_id]) for o in labelled],
                          np.float32).reshape(n, 4, 4),
        "handle_visibility": np.array(handles, np.int64),
        "symmetry_axes": np.tile(categories.SYMMETRY_AXIS, (n, 1)).astype(np.float32),
        "symmetry_orders": table.symmetry_orders([o.class_id for o in labelled], handles),
    }
    return {"coord": coord, "coord_foreground": foreground, "mask": mask, "meta": meta, "label": label}
