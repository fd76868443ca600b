"""Photometric augmentation of RGB images: colour jitter, blur and noise, geometry untouched.

Every function takes an explicit numpy Generator; the same generator state gives the same image.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from fastposecnn.config import AUGMENT
from nocs.type_aliases import Array


def color_jitter(rgb: Array, rng: np.random.Generator, brightness: float, contrast: float, saturation: float,
                 hue_deg: float) -> Array:
    """(H, W, 3) uint8 -> uint8: random brightness/contrast/saturation factors in [1-a, 1+a],
    hue shift in [-hue_deg, hue_deg] degrees, applied in a random order."""
    img = rgb.astype(np.float32)
    ops = ["b", "c", "s", "h"]
    for op in rng.permutation(ops):
        if op == "b" and brightness > 0:
            img = img * rng.uniform(1 - brightness, 1 + brightness)
        elif op == "c" and contrast > 0:
            mean = img.mean()
            img = (img - mean) * rng.uniform(1 - contrast, 1 + contrast) + mean
        elif op == "s" and saturation > 0:
            gray = img @ np.array([0.299, 0.587, 0.114], np.float32)
            img = (img - gray[..., None]) * rng.uniform(1 - saturation, 1 + saturation) + gray[..., None]
        elif op == "h" and hue_deg > 0:
            hsv = cv2.cvtColor(np.clip(img, 0, 255).astype(np.uint8), cv2.COLOR_RGB2HSV)
            shift = int(round(rng.uniform(-hue_deg, hue_deg) / 2.0))  # OpenCV hue unit: 2 degrees
            hsv[..., 0] = ((hsv[..., 0].astype(np.int32) + shift) % 180).astype(np.uint8)
            img = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB).astype(np.float32)
        img = np.clip(img, 0, 255)
    return img.astype(np.uint8)


def gaussian_blur(rgb: Array, sigma_px: float) -> Array:
    """(H, W, 3) uint8 blurred with an isotropic Gaussian of sigma_px pixels."""
    return cv2.GaussianBlur(rgb, (0, 0), sigmaX=float(sigma_px), sigmaY=float(sigma_px))


def gaussian_noise(rgb: Array, rng: np.random.Generator, std: float) -> Array:
    """(H, W, 3) uint8 plus i.i.d. Gaussian noise of `std` grey levels, clipped."""
    noisy = rgb.astype(np.float32) + rng.normal(0.0, std, rgb.shape).astype(np.float32)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


def photometric(rgb: Array, rng: np.random.Generator, params: dict[str, Any] | None = None) -> Array:
    """Apply jitter, then blur and noise each with its probability; returns a new uint8 image."""
    p = dict(AUGMENT, **(params or {}))
    out = color_jitter(rgb, rng, p["brightness"], p["contrast"], p["saturation"], p["hue_deg"])
    if rng.random() < p["blur_prob"]:
        out = gaussian_blur(out, rng.uniform(*p["blur_sigma_px"]))
    if rng.random() < p["noise_prob"]:
        out = gaussian_noise(out, rng, rng.uniform(*p["noise_std"]))
    return out
