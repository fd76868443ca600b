"""RGB-D frames whose colour is a real photo and whose depth is a tilted table plane: for judging
a checkpoint on busy real texture where the support plane is (datagen render --backgrounds puts
the objects on the plane, over the photo). Only the held-out photos belong here (benchmarks).

The camera is sampled as datagen.testing.sensor_frames' (35-65 deg above the plane, 0.7-1.1 m
from its middle, rolled); the depth is that plane's, exact per pixel centre, then given sensor
noise, holes and mm rounding (sensor_frames.sensor_depth). NOCS layout, intrinsics.txt at the root.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from datagen.scene.photo_sets import photo_crop
from datagen.scene.sampling import look_at_cam2world
from datagen.testing.sensor_frames import sensor_depth, table_plane_in_camera
from nocs.atomic import atomic_write_bytes
from nocs.cameras import Intrinsics
from nocs.dataset_io import INTRINSICS_FILE_NAME, encode_color, encode_depth
from nocs.type_aliases import Array, ArrayLike, StrPath


def plane_depth_m(normal: ArrayLike, offset_m: float, K: Array, width: int, height: int) -> Array:
    """(H, W) float64 depth along z of the plane n . p + offset = 0 (camera frame) at each pixel
    centre (integers), 0 where the ray misses it (parallel or behind)."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    denom = rays @ np.asarray(normal, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = -offset_m / denom
    return np.where(np.isfinite(z) & (z > 0), z, 0.0)


def write_photo_frames(out: StrPath, names: Sequence[str], intrinsics: Intrinsics, n_frames: int, seed: int = 0,
                       captures: int = 1) -> list[str]:
    """Write `n_frames` frames (split over `captures` folders `capture_<k>`) whose colour is a
    random crop of a photo of `names` (datagen.scene.photo_sets) and whose depth is a sampled
    camera's view of a table plane; returns the colour files' paths."""
    rng = np.random.default_rng(seed)
    k = intrinsics
    paths = []
    for i in range(n_frames):
        el, az = np.deg2rad(rng.uniform(35, 65)), rng.uniform(0, 2 * np.pi)
        eye = rng.uniform(0.7, 1.1) * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
        cam2world = look_at_cam2world(eye, np.zeros(3), np.deg2rad(rng.uniform(-20, 20)))
        normal, offset = table_plane_in_camera(cam2world)
        depth = sensor_depth(plane_depth_m(normal, offset, k.K, k.width, k.height), rng)
        rgb = photo_crop(rng, names, k.width, k.height)
        prefix = os.path.join(os.fspath(out), f"capture_{i % captures}", f"{i // captures:04d}")
        atomic_write_bytes(prefix + "_color.png", encode_color(rgb))
        atomic_write_bytes(prefix + "_depth.png", encode_depth(np.rint(depth * 1000).astype(np.uint16)))
        paths.append(prefix + "_color.png")
    atomic_write_bytes(os.path.join(os.fspath(out), INTRINSICS_FILE_NAME), f"{k.fx} {k.fy} {k.cx} {k.cy}\n".encode())
    return paths
