"""Procedural cameras: rounded body, stepped revolved lens along +z, viewfinder bump, shutter button, grip."""

from __future__ import annotations

import numpy as np
import trimesh

from datagen.meshes.primitives import revolve_profile, rounded_box

Y_TO_Z = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)  # +y -> +z


def _lens(rng: np.random.Generator, radius: float, length: float) -> trimesh.Trimesh:
    """Revolved lens about +y from y = 0 to `length`: barrel, focus ring, front ring, recessed glass."""
    rows = np.linspace(0.0, 1.0, 24)
    ring_at = rng.uniform(0.3, 0.6)
    steps = np.where(np.abs(rows - ring_at) < 0.12, 1.08, 1.0)
    steps = np.where(rows > 0.9, rng.uniform(1.0, 1.12), steps)
    r = radius * steps
    y = rows * length
    recess = length - 0.1 * radius
    glass = np.array([[r[-1] * 0.8, length], [r[-1] * 0.7, recess], [0.0, recess]])
    return revolve_profile(np.concatenate([[[0.0, 0.0]], np.stack([r, y], 1), glass]))


def camera_parts(rng: np.random.Generator) -> list[tuple[str, trimesh.Trimesh]]:
    """Parts [("body", ...), ("lens", ...), ("viewfinder", ...)?, ("button", ...), ("grip", ...)?].

    Body width 1 along x, top at +y, the lens looking along +z from the body's front face.
    Varies the body's proportions and rounding, the lens radius, length and x offset, the presence
    of a viewfinder (DSLR-like) and of a grip, and where the button sits.
    """
    width = 1.0
    height = rng.uniform(0.5, 0.8)
    depth = rng.uniform(0.25, 0.5)
    rounding = rng.uniform(0.05, 0.3) * depth
    max_edge = 0.08
    body = rounded_box([width, height, depth], rounding, max_edge, 1 if rng.random() < 0.6 else 0)
    parts = [("body", body)]

    lens_r = height * rng.uniform(0.25, 0.38)
    lens_len = rng.uniform(0.2, 0.9) * depth + lens_r * 0.3
    lens_x = rng.uniform(-0.15, 0.15) * width
    lens_y = rng.uniform(-0.08, 0.02) * height
    lens = _lens(rng, lens_r, lens_len + 0.1 * depth)
    lens.apply_transform(Y_TO_Z)
    lens.apply_translation([lens_x, lens_y, depth / 2 - 0.1 * depth])
    parts.append(("lens", lens))

    if rng.random() < 0.6:
        vf = np.array([rng.uniform(0.2, 0.35), rng.uniform(0.12, 0.25) * height + 0.05, depth * 0.6])
        viewfinder = rounded_box(vf, vf.min() * 0.2, max_edge, 0)
        viewfinder.apply_translation([lens_x, height / 2 + vf[1] / 2 - 0.05, 0.0])
        parts.append(("viewfinder", viewfinder))

    button_r = rng.uniform(0.035, 0.06)
    button_h = rng.uniform(0.02, 0.04)
    by = np.array([height / 2 - 0.02, height / 2 + button_h])
    button = revolve_profile(np.array([[0, by[0]], [button_r, by[0]], [button_r, by[1]], [0, by[1]]]), 24)
    button.apply_translation([-width * rng.uniform(0.28, 0.38), 0, depth * rng.uniform(-0.1, 0.2)])
    parts.append(("button", button))

    if rng.random() < 0.5:
        grip = np.array([rng.uniform(0.14, 0.22), height * 0.9, depth * 0.3 + 0.05])
        grip_mesh = rounded_box(grip, grip.min() * 0.3, max_edge, 1)
        grip_mesh.apply_translation([-width / 2 + grip[0] / 2 + 0.02, -height * 0.03,
                                     depth / 2 + grip[2] / 2 - 0.06])
        parts.append(("grip", grip_mesh))
    return parts
