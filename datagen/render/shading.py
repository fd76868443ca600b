"""View-independent lighting baked into vertex colours (the fast default shading).

On a CPU rasteriser the per-pixel PBR shader dominates the frame time; the diffuse (Lambert)
part of the lighting does not depend on the viewpoint, so it is computed once per scene here and
the views are rendered unlit ("flat") with these colours, anti-aliased as usual.
colour = albedo * (ambient + sum_k I_k max(0, n . l_k) / max(1, r_k^2)), clipped to [0, 1],
with r_k the distance to a point light in metres (directional lights: r_k = 1).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from datagen.scene.description import Light
from nocs.type_aliases import Array


def light_irradiance(points_world: Array, normals_world: Array, lights: Iterable[Light], ambient: float) -> Array:
    """(V, 3) points and unit normals (world) -> (V, 3) RGB irradiance factors >= 0."""
    total = np.full((len(points_world), 3), float(ambient))
    for light in lights:
        if light.kind == "directional":
            to_light = np.broadcast_to(light.pose_world[:3, 2], points_world.shape)  # shines along -z
            falloff = np.ones(len(points_world))
        else:
            delta = light.pose_world[:3, 3] - points_world
            r2 = np.einsum("ij,ij->i", delta, delta)
            to_light = delta / np.sqrt(np.maximum(r2, 1e-12))[:, None]
            falloff = 1.0 / np.maximum(r2, 1.0)
        lambert = np.clip(np.einsum("ij,ij->i", normals_world, to_light), 0.0, None)
        total += (light.intensity * lambert * falloff)[:, None] * np.asarray(light.color)[None, :]
    return total


def baked_colors(albedo_rgb: Array, irradiance: Array) -> Array:
    """(V, 3) albedo in [0, 1] and irradiance -> (V, 4) uint8 RGBA vertex colours."""
    rgb = np.clip(albedo_rgb * irradiance, 0.0, 1.0)
    return np.concatenate([np.rint(rgb * 255), np.full((len(rgb), 1), 255)], axis=1).astype(np.uint8)
