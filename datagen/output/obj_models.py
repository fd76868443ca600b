"""The `obj_models/` tree the field's loaders read: `<subset>/<synset>/<model_id>/{model.obj,bbox.txt}`.

NOCS's dataset.py reads `OBJ_MODEL_DIR/<subset>/<synset>/<model_id>/bbox.txt` for every meta line
(distractors included) and its loader and SPD's preparation read `model.obj` beside it. CAMERA's
ShapeNet files store the model with z negated relative to the NOCS frame of the coordinate maps
(NOCS's `load_mesh(..., flip=True)` and SPD's `* [1, 1, -1]` undo it), so `model.obj` is written
the same way: the normalised model (tight box centred, diagonal 1) with z negated and the face
winding reversed (normals stay outward). `bbox.txt`: two rows, the max corner then the min corner
of those vertices (NOCS takes row 0 - row 1 as the NOCS-unit extents).

A model whose mesh has its own texture (datagen.meshes.looks) keeps it, as ShapeNet's files do:
`model.obj` then also holds `mtllib model.mtl`, `usemtl`, `vt` lines and `f a/a b/b c/c` faces
(the loaders' line parsers read the `v` and `f` lines alike), beside `model.mtl` (`map_Kd`) and
`texture.png`. Vertex colours are not written (no OBJ form the loaders read).

Shards write into one folder side by side: a model's files depend on its model_id only and each
is written atomically, so two processes writing the same model leave the same bytes.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

from datagen.meshes.looks import look_of
from nocs.atomic import atomic_write_bytes
from nocs.png import encode_png
from nocs.type_aliases import Array, StrPath

if TYPE_CHECKING:
    import trimesh

NOCS_FILE_FLIP = np.array([1.0, 1.0, -1.0])  # NOCS frame <-> CAMERA's model.obj files
MODEL_FILE_NAMES = ("model.obj", "bbox.txt")


class ModelObject(Protocol):
    """What the model files are made from: a datagen.scene SceneObject (output stands below scene)."""

    @property
    def synset(self) -> str: ...
    @property
    def model_id(self) -> str: ...
    @property
    def parts(self) -> tuple: ...


def obj_text(vertices: Array, faces: Array, uv: Array | None = None) -> str:
    """Wavefront OBJ text ('v x y z', 1-based 'f a b c') of (V, 3) vertices and (F, 3) faces;
    with uv (V, 2): also 'vt u v' lines, faces 'f a/a b/b c/c' and the material of MTL_NAME.

    One %-format over all numbers: three times faster than trimesh's exporter for these meshes,
    and the only OBJ subset NOCS's and SPD's line parsers read.
    """
    v = np.asarray(vertices, dtype=np.float64).ravel().tolist()
    f = (np.asarray(faces, dtype=np.int64) + 1).ravel().tolist()
    text = ("v %.6f %.6f %.6f\n" * (len(v) // 3)) % tuple(v)
    if uv is None:
        return text + ("f %d %d %d\n" * (len(f) // 3)) % tuple(f)
    t = np.asarray(uv, dtype=np.float64).ravel().tolist()
    pairs = tuple(i for i in f for _ in range(2))
    return (f"mtllib {MTL_NAME}\nusemtl {MATERIAL_NAME}\n" + text
            + ("vt %.6f %.6f\n" * (len(t) // 2)) % tuple(t)
            + ("f %d/%d %d/%d %d/%d\n" * (len(f) // 3)) % pairs)


MTL_NAME, MATERIAL_NAME, TEXTURE_NAME = "model.mtl", "material_0", "texture.png"


def mtl_text(base_color: Sequence[float]) -> str:
    """model.mtl naming the texture (map_Kd) with the base colour as Kd."""
    r, g, b = (float(c) for c in base_color[:3])
    return f"newmtl {MATERIAL_NAME}\nKd {r:.6f} {g:.6f} {b:.6f}\nmap_Kd {TEXTURE_NAME}\n"


def model_files(parts: Sequence[tuple[str, trimesh.Trimesh]]) -> dict[str, bytes]:
    """{'model.obj': bytes, 'bbox.txt': bytes} (and model.mtl, texture.png for a textured mesh) of a
    model given as (name, Trimesh) parts in the NOCS frame (datagen.meshes: tight box centred at
    the origin, diagonal 1)."""
    vertices, faces, base = [], [], 0
    for _, mesh in parts:
        vertices.append(np.asarray(mesh.vertices) * NOCS_FILE_FLIP)
        faces.append(np.asarray(mesh.faces)[:, ::-1] + base)  # the mirror reverses the winding
        base += len(mesh.vertices)
    vertices, faces = np.concatenate(vertices), np.concatenate(faces)
    corners = np.stack([vertices.max(axis=0), vertices.min(axis=0)])
    bbox = "".join(" ".join(f"{x:.9f}" for x in row) + "\n" for row in corners)  # sizes to 1e-9
    look = look_of(parts[0][1]) if len(parts) == 1 else None
    if look is None or look.texture is None:
        return {"model.obj": obj_text(vertices, faces).encode(), "bbox.txt": bbox.encode()}
    return {"model.obj": obj_text(vertices, faces, look.uv).encode(), "bbox.txt": bbox.encode(),
            MTL_NAME: mtl_text(look.base_color).encode(), TEXTURE_NAME: encode_png(look.texture)}


def model_dir(root: StrPath, subset: str, synset: str, model_id: str) -> str:
    """`<root>/<subset>/<synset>/<model_id>`."""
    return os.path.join(os.fspath(root), subset, synset, model_id)


def write_obj_models(root: StrPath, subset: str, objects: Iterable[ModelObject]) -> int:
    """Write model.obj and bbox.txt of every SceneObject's model under `<root>/<subset>/` (files
    already there are left as they are: same model_id, same bytes). Returns the files written."""
    written = 0
    for obj in objects:
        folder = model_dir(root, subset, obj.synset, obj.model_id)
        if all(os.path.isfile(os.path.join(folder, n)) for n in MODEL_FILE_NAMES):
            continue  # model.obj is written last: with it, the model's other files are there
        files = model_files(obj.parts)
        for name in sorted(files, key=lambda n: n == "model.obj"):
            if not os.path.isfile(os.path.join(folder, name)):
                atomic_write_bytes(os.path.join(folder, name), files[name])
                written += 1
    return written
