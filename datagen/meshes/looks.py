"""A mesh's own looks, as authored: a base colour texture with its uv, vertex colours, or a plain
base colour (and PBR metallic / roughness where the file has them).

Read from trimesh's visuals: OBJ + MTL (map_Kd textures, Kd colours; several materials are packed
into one texture atlas by trimesh), glTF / GLB PBR materials (baseColorTexture, baseColorFactor,
metallicFactor, roughnessFactor), PLY / OBJ vertex colours (face colours are spread to vertices).
Procedural meshes and files without any of these have no look (None).

trimesh reads an OBJ's MTL files and textures from the OBJ's folder only and drops any other
without a word: unused_obj_assets names them. Texture coordinates that are not finite leave the
texture out (attach_look).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from nocs.errors import SkippedInput
from nocs.type_aliases import Array

_TRIMESH_DEFAULT_RGBA = (102, 102, 102, 255)  # trimesh's colour for "nothing was authored"


@dataclass(frozen=True, eq=False)
class MeshLook:
    """texture: (h, w, 3) uint8 RGB or None, sampled at uv (V, 2) (origin bottom-left, OBJ's
    convention); vertex_rgba: (V, 4) uint8 or None; base_color: RGBA floats in [0, 1]
    multiplying both; metallic / roughness in [0, 1] or None (not authored)."""

    texture: np.ndarray | None = None
    uv: np.ndarray | None = None
    vertex_rgba: np.ndarray | None = None
    base_color: tuple = (1.0, 1.0, 1.0, 1.0)
    metallic: float | None = None
    roughness: float | None = None


def _rgb_image(image: Any) -> Array | None:
    if image is None:
        return None
    array = np.asarray(image.convert("RGB") if hasattr(image, "convert") else image)
    return np.ascontiguousarray(array[..., :3]).astype(np.uint8)


def _factor(value: Any, default: float | None = None) -> float | None:
    return default if value is None else float(value)


def mesh_look(mesh: trimesh.Trimesh) -> MeshLook | None:
    """The MeshLook of a Trimesh's visuals, or None when it has no authored look."""
    visual: Any = getattr(mesh, "visual", None)
    kind = getattr(visual, "kind", None)
    if kind == "texture":
        material = visual.material
        pbr = hasattr(material, "baseColorFactor")
        image = _rgb_image(material.baseColorTexture if pbr else getattr(material, "image", None))
        uv = None if visual.uv is None else np.asarray(visual.uv, np.float64)
        textured = image is not None and uv is not None and len(uv) == len(mesh.vertices)
        if pbr:
            factor = material.baseColorFactor
            if factor is None:
                base = (1.0, 1.0, 1.0, 1.0)
            else:
                factor = np.asarray(factor).ravel()[:4]
                scale = 255.0 if np.issubdtype(factor.dtype, np.integer) else 1.0
                base = tuple(float(c) / scale for c in factor)
            metallic, roughness = _factor(material.metallicFactor), _factor(material.roughnessFactor)
        else:
            diffuse = tuple(int(c) for c in np.asarray(material.diffuse).ravel()[:4])
            if not textured and diffuse == _TRIMESH_DEFAULT_RGBA:
                return None
            # an OBJ texture replaces Kd (trimesh's atlas keeps the default Kd): take it as is
            base = (1.0, 1.0, 1.0, 1.0) if textured else tuple(c / 255.0 for c in diffuse)
            metallic = roughness = None
        if textured:
            return MeshLook(texture=image, uv=uv, base_color=base, metallic=metallic, roughness=roughness)
        return MeshLook(base_color=base, metallic=metallic, roughness=roughness)
    if kind in ("vertex", "face"):
        rgba = np.asarray(visual.vertex_colors, np.uint8)
        if len(rgba) == len(mesh.vertices) and not np.all(rgba == _TRIMESH_DEFAULT_RGBA):
            return MeshLook(vertex_rgba=rgba)
    return None


LOOK_KEY = "datagen_look"  # where a loaded mesh keeps its MeshLook (Trimesh.metadata)


def attach_look(mesh: trimesh.Trimesh, path: str | None = None) -> trimesh.Trimesh:
    """Store mesh_look(mesh) in mesh.metadata (done once, when a mesh file is loaded). A texture
    whose uv are not all finite is left out (the look keeps its base colour), with a SkippedInput
    warning naming `path`."""
    look = mesh_look(mesh)
    if look is not None and look.uv is not None and not np.all(np.isfinite(look.uv)):
        warnings.warn(f"{path}: non-finite (NaN or inf) texture coordinates: its texture is not "
                      "used", SkippedInput, stacklevel=2)
        look = MeshLook(base_color=look.base_color, metallic=look.metallic, roughness=look.roughness)
    mesh.metadata[LOOK_KEY] = look
    return mesh


def unused_obj_assets(path: str) -> list[tuple[str, str]]:
    """[(name, why)] of the MTL files (`mtllib`) and textures (`map_Kd`) an OBJ file names that
    trimesh does not read: an absolute path, one outside the OBJ's folder, or a missing file.
    Other files: []."""
    if not path.lower().endswith(".obj"):
        return []
    folder = os.path.dirname(os.path.abspath(path))
    problems: list[tuple[str, str]] = []

    def usable(name: str) -> bool:
        if os.path.isabs(name):
            problems.append((name, "an absolute path"))
        elif not os.path.abspath(os.path.join(folder, name)).startswith(folder + os.sep):
            problems.append((name, "outside the mesh's folder"))
        elif not os.path.isfile(os.path.join(folder, name)):
            problems.append((name, "not found"))
        else:
            return True
        return False

    for mtl in _statements(path, "mtllib"):
        if usable(mtl):
            for texture in _statements(os.path.join(folder, mtl), "map_kd"):
                usable(texture.split()[-1] if texture.startswith("-") else texture)
    return problems


def _statements(path: str, key: str) -> list[str]:
    """The rest of each line of text file `path` whose first word is `key` (any case)."""
    try:
        with open(path, errors="replace") as f:
            lines = f.read(1 << 24).splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        words = line.strip().split(None, 1)
        if len(words) == 2 and words[0].lower() == key:
            out.append(words[1].strip())
    return out


def look_of(mesh: trimesh.Trimesh) -> MeshLook | None:
    """The MeshLook attached to a loaded mesh, or None (procedural meshes, no authored look)."""
    return getattr(mesh, "metadata", {}).get(LOOK_KEY)
