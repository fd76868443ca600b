"""From rendered passes to NOCS labels: NOCS map, mask, meta lines and the label dict.

The NOCS map is computed from the exact (single-sampled) depth and the pose, so it is exact at
object edges: p_cam = K^-1 [u, v, 1] z, nocs = R^T (p_cam - t) / s + 0.5.
"""

import numpy as np

from nocs import categories
from nocs.dataset_io import BACKGROUND_MASK_VALUE, MetaLine
from nocs.pose import backproject_pixels, bbox_from_mask, camera_to_nocs


def object_pose_in_camera(obj, cam2world):
    """-> (R_obj2cam (3, 3), t_obj2cam_m (3,)) in OpenCV axes for one SceneObject."""
    world2cam = np.linalg.inv(cam2world)
    return world2cam[:3, :3] @ obj.R_obj2world, world2cam[:3, :3] @ obj.t_obj2world_m + world2cam[:3, 3]


def nocs_map(depth_m, instance, objects, poses, K):
    """(H, W, 3) float32 NOCS coordinates of every object pixel (0 elsewhere).

    depth_m (H, W) metres, instance (H, W) ids, poses {inst_id: (R_obj2cam, t_obj2cam_m)}.
    """
    out = np.zeros(depth_m.shape + (3,), np.float32)
    for obj in objects:
        v, u = np.nonzero(instance == obj.inst_id)
        if v.size:
            points = backproject_pixels(K, u, v, depth_m[v, u].astype(np.float64))
            R, t = poses[obj.inst_id]
            out[v, u] = camera_to_nocs(points, obj.scale_m, R, t)
    return out


def handle_visible(obj, passes, min_handle_pixels):
    """1 if the camera sees at least `min_handle_pixels` of a mug's 'handle' part, else 0.

    Non-mugs get 1 (as in REAL275's labels); so does a mug whose model has no part named
    'handle' (a user's single-part mesh), since its handle cannot be told apart.
    """
    if obj.class_id != categories.by_name("mug").id:
        return 1
    if not any(name == "handle" for name, _ in obj.parts):
        return 1
    count = np.count_nonzero(passes["handle"] & (passes["instance"] == obj.inst_id))
    return int(count >= min_handle_pixels)


def view_labels(passes, objects, cam2world, K, min_handle_pixels):
    """Labels of one view. Returns dict with 'coord' (H, W, 3), 'mask' (H, W) uint8 (255 = none),
    'meta' (list of MetaLine) and 'label' (the `_label.pkl` dict).

    Objects with no visible pixel are left out of the mask, the meta lines and the label;
    distractors (class 0) appear in the mask and the meta lines only.
    """
    instance = passes["instance"]
    visible = [o for o in objects if np.any(instance == o.inst_id)]
    poses = {o.inst_id: object_pose_in_camera(o, cam2world) for o in visible}
    coord = nocs_map(passes["depth_m"], instance, [o for o in visible if o.class_id > 0], poses, K)
    mask = np.where(instance > 0, instance, BACKGROUND_MASK_VALUE).astype(np.uint8)
    meta = [MetaLine(o.inst_id, o.class_id, f"{o.synset}/{o.model_id}") for o in visible]
    labelled = [o for o in visible if o.class_id > 0]
    handles = [handle_visible(o, passes, min_handle_pixels) for o in labelled]
    n = len(labelled)
    label = {
        "class_ids": [o.class_id for o in labelled],
        "instance_ids": [o.inst_id for o in labelled],
        "bboxes": np.array([bbox_from_mask(instance == o.inst_id) for o in labelled],
                           np.int32).reshape(n, 4),
        "scales": np.array([o.scale_m for o in labelled], np.float32),
        "rotations": np.array([poses[o.inst_id][0] for o in labelled], np.float32).reshape(n, 3, 3),
        "translations": np.array([poses[o.inst_id][1] for o in labelled], np.float32).reshape(n, 3),
        "model_list": [o.model_id for o in labelled],
        "sizes": np.array([o.extents for o in labelled], np.float32).reshape(n, 3),
        "handle_visibility": np.array(handles, np.int64),
        "symmetry_axes": np.tile(categories.SYMMETRY_AXIS, (n, 1)).astype(np.float32),
        "symmetry_orders": np.array([categories.symmetry_order(o.class_id, bool(h))
                                     for o, h in zip(labelled, handles)], np.int64),
    }
    return {"coord": coord, "mask": mask, "meta": meta, "label": label}
