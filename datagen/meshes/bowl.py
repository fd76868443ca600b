"""Procedural bowls: hollow revolved vessels with a foot, a curved wall of random thickness, a rounded rim."""

from __future__ import annotations

import numpy as np
import trimesh

from datagen.meshes.primitives import hollow_profile, revolve_profile

ROWS = 40  # rows of the outer wall along y


def bowl_parts(rng: np.random.Generator) -> list[tuple[str, trimesh.Trimesh]]:
    """Parts [("bowl", mesh)] of a random bowl, rim radius 1, upright at y >= 0.

    Varies height, foot radius and height, wall curvature (from conical to round) and thickness.
    """
    height = rng.uniform(0.5, 0.9)
    foot_radius = rng.uniform(0.3, 0.55)
    foot_height = rng.uniform(0.0, 0.06) * height
    curvature = rng.uniform(0.5, 1.0)  # exponent of the wall curve: low = round, 1 = conical
    wall = rng.uniform(0.03, 0.07)
    bottom = foot_height + wall * rng.uniform(1.0, 1.5)

    s = np.linspace(0.0, 1.0, ROWS)
    y = foot_height + s * (height - foot_height)
    r = foot_radius + (1.0 - foot_radius) * np.sin(np.pi / 2 * s) ** curvature
    outer = np.stack([r, y], 1)
    if foot_height > 0:
        foot = np.array([[foot_radius * 0.92, 0.0], [foot_radius * 0.96, foot_height * 0.5]])
        outer = np.concatenate([foot, outer])
    else:
        outer[0, 0] *= 0.95
    return [("bowl", revolve_profile(hollow_profile(outer, wall, bottom)))]
