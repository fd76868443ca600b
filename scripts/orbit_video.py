"""A test video for `fpc-infer --video` when no video or camera is at hand: the camera circling
scene 0 of a default render (datagen.testing.orbit_video), written as an MP4 (mp4v), atomically.

    python scripts/orbit_video.py OUT.mp4 [--frames 300] [--size 640x480] [--seed 7300]
"""

import copy
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def render_orbit_video(path, frames, size_wh=(640, 480), seed=7300, fps=30.0, sweep_deg=180.0):
    """Write an MP4 of `frames` frames of `size_wh` (width, height) px at `fps` to `path`: the
    camera sweeps `sweep_deg` around scene 0 of a default render of `seed` (the synthetic table,
    CAMERA's intrinsics at that size). Returns `path`."""
    from datagen.config import DEFAULTS, render_setup
    from datagen.testing.orbit_video import write_orbit_video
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
    from nocs.cli_args import ArgumentParser, image_size, int_at_least
    from nocs.errors import exit_on_data_error

    @exit_on_data_error
    def run(argv):
        p = ArgumentParser(prog="scripts/orbit_video.py", description=__doc__.split("\n\n")[0])
        p.add_argument("out", metavar="OUT.mp4")
        p.add_argument("--frames", type=int_at_least(1), default=300)
        p.add_argument("--size", type=image_size(16), default=(640, 480), metavar="WxH")
        p.add_argument("--seed", type=int, default=7300)
        args = p.parse_args(argv)
        print(render_orbit_video(args.out, args.frames, args.size, args.seed))

    run(argv)


if __name__ == "__main__":
    main()
