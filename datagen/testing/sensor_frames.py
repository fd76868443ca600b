"""RGB-D frames of known geometry, as a depth sensor would see a table with clutter.

For trying and testing the RGB-D mode without real captures: pyrender draws a textured table
(the world plane y = 0) with boxes standing on it, seen from a tilted, rolled camera; the depth
gets sensor-like noise (sigma growing with z^2), holes (scattered pixels and blobs) and mm
rounding. Files follow the NOCS layout (`<capture>/<i:04d>_color.png`, `_depth.png`, uint16 mm)
with `intrinsics.txt` at the root; the ground truth of each frame is returned.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import trimesh

from datagen.scene.backgrounds import procedural_background
from datagen.render.composite import over_background
from datagen.scene.materials import random_color, sample_table_material, table_texture
from datagen.scene.sampling import look_at_cam2world
from datagen.scene.description import Light, Material, Scene, SceneObject
from nocs.atomic import atomic_write_bytes
from nocs.dataset_io import INTRINSICS_FILE_NAME, encode_color, encode_depth
from nocs.cameras import Intrinsics
from nocs.pose import rotation_y
from nocs.type_aliases import Array, StrPath

if TYPE_CHECKING:
    from datagen.render.renderer import SceneRenderer


@dataclass(frozen=True)
class SensorFrameTruth:
    color_path: str
    cam2world: np.ndarray     # (4, 4) OpenCV camera-to-world; the table is the world plane y = 0
    plane_normal: np.ndarray  # (3,) in the camera frame, towards the camera
    plane_offset_m: float     # n . p + offset = 0 in the camera frame
    clutter: tuple[SceneObject, ...]  # SceneObjects standing on the table (world frame)
    light_azimuth_rad: float  # where the lamp stands, atan2(x, z) in the world (table) frame


def table_plane_in_camera(cam2world: Array) -> tuple[Array, float]:
    """(normal (3,), offset_m) of the world plane y = 0 in the camera frame, normal to the camera."""
    world2cam = np.linalg.inv(cam2world)
    normal = world2cam[:3, :3] @ np.array([0.0, 1.0, 0.0])
    offset = -float(normal @ world2cam[:3, 3])
    return (normal, offset) if offset > 0 else (-normal, -offset)


def _box(index: int, extents: Array, xz: Sequence[float], yaw: float, color: tuple[float, ...]) -> SceneObject:
    mesh = trimesh.creation.box(extents=np.asarray(extents) / np.linalg.norm(extents))
    mesh = mesh.subdivide()
    scale = float(np.linalg.norm(extents))
    R = rotation_y(yaw)
    t = np.array([xz[0], 0.5 * extents[1], xz[1]])
    return SceneObject(index, 0, "clutter", f"box{index}", (("body", mesh),),
                       np.asarray(extents) / scale, scale, R, t, (Material(color + (1.0,), 0.0, 0.8),))


def sample_sensor_scene(rng: np.random.Generator, width: int, height: int,
                        elevation_deg: tuple[float, float] = (35, 65), roll_deg: tuple[float, float] = (-20, 20),
                        clutter: tuple[int, int] = (1, 3)) -> tuple[Scene, float]:
    """A Scene (table, boxes, a lamp off to one side) and a camera looking at the table's middle."""
    boxes = []
    for i in range(int(rng.integers(clutter[0], clutter[1] + 1))):
        extents = rng.uniform([0.05, 0.08, 0.05], [0.14, 0.3, 0.14])
        angle, radius = rng.uniform(0, 2 * np.pi), rng.uniform(0.15, 0.35)
        boxes.append(_box(i + 1, extents, (radius * np.cos(angle), radius * np.sin(angle)),
                          rng.uniform(0, np.pi), random_color(rng)))
    el, az = np.deg2rad(rng.uniform(*elevation_deg)), rng.uniform(0, 2 * np.pi)
    distance = rng.uniform(0.7, 1.1)
    eye = distance * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    cam2world = look_at_cam2world(eye, np.zeros(3), np.deg2rad(rng.uniform(*roll_deg)))
    light_az = rng.uniform(0, 2 * np.pi)  # a lamp above the table, off to one side
    pose = np.eye(4)
    pose[:3, 3] = [0.9 * np.sin(light_az), 0.5, 0.9 * np.cos(light_az)]
    lights = (Light("point", (1.0, 1.0, 1.0), 0.9, pose),)
    scene = Scene(0, (0, 0), tuple(boxes), (2.4, 2.4), table_texture(rng), sample_table_material(rng),
                  lights, 0.35, procedural_background(rng, width, height), (cam2world,))
    return scene, light_az


def sensor_depth(depth_m: Array, rng: np.random.Generator, noise_mm: float = 2.0, hole_fraction: float = 0.03,
                 blobs: int = 3) -> Array:
    """(H, W) exact depth -> float32 sensor-like depth in metres, mm-rounded, 0 = hole."""
    h, w = depth_m.shape
    noisy = depth_m + rng.normal(0, noise_mm / 1000.0, size=depth_m.shape) * depth_m ** 2
    holes = rng.random(depth_m.shape) < hole_fraction
    blob = np.zeros((h, w), np.uint8)
    for _ in range(blobs):
        cv2.ellipse(blob, (int(rng.integers(w)), int(rng.integers(h))),
                    (int(rng.integers(3, max(4, w // 12))), int(rng.integers(3, max(4, h // 12)))),
                    float(rng.uniform(0, 180)), 0, 360, 1, -1)
    noisy[holes | blob.astype(bool) | (depth_m <= 0)] = 0
    return np.rint(noisy * 1000.0).astype(np.float32) / 1000.0


def write_sensor_frames(out: StrPath, n_frames: int, intrinsics: Intrinsics, seed: int = 0, captures: int = 1,
                        renderer: SceneRenderer | None = None, **options: Any) -> list[SensorFrameTruth]:
    """Render `n_frames` frames into `out` (split over `captures` folders `capture_<k>`), write
    `intrinsics.txt`, and return the list of SensorFrameTruth. options: sample_sensor_scene's and
    sensor_depth's keywords."""
    from datagen.render.renderer import SceneRenderer  # pyrender only here
    own = renderer is None
    renderer = renderer or SceneRenderer(intrinsics.width, intrinsics.height, intrinsics)
    scene_keys = ("elevation_deg", "roll_deg", "clutter")
    depth_keys = ("noise_mm", "hole_fraction", "blobs")
    rng = np.random.default_rng(seed)
    truths = []
    try:
        for i in range(n_frames):
            scene, light_az = sample_sensor_scene(rng, intrinsics.width, intrinsics.height,
                                                  **{k: options[k] for k in scene_keys if k in options})
            passes = next(renderer.render(scene))
            rgb = over_background(passes["rgba"], scene.background)
            depth = sensor_depth(passes["depth_m"], rng, **{k: options[k] for k in depth_keys if k in options})
            folder = os.path.join(out, f"capture_{i % captures}")
            prefix = os.path.join(folder, f"{i // captures:04d}")
            atomic_write_bytes(prefix + "_color.png", encode_color(rgb))
            atomic_write_bytes(prefix + "_depth.png", encode_depth(np.rint(depth * 1000).astype(np.uint16)))
            normal, offset = table_plane_in_camera(scene.cam2world[0])
            truths.append(SensorFrameTruth(prefix + "_color.png", scene.cam2world[0], normal, offset,
                                           scene.objects, light_az))
    finally:
        if own:
            renderer.close()
    k = intrinsics
    atomic_write_bytes(os.path.join(out, INTRINSICS_FILE_NAME), f"{k.fx} {k.fy} {k.cx} {k.cy}\n".encode())
    return truths
