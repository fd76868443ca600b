"""Procedural bottles: a revolved body (bevelled foot, bulge, shoulder, neck, lip) and an optional cap."""

from __future__ import annotations

import numpy as np
import trimesh

from datagen.meshes.primitives import revolve_profile, smoothstep

ROWS = 48  # profile rows along y of the body


def bottle_parts(rng: np.random.Generator) -> list[tuple[str, trimesh.Trimesh]]:
    """Parts [("body", mesh), ("cap", mesh)?] of a random bottle, height 1, upright at y >= 0.

    Varies body radius, body and shoulder heights, bulge, neck radius and length, lip and cap.
    """
    radius = rng.uniform(0.12, 0.22)
    body_top = rng.uniform(0.45, 0.68)
    shoulder = rng.uniform(0.08, 0.22)
    neck_radius = radius * rng.uniform(0.22, 0.45)
    bulge = rng.uniform(-0.06, 0.08)
    base_bevel = rng.uniform(0.01, 0.03)
    has_cap = rng.random() < 0.7
    cap_height = rng.uniform(0.04, 0.08)
    neck_top = 1.0 - cap_height * 0.6 if has_cap else 1.0

    y = np.linspace(0.0, neck_top, ROWS)
    body = radius * (1 + bulge * np.sin(np.pi * np.clip(y / body_top, 0, 1)))
    shoulder_t = smoothstep((y - body_top) / shoulder)
    r = body + (neck_radius - body) * shoulder_t
    r = r * (1 - 0.08 * smoothstep(1 - y / base_bevel))  # bevelled foot
    if not has_cap:  # lip ring at the mouth
        r = r * (1 + 0.12 * smoothstep((y - (neck_top - 0.03)) / 0.015))
    parts = [("body", revolve_profile(np.concatenate([[[0, 0]], np.stack([r, y], 1), [[0, neck_top]]])))]
    if has_cap:
        cap_r = neck_radius * rng.uniform(1.08, 1.25)
        cy = np.linspace(neck_top - cap_height * 0.4, neck_top + cap_height * 0.6, 8)
        cr = np.full_like(cy, cap_r)
        cr[-1] *= 0.9
        profile = np.concatenate([[[0, cy[0]]], np.stack([cr, cy], 1), [[0, cy[-1]]]])
        parts.append(("cap", revolve_profile(profile)))
    return parts
