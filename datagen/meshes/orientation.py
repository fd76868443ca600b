"""A user's mesh as it was authored: which axis is up (y or z) and which unit its coordinates are in.

Up axis. The NOCS frame has +y up; robotics and BOP-style sets are mostly authored +z up. `auto`
looks at the mesh (file frame) and decides, in this order:
1. round about exactly one of y and z (bottles, cans, bowls): the cross-section perpendicular to
   that axis is as wide in every direction (min / max width over 12 directions >= ROUND, the other
   axis below NOT_ROUND; a square cross-section is 0.71, a 16-gon 0.98): that axis is up;
2. a flat base (mugs, laptops): along one axis, the area of faces facing down (within 15 deg) in
   the bottom 3 % less that facing up in the top 3 % is >= 2 % of the surface and BASE_RATIO times
   that of the other axis (a box's equal faces cancel): that axis;
3. otherwise y, the NOCS convention, reported as a guess (a box-like object has a flat face on
   every side; say `up_axis: z` for such a folder).
A z-up mesh is turned y-up by a rotation about x: (x, y, z) -> (x, z, -y).

Units. `m`, `cm` or `mm` give the model its true size (the pose scale is the box diagonal in
metres); `auto` takes the unit in which the diagonal is a plausible size for the category
(datagen.meshes.scale's range, halved and doubled), a unit diagonal (ShapeNet's, CAMERA's
obj_models) as normalised, and for anything else samples a size as for procedural models.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from nocs.categories import NOCS, CategoryTable
from nocs.type_aliases import ArrayLike
from datagen.config import UNITS, UNITS_M, UP_AXES

ROUND, NOT_ROUND, BASE_MIN, BASE_RATIO = 0.9, 0.85, 0.02, 4.0
_AXIS = {"y": 1, "z": 2}
Z_UP_TO_Y_UP = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # (x, y, z) -> (x, z, -y)


@dataclass(frozen=True)
class Decision:
    """What was assumed for one mesh: value ('y' | 'z', or metres per unit / None = sampled size),
    why, and whether it was a guess."""

    value: Any
    why: str
    guessed: bool = False


def turn_y_up(mesh: trimesh.Trimesh, up_axis: str) -> trimesh.Trimesh:
    """Rotate a Trimesh in place so that its up axis ('y' or 'z') becomes +y; returns it."""
    if up_axis == "z":
        mesh.vertices = np.asarray(mesh.vertices) @ Z_UP_TO_Y_UP.T
    return mesh


def roundness(vertices: ArrayLike, axis: int) -> float:
    """min / max width of the vertices projected on the plane perpendicular to axis (1 or 2),
    over 12 directions 15 deg apart (1 = round)."""
    plane = np.asarray(vertices)[:, [a for a in range(3) if a != axis]]
    angles = np.deg2rad(np.arange(0, 180, 15))
    directions = np.stack([np.cos(angles), np.sin(angles)])
    projected = plane @ directions
    widths = projected.max(0) - projected.min(0)
    return float(widths.min() / max(widths.max(), 1e-300))


def _end_area_fraction(mesh: trimesh.Trimesh, axis: int, sign: int) -> float:
    """Fraction of the surface area in faces facing `sign` (-1 down, +1 up) along `axis` within
    15 deg whose centres lie in the last 3 % of the mesh's extent that way."""
    normals, areas = np.asarray(mesh.face_normals), np.asarray(mesh.area_faces)
    centres = sign * np.asarray(mesh.triangles_center)[:, axis]
    vertices = sign * np.asarray(mesh.vertices)[:, axis]
    low, high = vertices.min(), vertices.max()
    facing = (sign * normals[:, axis] > np.cos(np.deg2rad(15))) & (centres >= high - 0.03 * (high - low))
    return float(areas[facing].sum() / max(areas.sum(), 1e-300))


def base_evidence(mesh: trimesh.Trimesh, axis: int) -> float:
    """How much more flat surface the mesh has at its bottom than at its top along `axis` (area
    fractions: the flat base of a mug or laptop counts, a box's equal faces cancel)."""
    return _end_area_fraction(mesh, axis, -1) - _end_area_fraction(mesh, axis, +1)


def decide_up_axis(mesh: trimesh.Trimesh, setting: str) -> Decision:
    """Decision('y' | 'z', why, guessed) for a Trimesh in its file frame and a setting y|z|auto."""
    if setting != "auto":
        return Decision(setting, "set")
    v = np.asarray(mesh.vertices)
    rounds = {a: roundness(v, i) for a, i in _AXIS.items()}
    for a, b in (("y", "z"), ("z", "y")):
        if rounds[a] >= ROUND and rounds[b] < NOT_ROUND:
            return Decision(a, f"auto: round about {a}")
    bases = {a: base_evidence(mesh, i) for a, i in _AXIS.items()}
    for a, b in (("y", "z"), ("z", "y")):
        if bases[a] >= BASE_MIN and bases[a] >= BASE_RATIO * max(bases[b], 0.0):
            return Decision(a, f"auto: flat base on {a}")
    return Decision("y", "auto: neither round nor a flat base tells y from z, took y", True)


def decide_units(diagonal: float, class_id: int, setting: str, normalised_layout: bool = False,
                 table: CategoryTable = NOCS) -> Decision:
    """Decision(metres per file unit, or None = sample a size, why, guessed) for a model whose
    box diagonal is `diagonal` file units."""
    if setting != "auto":
        return Decision(UNITS_M[setting], f"{setting} (set)")
    if normalised_layout or abs(diagonal - 1.0) < 1e-3:
        return Decision(None, "normalised (auto: unit diagonal), size sampled")
    category = table.by_id(class_id)
    low, high = category.diagonal_range_m
    for unit, metres in UNITS_M.items():
        if low / 2 <= diagonal * metres <= 2 * high:
            return Decision(metres, f"{unit} (auto: a plausible {category.name} size in {unit})")
    return Decision(None, f"unknown (auto: no plausible {category.name} size in m, cm or mm), "
                          "size sampled", True)
