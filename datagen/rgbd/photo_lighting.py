"""Lighting that makes objects sit in a photo: level and dominant direction estimated from it.

Estimate (per frame, deterministic): the mean luminance of the visible support plane, and the
direction in which the plane gets brighter, from a least-squares fit L = a + g . (x, z) over the
plane's pixels in the plane frame: a light above the table lights the side nearer to it more.
Sampling (with the scene's Generator): per scene, the split between ambient and one directional
light, its elevation and colour; per view, its azimuth (the estimate plus jitter, uniform when the
plane is evenly lit) and an overall level that maps the table's luminance to a mid-grey albedo.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from datagen.scene.description import Light
from nocs.pose import rotation_x, rotation_y
from nocs.type_aliases import Array

TYPICAL_ALBEDO = 0.5         # the plane's luminance is read as this albedo under the light level
MIN_RELATIVE_GRADIENT = 0.1  # brightness change across the plane's extent below this: no direction


@dataclass(frozen=True)
class PhotoLighting:
    luminance: float          # mean luminance of the plane's pixels, 0..1
    azimuth_rad: float | None  # towards the brighter side, in the plane frame (atan2(x, z)), or None


def estimate_photo_lighting(rgb: Array, region: Array, points_world_m: Array) -> PhotoLighting:
    """PhotoLighting from (H, W, 3) uint8 RGB, the plane's region (H, W) bool and its pixels'
    (N, 3) points in the plane frame (N = region.sum(), in row-major order)."""
    luminance = (rgb[region].astype(np.float64) @ [0.299, 0.587, 0.114]) / 255.0
    mean = float(luminance.mean())
    xz = points_world_m[:, [0, 2]]
    design = np.concatenate([np.ones((len(xz), 1)), xz - xz.mean(axis=0)], axis=1)
    coef, *_ = np.linalg.lstsq(design, luminance, rcond=None)
    gradient = coef[1:]
    spread = 2 * float(np.linalg.norm(xz.std(axis=0)))
    if np.linalg.norm(gradient) * spread < MIN_RELATIVE_GRADIENT * max(mean, 1e-3):
        return PhotoLighting(mean, None)
    return PhotoLighting(mean, float(np.arctan2(gradient[0], gradient[1])))


@dataclass(frozen=True)
class PhotoLightShape:
    """What a scene's views share: the ambient share of the light, the key light's elevation and
    colour (so an object keeps its baked shading from view to view; datagen.render.renderer)."""

    ambient_share: float
    elevation_rad: float
    color: tuple


def sample_light_shape(rng: np.random.Generator, cfg_rgbd: Mapping[str, Any]) -> PhotoLightShape:
    """The PhotoLightShape of one RGB-D scene."""
    return PhotoLightShape(float(rng.uniform(0.45, 0.7)),
                           float(np.deg2rad(rng.uniform(*cfg_rgbd["light_elevation_deg"]))),
                           tuple(float(c) for c in 1.0 - 0.1 * rng.random(3)))


def sample_view_light(rng: np.random.Generator, estimate: PhotoLighting,
                      cfg_rgbd: Mapping[str, Any]) -> tuple[float, float]:
    """(azimuth_rad, gain) of one view: the key light's azimuth (the estimate plus jitter, uniform
    when the plane is evenly lit) and the light level that maps the table's luminance to a
    mid-grey albedo (TYPICAL_ALBEDO), jittered by 10 %."""
    gain = float(np.clip(estimate.luminance / TYPICAL_ALBEDO, 0.25, 1.4)) * float(rng.uniform(0.9, 1.1))
    jitter = np.deg2rad(cfg_rgbd["light_azimuth_jitter_deg"])
    if estimate.azimuth_rad is None:
        return float(rng.uniform(0, 2 * np.pi)), gain
    return estimate.azimuth_rad + float(rng.uniform(-jitter, jitter)), gain


def photo_lights(shape: PhotoLightShape, azimuth_rad: float) -> tuple[tuple[Light], float]:
    """((directional Light,), ambient) in the plane frame (+y up), before the view's gain: the key
    light from `azimuth_rad` at the shape's elevation, carrying the non-ambient share."""
    pose = np.eye(4)
    # Directional lights shine along their local -z; after these rotations -z points down and away
    # from the light, whose direction (from the scene to the light) is (sin az cos el, sin el, cos az cos el).
    pose[:3, :3] = rotation_y(azimuth_rad) @ rotation_x(-shape.elevation_rad)
    light = Light("directional", shape.color, 1.0 - shape.ambient_share, pose)
    return (light,), shape.ambient_share
