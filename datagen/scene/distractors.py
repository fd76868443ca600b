"""Distractor objects (class 0, ignored by labels): simple primitives normalised like NOCS models."""

from __future__ import annotations

import hashlib

import numpy as np
import trimesh

DISTRACTOR_SYNSET = "distractor"


def sample_distractor(rng: np.random.Generator) -> tuple[str, trimesh.Trimesh]:
    """-> (model_id, trimesh.Trimesh centred with box diagonal 1, base at y = -extent_y / 2).

    The model_id names the shape (its kind and a digest of its dimensions): one id, one mesh, so
    obj_models/ files written by different scenes or shards under that id agree.
    """
    kind = ("box", "sphere", "cylinder", "cone", "capsule")[int(rng.integers(5))]
    dims = rng.uniform(0.3, 1.0, size=3)
    if kind == "box":
        mesh = trimesh.creation.box(extents=dims)
    elif kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
        mesh.apply_scale(dims)
    elif kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=0.5 * dims[0], height=dims[1], sections=24)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    elif kind == "cone":
        mesh = trimesh.creation.cone(radius=0.5 * dims[0], height=dims[1], sections=24)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    else:
        mesh = trimesh.creation.capsule(height=dims[1], radius=0.3 * dims[0], count=[12, 12])
    lo, hi = mesh.bounds
    mesh.apply_translation(-(lo + hi) / 2)
    mesh.apply_scale(1.0 / np.linalg.norm(hi - lo))
    digest = hashlib.sha1(kind.encode() + np.asarray(dims, np.float64).tobytes()).hexdigest()[:12]
    return f"{kind}-{digest}", mesh
