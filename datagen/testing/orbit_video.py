"""A test video from renders: a camera circling one scene, so consecutive frames are related.

For trying and testing fpc-infer's stream mode without a camera: the scene (objects on the
synthetic table, its lights and background) stays, the camera moves on a circle around the
objects' centre at a fixed distance and elevation, looking at it, one step per frame; each
frame is composited over the scene's background and written with OpenCV's VideoWriter (mp4v).
"""

import dataclasses
import os

import cv2
import numpy as np

from datagen.render.composite import over_background
from datagen.scene.sampling import look_at_cam2world

FOURCC = "mp4v"


def orbit_cam2world(centre, frames, distance_m=0.8, elevation_deg=45.0, sweep_deg=90.0, start_deg=0.0):
    """`frames` (4, 4) OpenCV camera-to-world poses on a circle around `centre` (3,) world
    metres (+y up): `distance_m` away, `elevation_deg` above the table, the azimuth going from
    start_deg through sweep_deg in equal steps."""
    el = np.deg2rad(elevation_deg)
    poses = []
    for az in np.deg2rad(start_deg + sweep_deg * np.arange(frames) / max(frames - 1, 1)):
        eye = centre + distance_m * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
        poses.append(look_at_cam2world(eye, np.asarray(centre, float), 0.0))
    return tuple(poses)


def write_orbit_video(path, scene, renderer, frames, fps=30.0, **orbit):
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
    writer = cv2.VideoWriter(os.fspath(path), cv2.VideoWriter_fourcc(*FOURCC), float(fps), (width, height))
    if not writer.isOpened():
        raise OSError(f"{path}: OpenCV cannot write {FOURCC} MP4 here")
    for image in images:
        writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    writer.release()
    return images, poses


def render_orbit_video(path, frames, size_wh=(640, 480), seed=7300, fps=30.0, sweep_deg=180.0):
    """Write an MP4 of `frames` frames of `size_wh` (width, height) px at `fps` to `path`,
    atomically: the camera sweeps `sweep_deg` around scene 0 of a default render of `seed`
    (the synthetic table, CAMERA's intrinsics at that size). Returns `path`."""
    import copy

    from datagen.config import DEFAULTS, render_setup
    from datagen.worker import SceneWorker
    from nocs.atomic import atomic_path

    cfg = copy.deepcopy(DEFAULTS)
    cfg["seed"] = seed
    cfg["image"] = {"width": int(size_wh[0]), "height": int(size_wh[1])}
    folder = os.path.dirname(os.path.abspath(path))
    with atomic_path(path) as tmp:
        worker = SceneWorker(render_setup(cfg, folder), folder)
        try:
            write_orbit_video(tmp, worker.sample(0), worker.renderer, frames, fps=fps, sweep_deg=sweep_deg)
        finally:
            worker.close()
    return path


def main(argv=None):
    """python -m datagen.testing.orbit_video OUT.mp4 [--frames N] [--size WxH] [--seed S]:
    a test video for `fpc-infer --video` (no camera or video at hand)."""
    from nocs.cli_args import ArgumentParser, image_size, int_at_least
    from nocs.errors import exit_on_data_error

    @exit_on_data_error
    def run(argv):
        p = ArgumentParser(prog="python -m datagen.testing.orbit_video", description=main.__doc__.split(":")[0])
        p.add_argument("out", metavar="OUT.mp4")
        p.add_argument("--frames", type=int_at_least(1), default=300)
        p.add_argument("--size", type=image_size(16), default=(640, 480), metavar="WxH")
        p.add_argument("--seed", type=int, default=7300)
        args = p.parse_args(argv)
        print(render_orbit_video(args.out, args.frames, args.size, args.seed))

    run(argv)


if __name__ == "__main__":
    main()
