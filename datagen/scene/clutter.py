"""Varied distractor shapes for cluttered scenes (`clutter.shapes: varied`): boxes, cylinders,
tori, extruded random polygons, random convex hulls, thin and flat things, smoothly deformed
primitives and look-alikes of the categories' shapes (can, bottle, bowl, mug body, camera-like
box with a lens, a closed laptop-like slab). Distractors are class 0: no label, mask ids only.

Each sampler takes a numpy Generator and returns (model_id, trimesh.Trimesh) normalised as
datagen.scene.distractors does (centred, box diagonal 1); the model_id names the kind and a digest
of the vertices, so one id is one mesh across scenes and shards.
"""

from __future__ import annotations

from collections.abc import Sequence

import hashlib

import numpy as np
import trimesh

from nocs.pose import rotation_x
from nocs.type_aliases import Array

CLUTTER_KINDS = ("box", "cylinder", "torus", "extrusion", "hull", "flat", "stick", "deformed",
                 "lookalike")
LOOKALIKES = ("can", "bottle", "bowl", "mug_body", "camera_box", "laptop_slab")


def _upright(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """trimesh's creation puts the axis of revolution along z; datagen stands objects on +y."""
    return mesh.apply_transform(np.r_[np.c_[rotation_x(-np.pi / 2), np.zeros(3)], [[0, 0, 0, 1]]])


def _revolved(profile_rh: Sequence[Sequence[float]] | Array, sections: int = 32) -> trimesh.Trimesh:
    """Closed solid of revolution about y of a profile (N, 2) of (radius, height) points."""
    return _upright(trimesh.creation.revolve(np.asarray(profile_rh, float), sections=sections))


def _box(rng: np.random.Generator) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=rng.uniform(0.2, 1.0, 3))


def _cylinder(rng: np.random.Generator) -> trimesh.Trimesh:
    radius, height = rng.uniform(0.1, 0.6), rng.uniform(0.1, 1.0)
    return _upright(trimesh.creation.cylinder(radius=radius, height=height, sections=int(rng.integers(6, 33))))


def _torus(rng: np.random.Generator) -> trimesh.Trimesh:
    major = rng.uniform(0.3, 0.5)
    minor = major * rng.uniform(0.1, 0.5)
    mesh = trimesh.creation.torus(major_radius=major, minor_radius=minor, major_sections=32, minor_sections=12)
    if rng.uniform() < 0.5:  # standing up (a wheel) or lying flat (a ring)
        mesh = _upright(mesh)
    return mesh


def _extrusion(rng: np.random.Generator) -> trimesh.Trimesh:
    """A random star-shaped polygon (fan-triangulated from its centre) extruded along y."""
    n = int(rng.integers(3, 12))
    angles = np.sort(rng.uniform(0, 2 * np.pi, n)) if n > 3 else np.linspace(0, 2 * np.pi, n, endpoint=False)
    radii = rng.uniform(0.3, 1.0, n)
    ring = np.stack([radii * np.cos(angles), radii * np.sin(angles)], 1)
    vertices = np.vstack([[0.0, 0.0], ring])
    faces = np.array([[0, 1 + i, 1 + (i + 1) % n] for i in range(n)])
    return _upright(trimesh.creation.extrude_triangulation(vertices, faces, height=rng.uniform(0.1, 1.5)))


def _hull(rng: np.random.Generator) -> trimesh.Trimesh:
    points = rng.normal(size=(int(rng.integers(8, 40)), 3)) * rng.uniform(0.3, 1.0, 3)
    return trimesh.convex.convex_hull(points)


def _flat(rng: np.random.Generator) -> trimesh.Trimesh:
    """Plates, books, boards, cards: one side under a tenth of the others."""
    side = rng.uniform(0.4, 1.0, 2)
    if rng.uniform() < 0.5:
        return trimesh.creation.box(extents=[side[0], rng.uniform(0.01, 0.08), side[1]])
    return _upright(trimesh.creation.cylinder(radius=0.5 * side[0], height=rng.uniform(0.01, 0.06), sections=32))


def _stick(rng: np.random.Generator) -> trimesh.Trimesh:
    """Pens, rods, sticks: long and thin, lying or standing."""
    length, width = rng.uniform(0.8, 1.0), rng.uniform(0.02, 0.1)
    mesh = trimesh.creation.cylinder(radius=width, height=length, sections=12) if rng.uniform() < 0.5 \
        else trimesh.creation.box(extents=[width, width, length])
    return mesh if rng.uniform() < 0.6 else _upright(mesh)   # along z: lying on the table


def _deformed(rng: np.random.Generator) -> trimesh.Trimesh:
    """A subdivided box or sphere with a smooth random displacement of its vertices."""
    mesh = trimesh.creation.icosphere(subdivisions=3) if rng.uniform() < 0.5 \
        else trimesh.creation.box(extents=rng.uniform(0.4, 1.0, 3)).subdivide().subdivide().subdivide()
    v = np.asarray(mesh.vertices, float)
    freq, phase, amp = rng.uniform(1.0, 4.0, (3, 3)), rng.uniform(0, 2 * np.pi, 3), rng.uniform(0.05, 0.25, 3)
    v = v * rng.uniform(0.5, 1.0, 3) + amp * np.sin(v @ freq + phase)
    return trimesh.Trimesh(v, mesh.faces, process=False)


def _lookalike(rng: np.random.Generator) -> trimesh.Trimesh:
    """A class-0 shape close to a category's shape (its size comes from the distractor scale)."""
    kind = LOOKALIKES[int(rng.integers(len(LOOKALIKES)))]
    r, h = rng.uniform(0.3, 0.5), rng.uniform(0.8, 1.6)
    if kind == "can":
        mesh = trimesh.creation.cylinder(radius=r, height=h, sections=32)
        mesh = _upright(mesh)
    elif kind == "bottle":
        neck = r * rng.uniform(0.25, 0.45)
        shoulder = h * rng.uniform(0.5, 0.7)
        mesh = _revolved([[0, 0], [r, 0], [r, shoulder], [neck, shoulder + 0.25 * h], [neck, 1.3 * h], [0, 1.3 * h]])
    elif kind == "bowl":
        depth, wall = rng.uniform(0.3, 0.6), rng.uniform(0.03, 0.08)
        t = np.linspace(0, np.pi / 2, 10)
        outer = np.stack([np.sin(t), depth * (1 - np.cos(t))], 1)
        inner = np.stack([np.sin(t[::-1]) * (1 - wall), depth * (1 - np.cos(t[::-1])) + wall], 1)
        mesh = _revolved(np.vstack([[0, 0], outer[1:], inner, [0, wall]]))
    elif kind == "mug_body":  # an open cup without its handle
        wall = r * rng.uniform(0.08, 0.15)
        mesh = _revolved([[0, 0], [r, 0], [r, h], [r - wall, h], [r - wall, wall], [0, wall]])
    elif kind == "camera_box":
        body = trimesh.creation.box(extents=[1.0, rng.uniform(0.55, 0.8), rng.uniform(0.3, 0.5)])
        lens = trimesh.creation.cylinder(radius=rng.uniform(0.15, 0.28), height=rng.uniform(0.2, 0.6), sections=24)
        lens.apply_translation([rng.uniform(-0.15, 0.15), 0, body.extents[2] / 2 + lens.extents[2] / 2 - 0.01])
        mesh = trimesh.util.concatenate([body, lens])
    else:  # laptop_slab: a closed laptop
        mesh = trimesh.creation.box(extents=[1.0, rng.uniform(0.03, 0.07), rng.uniform(0.6, 0.75)])
    return mesh


SAMPLERS = {"box": _box, "cylinder": _cylinder, "torus": _torus, "extrusion": _extrusion, "hull": _hull,
            "flat": _flat, "stick": _stick, "deformed": _deformed, "lookalike": _lookalike}


def normalised(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh centred on its box centre and scaled to box diagonal 1 (a new Trimesh)."""
    mesh = trimesh.Trimesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces), process=False)
    if mesh.volume < 0:  # faces wound inwards (a revolved profile drawn the other way)
        mesh.invert()
    lo, hi = mesh.bounds
    mesh.apply_translation(-(lo + hi) / 2)
    mesh.apply_scale(1.0 / np.linalg.norm(hi - lo))
    return mesh


def sample_clutter_shape(rng: np.random.Generator, kinds: Sequence[str] = CLUTTER_KINDS) -> tuple[str, trimesh.Trimesh]:
    """-> (model_id, trimesh.Trimesh centred with box diagonal 1) of a kind drawn from `kinds`."""
    kind = kinds[int(rng.integers(len(kinds)))]
    mesh = normalised(SAMPLERS[kind](rng))
    digest = hashlib.sha1(kind.encode() + np.asarray(mesh.vertices, np.float64).tobytes()).hexdigest()[:12]
    return f"{kind}-{digest}", mesh
