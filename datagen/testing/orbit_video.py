"""A test video from renders: a camera circling one scene, so consecutive frames are related.

For trying and testing fpc-infer's stream mode without a camera: the scene (objects on the
synthetic table, its lights and background) stays, the camera moves on a circle around the
objects' centre at a fixed distance and elevation, looking at it, one step per frame; each
frame is composited over the scene's background and written with OpenCV's VideoWriter (mp4v).
"""

from __future__ import annotations

import dataclasses
import os
from typing import TYPE_CHECKING

import cv2
import numpy as np

from datagen.render.composite import over_background
from datagen.scene.description import Scene
from datagen.scene.sampling import look_at_cam2world
from nocs.type_aliases import Array, StrPath

if TYPE_CHECKING:
    from datagen.render.renderer import SceneRenderer

FOURCC = "mp4v"


def orbit_cam2world(centre: Array, frames: int, distance_m: float = 0.8, elevation_deg: float = 45.0,
                    sweep_deg: float = 90.0, start_deg: float = 0.0) -> tuple[Array, ...]:
    """`frames` (4, 4) OpenCV camera-to-world poses on a circle around `centre` (3,) world
    metres (+y up): `distance_m` away, `elevation_deg` above the table, the azimuth going from
    start_deg through sweep_deg in equal steps."""
    el = np.deg2rad(elevation_deg)
    poses = []
    for az in np.deg2rad(start_deg + sweep_deg * np.arange(frames) / max(frames - 1, 1)):
        eye = centre + distance_m * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
        poses.append(look_at_cam2world(eye, np.asarray(centre, float), 0.0))
    return tuple(poses)


def write_orbit_video(path: StrPath, scene: Scene, renderer: SceneRenderer, frames: int, fps: float = 30.0,
                      **orbit: float) -> tuple[list[Array], tuple[Array, ...]]:
    """Render `frames` views of `scene` (a datagen Scene on the synthetic table) with
    `renderer` (a datagen.render.renderer.SceneRenderer of the video's size and intrinsics)
    along orbit_cam2world(objects' centre, frames, **orbit) and write them as an MP4 at `fps`.
    Returns (list of (H, W, 3) uint8 RGB frames as rendered, tuple of cam2world poses)."""
    centres = np.array([o.t_obj2world_m for o in scene.objects]) if scene.objects else np.zeros((1, 3))
    poses = orbit_cam2world(centres.mean(axis=0), frames, **orbit)
    scene = dataclasses.replace(scene, cam2world=poses)
    images = [over_background(passes["rgba"], scene.background) for passes in renderer.render(scene)]
    height, width = images[0].shape[:2]
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    writer = cv2.VideoWriter(os.fspath(path), cv2.VideoWriter_fourcc(*FOURCC),  # type: ignore[attr-defined]  # cv2's stubs
                             float(fps), (width, height))
    if not writer.isOpened():
        raise OSError(f"{path}: OpenCV cannot write {FOURCC} MP4 here")
    for image in images:
        writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    writer.release()
    return images, poses
