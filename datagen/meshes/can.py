"""Procedural cans: a revolved cylinder with a bottom chime, a necked top, a lid rim and a recessed lid."""

from __future__ import annotations

import numpy as np
import trimesh

from datagen.meshes.primitives import revolve_profile, smoothstep

ROWS = 40  # rows of the straight wall along y


def can_parts(rng: np.random.Generator) -> list[tuple[str, trimesh.Trimesh]]:
    """Parts [("can", mesh)] of a random can, radius 1, upright at y >= 0.

    Varies height (stubby to slim), neck height and taper, bottom dome, rim height and lid depth.
    """
    height = rng.uniform(2.6, 5.5)
    neck = rng.uniform(0.03, 0.08) * height
    neck_radius = rng.uniform(0.82, 0.92)
    chime = rng.uniform(0.05, 0.12)
    rim = rng.uniform(0.03, 0.06)
    lid_depth = rng.uniform(0.06, 0.15)
    wall_top = height - neck

    y = np.linspace(chime, height, ROWS)
    r = 1.0 - (1.0 - neck_radius) * smoothstep((y - wall_top) / neck)
    bottom = np.array([[0.0, chime * 0.8], [0.78, 0.0], [0.92, chime * 0.3]])
    top = np.array([
        [neck_radius - rim, height + rim * 0.5],
        [neck_radius - 2 * rim, height],
        [neck_radius - 2.5 * rim, height - lid_depth],
        [0.0, height - lid_depth],
    ])
    return [("can", revolve_profile(np.concatenate([bottom, np.stack([r, y], 1), top])))]
