"""The `obj_models/` tree the field's loaders read: `<subset>/<synset>/<model_id>/{model.obj,bbox.txt}`.

NOCS's dataset.py reads `OBJ_MODEL_DIR/<subset>/<synset>/<model_id>/bbox.txt` for every meta line
(distractors included) and its loader and SPD's preparation read `model.obj` beside it. CAMERA's
ShapeNet files store the model with z negated relative to the NOCS frame of the coordinate maps
(NOCS's `load_mesh(..., flip=True)` and SPD's `* [1, 1, -1]` undo it), so `model.obj` is written
the same way: the normalised model (tight box centred, diagonal 1) with z negated and the face
winding reversed (normals stay outward). `bbox.txt`: two rows, the max corner then the min corner
of those vertices (NOCS takes row 0 - row 1 as the NOCS-unit extents).

Shards write into one folder side by side: a model's files depend on its model_id only and each
is written atomically, so two processes writing the same model leave the same bytes.
"""

import os

import numpy as np

from nocs.atomic import atomic_write_bytes

NOCS_FILE_FLIP = np.array([1.0, 1.0, -1.0])  # NOCS frame <-> CAMERA's model.obj files
MODEL_FILE_NAMES = ("model.obj", "bbox.txt")


def obj_text(vertices, faces):
    """Wavefront OBJ text ('v x y z', 1-based 'f a b c') of (V, 3) vertices and (F, 3) faces.

    One %-format over all numbers: three times faster than trimesh's exporter for these meshes,
    and the only OBJ subset NOCS's and SPD's line parsers read.
    """
    v = np.asarray(vertices, dtype=np.float64).ravel().tolist()
    f = (np.asarray(faces, dtype=np.int64) + 1).ravel().tolist()
    return ("v %.6f %.6f %.6f\n" * (len(v) // 3)) % tuple(v) + ("f %d %d %d\n" * (len(f) // 3)) % tuple(f)


def model_files(parts):
    """{'model.obj': bytes, 'bbox.txt': bytes} of a model given as (name, Trimesh) parts in the
    NOCS frame (datagen.meshes: tight box centred at the origin, diagonal 1)."""
    vertices, faces, base = [], [], 0
    for _, mesh in parts:
        vertices.append(np.asarray(mesh.vertices) * NOCS_FILE_FLIP)
        faces.append(np.asarray(mesh.faces)[:, ::-1] + base)  # the mirror reverses the winding
        base += len(mesh.vertices)
    vertices, faces = np.concatenate(vertices), np.concatenate(faces)
    corners = np.stack([vertices.max(axis=0), vertices.min(axis=0)])
    bbox = "".join(" ".join(f"{x:.9f}" for x in row) + "\n" for row in corners)  # sizes to 1e-9
    return {"model.obj": obj_text(vertices, faces).encode(), "bbox.txt": bbox.encode()}


def model_dir(root, subset, synset, model_id):
    """`<root>/<subset>/<synset>/<model_id>`."""
    return os.path.join(os.fspath(root), subset, synset, model_id)


def write_obj_models(root, subset, objects):
    """Write model.obj and bbox.txt of every SceneObject's model under `<root>/<subset>/` (files
    already there are left as they are: same model_id, same bytes). Returns the files written."""
    written = 0
    for obj in objects:
        folder = model_dir(root, subset, obj.synset, obj.model_id)
        missing = [n for n in MODEL_FILE_NAMES if not os.path.isfile(os.path.join(folder, n))]
        if not missing:
            continue
        for name, data in model_files(obj.parts).items():
            if name in missing:
                atomic_write_bytes(os.path.join(folder, name), data)
                written += 1
    return written
