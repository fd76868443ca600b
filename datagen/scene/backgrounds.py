"""Backgrounds behind the table: a user's folder of images, or procedural images."""

from __future__ import annotations

from collections.abc import Iterable

import cv2
import numpy as np

from datagen.scene.materials import random_color
from datagen.scene.photo_sets import cover_crop, photo_crop, photo_set
from nocs.dataset_io import read_color
from nocs.type_aliases import Array

BLOB_SCALE = 4  # blobs are drawn and blurred at 1/4 resolution (they are smooth), then upscaled


def procedural_background(rng: np.random.Generator, width: int, height: int) -> Array:
    """(H, W, 3) uint8 RGB: a vertical gradient with blurred blobs and fine noise."""
    top, bottom = np.array(random_color(rng), np.float32), np.array(random_color(rng), np.float32)
    w = np.linspace(0, 1, height, dtype=np.float32)[:, None, None]
    gradient = top * (1 - w) + bottom * w                                   # (H, 1, 3)
    small = (max(1, width // BLOB_SCALE), max(1, height // BLOB_SCALE))
    blobs = np.zeros((small[1], small[0], 3), np.float32)
    for _ in range(int(rng.integers(3, 12))):
        center = (int(rng.integers(width)) // BLOB_SCALE, int(rng.integers(height)) // BLOB_SCALE)
        axes = (int(rng.integers(10, width // 3)) // BLOB_SCALE, int(rng.integers(10, height // 3)) // BLOB_SCALE)
        cv2.ellipse(blobs, center, axes, float(rng.uniform(0, 180)), 0, 360,
                    tuple(float(c) - 0.5 for c in random_color(rng)), -1)
    blobs = cv2.GaussianBlur(blobs, (0, 0), float(rng.uniform(4, 20)) / BLOB_SCALE)
    blobs = cv2.resize(blobs, (width, height), interpolation=cv2.INTER_LINEAR)
    noise = rng.standard_normal((height, width, 1), dtype=np.float32) * np.float32(0.02)
    img = gradient + np.float32(0.6) * blobs + noise
    return np.clip(img * 255, 0, 255).astype(np.uint8)


class BackgroundSource:
    """Backgrounds at a fixed size: random crops of images (`paths`, as
    datagen.scene.background_files lists them), read by the one reader (nocs.dataset_io), of one
    of the built-in photo sets (datagen.scene.photo_sets: `photos='training'`), or procedural
    ones (neither)."""

    def __init__(self, width: int, height: int, paths: Iterable[str] = (), photos: str | None = None) -> None:
        self.width, self.height = int(width), int(height)
        self.paths = list(paths)
        self.photos = photo_set(photos) if photos else ()

    def sample(self, rng: np.random.Generator) -> Array:
        """-> (H, W, 3) uint8 RGB background."""
        if self.photos:
            return photo_crop(rng, self.photos, self.width, self.height)
        if not self.paths:
            return procedural_background(rng, self.width, self.height)
        path = self.paths[int(rng.integers(len(self.paths)))]
        return np.ascontiguousarray(cover_crop(rng, read_color(path), self.width, self.height))
