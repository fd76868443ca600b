"""Backgrounds behind the table: a user's folder of images, or procedural images."""

import glob
import os

import cv2
import numpy as np

from datagen.scene.materials import random_color
from datagen.scene.photo_sets import cover_crop, photo_crop, photo_set
from nocs.errors import DataError

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".webp")


BLOB_SCALE = 4  # blobs are drawn and blurred at 1/4 resolution (they are smooth), then upscaled


def procedural_background(rng, width, height):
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
    """Backgrounds at a fixed size: random crops of a folder's images, of one of the built-in photo
    sets (datagen.scene.photo_sets: `photos='training'`), or procedural ones."""

    def __init__(self, width, height, directory=None, photos=None):
        self.width, self.height = int(width), int(height)
        self.paths = []
        self.photos = photo_set(photos) if photos else ()
        if directory:
            if not os.path.isdir(directory):
                raise DataError(directory, "background folder not found")
            self.paths = sorted(p for p in glob.glob(os.path.join(directory, "**", "*"), recursive=True)
                                if p.lower().endswith(IMAGE_EXTENSIONS))
            if not self.paths:
                raise DataError(directory, "no background images (png/jpg/bmp/webp) in this folder")

    def sample(self, rng):
        """-> (H, W, 3) uint8 RGB background."""
        if self.photos:
            return photo_crop(rng, self.photos, self.width, self.height)
        if not self.paths:
            return procedural_background(rng, self.width, self.height)
        path = self.paths[int(rng.integers(len(self.paths)))]
        img = cv2.imread(path, cv2.IMREAD_COLOR)
        if img is None:
            raise DataError(path, "unreadable background image")
        return np.ascontiguousarray(cover_crop(rng, img, self.width, self.height)[:, :, ::-1])
