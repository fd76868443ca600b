"""Random materials for objects and the table, procedural table textures, and the patterns
(labels, stripes, checks, dots) that may be wrapped around procedural objects."""

from __future__ import annotations

import colorsys
import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from datagen.config import MATERIAL_SOURCES, PATTERNS
from datagen.meshes.looks import look_of
from datagen.scene.description import Material
from datagen.scene.photo_sets import TRAINING_PHOTOS, photo_crop
from nocs.type_aliases import Array

if TYPE_CHECKING:
    import trimesh


def random_color(rng: np.random.Generator, saturation: tuple[float, float] = (0.0, 0.9),
                 value: tuple[float, float] = (0.15, 0.95)) -> tuple[float, ...]:
    """-> (r, g, b) floats in [0, 1] from a random hue, saturation and value."""
    rgb = colorsys.hsv_to_rgb(rng.uniform(), rng.uniform(*saturation), rng.uniform(*value))
    return tuple(float(c) for c in rgb)


def sample_object_material(rng: np.random.Generator, banded: bool = True) -> Material:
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


NEUTRAL_GREY = (0.6, 0.6, 0.6, 1.0)  # 'mesh' source, a mesh without an authored look


def part_material(sampled: Material, part: trimesh.Trimesh, source: str) -> Material:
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


PATTERN_TEXTURE_PX = 256


def sample_pattern(rng: np.random.Generator, cfg_materials: dict[str, Any], part_name: str) -> tuple[()] | tuple[str, int]:
    """() or (kind, seed): a pattern for one random-material part of a category object, drawn with
    probability materials.pattern_probability among materials.patterns (mug handles: none).
    Draws nothing when the probability is 0, so the default leaves every other draw as it was."""
    probability = float(cfg_materials["pattern_probability"])
    if probability <= 0:
        return ()
    hit, kind, seed = rng.uniform() < probability, rng.choice(cfg_materials["patterns"]), rng.integers(2**31)
    return (str(kind), int(seed)) if hit and part_name != "handle" else ()


def sample_distractor_pattern(rng: np.random.Generator, cfg_materials: dict[str, Any]) -> tuple[()] | tuple[str, int]:
    """() or (kind, seed): a pattern (or 'photo': a crop of a training photo) for one distractor
    part, drawn with probability materials.distractor_pattern_probability among
    materials.distractor_patterns. Draws nothing when the probability is 0 (the default)."""
    probability = float(cfg_materials["distractor_pattern_probability"])
    if probability <= 0:
        return ()
    hit = rng.uniform() < probability
    kind, seed = rng.choice(cfg_materials["distractor_patterns"]), rng.integers(2**31)
    return (str(kind), int(seed)) if hit else ()


def pattern_texture(pattern: tuple[str, int], base_rgb: Sequence[float]) -> Array:
    """(PATTERN_TEXTURE_PX, PATTERN_TEXTURE_PX, 3) uint8 texture of a pattern (kind, seed) over the
    part's base colour: u runs around the object, v from its base (row -1) to its top (row 0).
    Kind 'photo': a crop of one of the training photos (datagen.scene.photo_sets), no base colour."""
    kind, seed = pattern
    rng = np.random.default_rng(seed)
    n = PATTERN_TEXTURE_PX
    if kind == "photo":
        return photo_crop(rng, TRAINING_PHOTOS, n, n)
    base = np.asarray(base_rgb[:3], float) * 255
    ink, paper = np.array(random_color(rng)) * 255, np.array(random_color(rng, value=(0.6, 1.0))) * 255
    v, u = np.mgrid[0:n, 0:n] / n
    if kind == "label":      # a band of paper around the body, with lines of 'text' and a stripe
        low, high = sorted(rng.uniform(0.2, 0.8, 2))
        high = max(high, low + 0.2)
        band = (v >= low) & (v <= high)
        rows = np.floor((v - low) / (high - low) * rng.integers(4, 9))
        text = band & (np.sin(2 * np.pi * (u * rng.integers(20, 60) + rows * 0.37)) > 0.3) & (rows % 2 == 1)
        stripe = band & (np.abs(v - (low + high) / 2) < 0.02)
        image = np.where(band[..., None], paper, base)
        image = np.where((text | stripe)[..., None], ink, image)
    elif kind == "stripes":  # stripes around, along or across the body
        angle = rng.choice([0.0, 0.5, 1.0]) * np.pi / 2
        phase = (np.cos(angle) * v + np.sin(angle) * u) * rng.integers(3, 12)
        image = np.where((phase % 1 < rng.uniform(0.3, 0.7))[..., None], ink, base)
    elif kind == "checks":
        cells = rng.integers(4, 16)
        image = np.where(((np.floor(u * cells) + np.floor(v * cells)) % 2 == 1)[..., None], ink, base)
    else:                    # dots on a grid
        cells = rng.integers(6, 20)
        du, dv = (u * cells) % 1 - 0.5, (v * cells) % 1 - 0.5
        image = np.where((du ** 2 + dv ** 2 < rng.uniform(0.04, 0.16))[..., None], ink, base)
    return np.clip(image, 0, 255).astype(np.uint8)


def cylindrical_uv(vertices: Array) -> Array:
    """(V, 3) normalised part vertices -> (V, 2) uv: u the angle about the y axis (0..1), v the
    height (0 at the bottom, 1 at the top), as a label is wrapped around a bottle."""
    vertices = np.asarray(vertices, float)
    u = (np.arctan2(vertices[:, 2], vertices[:, 0]) / (2 * np.pi)) % 1.0
    low, high = vertices[:, 1].min(), vertices[:, 1].max()
    return np.stack([u, (vertices[:, 1] - low) / max(high - low, 1e-12)], axis=1)


def wrapped_uv(vertices: Array, faces: Array) -> tuple[Array, Array, Array]:
    """cylindrical_uv without a seam: faces across u = 0 / 1 get copies of their vertices at u + 1
    (the texture repeats). -> (source vertex index (V',), uv (V', 2), faces (F, 3) into V')."""
    uv, faces = cylindrical_uv(vertices), np.asarray(faces)
    u = uv[faces, 0]
    low = ((u.max(1) - u.min(1)) > 0.5)[:, None] & (u < 0.5)
    copied = np.unique(faces[low])
    remap = np.full(len(uv), -1)
    remap[copied] = len(uv) + np.arange(len(copied))
    out = faces.copy()
    out[low] = remap[faces[low]]
    return (np.concatenate([np.arange(len(uv)), copied]),
            np.concatenate([uv, uv[copied] + [1.0, 0.0]]), out)


def object_materials(rng: np.random.Generator, parts: Sequence[tuple[str, trimesh.Trimesh]], class_id: int,
                     cfg_materials: dict[str, Any]) -> tuple[Material, ...]:
    """One Material per (name, Trimesh) part of an object: sampled, then its mesh's own look per
    materials.source (part_material), then maybe a pattern (random materials; category objects:
    sample_pattern, distractors: sample_distractor_pattern; the pattern replaces the colour bands)."""
    out = []
    for name, mesh in parts:
        material = part_material(sample_object_material(rng), mesh, cfg_materials["source"])
        pattern = (sample_pattern(rng, cfg_materials, name) if class_id > 0
                   else sample_distractor_pattern(rng, cfg_materials))
        if pattern and not material.from_mesh:
            material = dataclasses.replace(material, vertex_bands=(), pattern=pattern)
        out.append(material)
    return tuple(out)


def vertex_colors(vertices: Array, material: Material) -> Array:
    """(V, 3) part vertices (normalised frame) -> (V, 4) uint8 RGBA: white, or the material's bands.

    The renderer multiplies these with the base colour, so white keeps the base colour.
    """
    colors = np.full((len(vertices), 4), 255, dtype=np.uint8)
    for y_low, y_high, rgb in material.vertex_bands:
        inside = (vertices[:, 1] >= y_low) & (vertices[:, 1] <= y_high)
        colors[inside, :3] = np.round(np.asarray(rgb) * 255).astype(np.uint8)
    return colors


def table_texture(rng: np.random.Generator, size: int = 256) -> Array:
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


def varied_table_texture(rng: np.random.Generator, size: int = 256) -> Array:
    """(size, size, 3) uint8 table, floor or desk texture (scene.table_textures: varied): a
    procedural one (table_texture), a pattern over a random colour, or a crop of a training photo
    (wood, brick, grass, ...), a third each."""
    kind = int(rng.integers(3))
    if kind == 0:
        return table_texture(rng, size)
    if kind == 1:
        pattern = (PATTERNS[int(rng.integers(len(PATTERNS)))], int(rng.integers(2**31)))
        return cv2.resize(pattern_texture(pattern, random_color(rng)), (size, size), interpolation=cv2.INTER_AREA)
    return photo_crop(rng, TRAINING_PHOTOS, size, size)


def sample_table_material(rng: np.random.Generator) -> Material:
    """Material of the table top (the texture carries the colour)."""
    return Material(base_color=(1.0, 1.0, 1.0, 1.0), metallic=0.0,
                    roughness=float(rng.uniform(0.4, 1.0)))
