"""Random materials for objects and the table, and procedural table textures."""

import colorsys

import cv2
import numpy as np

from datagen.meshes.looks import look_of
from datagen.scene import Material


def random_color(rng, saturation=(0.0, 0.9), value=(0.15, 0.95)):
    """-> (r, g, b) floats in [0, 1] from a random hue, saturation and value."""
    rgb = colorsys.hsv_to_rgb(rng.uniform(), rng.uniform(*saturation), rng.uniform(*value))
    return tuple(float(c) for c in rgb)


def sample_object_material(rng, banded=True):
    """A material for one object part: random colour, metallic, roughness, maybe colour bands."""
    bands = ()
    if banded and rng.uniform() < 0.5:
        n = int(rng.integers(1, 4))
        edges = np.sort(rng.uniform(-0.5, 0.5, size=2 * n))
        bands = tuple((float(edges[2 * i]), float(edges[2 * i + 1]), random_color(rng))
                      for i in range(n))
    return Material(base_color=random_color(rng) + (1.0,),
                    metallic=float(rng.uniform(0.0, 0.6) if rng.uniform() < 0.3 else 0.0),
                    roughness=float(rng.uniform(0.25, 0.95)), vertex_bands=bands)


MATERIAL_SOURCES = ("mesh", "random", "mixed")
NEUTRAL_GREY = (0.6, 0.6, 0.6, 1.0)  # 'mesh' source, a mesh without an authored look


def part_material(sampled, part, source):
    """The Material of one part under materials.source: 'random' -> `sampled`; 'mixed' -> the
    mesh's own look (datagen.meshes.looks) where it has one, else `sampled`; 'mesh' -> its own
    look, else plain neutral grey. Own looks keep the sampled metallic / roughness unless the
    file sets them. `sampled` is drawn in every case, so the choice never shifts other draws."""
    look = look_of(part) if source != "random" else None
    if look is None:
        if source == "mesh":
            return Material(NEUTRAL_GREY, 0.0, sampled.roughness)
        return sampled
    return Material(tuple(float(c) for c in look.base_color),
                    sampled.metallic if look.metallic is None else look.metallic,
                    sampled.roughness if look.roughness is None else look.roughness, from_mesh=True)


def vertex_colors(vertices, material):
    """(V, 3) part vertices (normalised frame) -> (V, 4) uint8 RGBA: white, or the material's bands.

    The renderer multiplies these with the base colour, so white keeps the base colour.
    """
    colors = np.full((len(vertices), 4), 255, dtype=np.uint8)
    for y_low, y_high, rgb in material.vertex_bands:
        inside = (vertices[:, 1] >= y_low) & (vertices[:, 1] <= y_high)
        colors[inside, :3] = np.round(np.asarray(rgb) * 255).astype(np.uint8)
    return colors


def table_texture(rng, size=256):
    """(size, size, 3) uint8 procedural table-top texture: wood grain, tiles, speckle or plain."""
    base = np.array(random_color(rng, value=(0.25, 0.9))) * 255
    other = np.array(random_color(rng, value=(0.2, 0.9))) * 255
    u, v = np.meshgrid(np.linspace(0, 1, size), np.linspace(0, 1, size))
    kind = rng.integers(4)
    if kind == 0:   # wood: warped sinusoidal grain
        warp = cv2.GaussianBlur(rng.standard_normal((size, size)).astype(np.float32), (0, 0), 12) * 40
        t = 0.5 + 0.5 * np.sin(2 * np.pi * (rng.uniform(6, 20) * v + warp))
    elif kind == 1:  # tiles / checker
        n = rng.integers(2, 9)
        t = ((np.floor(u * n) + np.floor(v * n)) % 2).astype(float)
    elif kind == 2:  # speckle
        t = cv2.GaussianBlur(rng.random((size, size)).astype(np.float32), (0, 0), rng.uniform(0.5, 3))
        t = (t - t.min()) / max(float(t.max() - t.min()), 1e-6)
    else:            # plain with faint noise
        t = 0.1 * rng.random((size, size))
    img = base * (1 - t[..., None]) + other * t[..., None]
    return np.clip(img, 0, 255).astype(np.uint8)


def sample_table_material(rng):
    """Material of the table top (the texture carries the colour)."""
    return Material(base_color=(1.0, 1.0, 1.0, 1.0), metallic=0.0,
                    roughness=float(rng.uniform(0.4, 1.0)))
