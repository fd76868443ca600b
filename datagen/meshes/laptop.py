"""Procedural laptops: a base slab and a screen slab hinged along x at the back (-z) edge."""

from __future__ import annotations

import numpy as np
import trimesh

from datagen.meshes.primitives import rounded_box
from nocs.type_aliases import Array

OPENING_DEG = (90.0, 135.0)  # angle between the keyboard and the screen


def screen_rotation_x(opening_deg: float) -> Array:
    """(3, 3) rotation about x tilting a vertical screen back (toward -z) to the given opening."""
    a = -np.deg2rad(opening_deg - 90.0)
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def laptop_parts(rng: np.random.Generator, opening_deg: float | None = None) -> list[tuple[str, trimesh.Trimesh]]:
    """Parts [("base", mesh), ("screen", mesh)] of a random open laptop, width 1 along x.

    Base in the x-z plane on y >= 0, keyboard toward +z, hinge along x at the base's -z edge, the
    screen rising from it at `opening_deg` (default: uniform in OPENING_DEG) from the base.
    Varies depth, base and screen thickness, screen height and the opening.
    """
    if opening_deg is None:
        opening_deg = rng.uniform(*OPENING_DEG)
    width = 1.0
    depth = rng.uniform(0.62, 0.78) * width
    base_t = rng.uniform(0.025, 0.05) * width
    screen_t = rng.uniform(0.35, 0.6) * base_t
    screen_h = depth * rng.uniform(0.85, 1.02)
    edge = max(base_t, screen_t) * 0.2
    max_edge = 0.06 * width

    base = rounded_box([width, base_t, depth], min(edge, base_t * 0.45), max_edge, 0)
    base.apply_translation([0, base_t / 2, 0])
    screen = rounded_box([width * 0.995, screen_h, screen_t], min(edge, screen_t * 0.45), max_edge, 0)
    # vertical screen with its back face on the hinge line, then tilted back about the hinge
    screen.apply_translation([0, screen_h / 2, -screen_t / 2])
    transform = np.eye(4)
    transform[:3, :3] = screen_rotation_x(opening_deg)
    transform[:3, 3] = [0, base_t * 0.5 + screen_t, -depth / 2 + screen_t]
    screen.apply_transform(transform)
    return [("base", base), ("screen", screen)]
