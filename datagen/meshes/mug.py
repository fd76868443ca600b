"""Procedural mugs: a hollow revolved body and a handle, a tube swept along a half-ellipse on the +x side."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from datagen.meshes.primitives import hollow_profile, revolve_profile, sweep_tube
from nocs.type_aliases import Array

ROWS = 40  # rows of the outer wall along y
HANDLE_ROWS = 32  # rings along the handle's path


def _outer_radius(y: Array, height: float, radius: float, taper: float, bulge: float) -> Array:
    """Outer wall radius at heights y (array), the body's own axis."""
    s = y / height
    return radius * (1 + taper * (s - 0.5) + bulge * np.sin(np.pi * s))


def _handle_roots(ends_y: Array, section_in: float, section_out: float, wall: float,
                  profile: Sequence[float]) -> list[float] | None:
    """x of the handle's two flat end caps, inside the wall over the caps' extent, or None if none fits.

    A cap at x = root spans y +- section_in and z +- section_out; it is hidden when every point of
    it lies between the inner wall (radius outer - wall) and the outer wall.
    """
    roots = []
    for y in ends_y:
        outer = _outer_radius(np.linspace(y - section_in, y + section_in, 9), *profile)
        low = outer.max() - wall  # the cap's nearest point (z = 0) must stay outside the inner wall
        high = np.sqrt(outer.min() ** 2 - section_out ** 2)  # its corners inside the outer wall
        if high - low < 0.2 * wall:
            return None
        roots.append((low + high) / 2)
    return roots


def mug_parts(rng: np.random.Generator) -> list[tuple[str, trimesh.Trimesh]]:
    """Parts [("body", mesh), ("handle", mesh)] of a random mug, height 1, upright at y >= 0.

    The body's axis is the y axis; the handle lies in the x-y plane at +x, its ends sunk into the
    wall. Varies radius, taper, bulge, wall and floor thickness, handle span, reach and section.
    """
    height = 1.0
    radius = rng.uniform(0.32, 0.5)
    taper = rng.uniform(-0.15, 0.2)
    bulge = rng.uniform(-0.05, 0.08)
    wall = radius * rng.uniform(0.07, 0.12)
    bottom = rng.uniform(0.05, 0.1)

    y = np.linspace(0.0, height, ROWS)
    outer = np.stack([_outer_radius(y, height, radius, taper, bulge), y], 1)
    outer[0, 0] *= 0.95  # bevelled foot
    body = revolve_profile(hollow_profile(outer, wall, bottom))

    span = rng.uniform(0.45, 0.7) * height
    centre_y = rng.uniform(0.45, 0.55) * height
    centre_y = np.clip(centre_y, span / 2 + 0.12, height - span / 2 - 0.12)
    reach = rng.uniform(0.25, 0.45) * span
    section_in = rng.uniform(0.035, 0.06) * height
    section_out = section_in * rng.uniform(0.8, 1.5)
    ends = np.array([centre_y - span / 2, centre_y + span / 2])
    profile = (height, radius, taper, bulge)
    roots = None
    while roots is None:  # thin the handle until both ends sit inside the wall
        roots = _handle_roots(ends, section_in, section_out, wall, profile)
        if roots is None:
            section_in, section_out = section_in * 0.9, section_out * 0.9
    t = np.linspace(-np.pi / 2, np.pi / 2, HANDLE_ROWS)
    root = roots[0] + (roots[1] - roots[0]) * (1 + np.sin(t)) / 2
    far_x = _outer_radius(ends, *profile).max() + reach
    path = np.stack([root + (far_x - root) * np.cos(t), centre_y + span / 2 * np.sin(t), np.zeros_like(t)], 1)
    handle = sweep_tube(path, section_in, section_out, plane_normal=(0, 0, 1))
    return [("body", body), ("handle", handle)]
