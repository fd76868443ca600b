"""Rendering speed: end-to-end labelled views/s (1 and 2 workers) and the bare rasterisation rate.

End-to-end = `datagen.run.render_dataset` (sampling, colour + segmentation passes, NOCS map,
labels, PNG encoding, atomic writes, process start-up included). Raster = the colour and
segmentation passes alone over the same scenes in one process (GL context warm, scenes built).

    python benchmarks/bench_render.py [--scenes 8] [--size 640x480]
"""

import argparse
import copy
import os
import shutil
import sys
import tempfile
import time

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks.results_md import update_section  # noqa: E402
from datagen.config import DEFAULTS  # noqa: E402
from datagen.run import render_dataset  # noqa: E402
from datagen.worker import SceneWorker  # noqa: E402


def raster_fps(cfg, scenes):
    """Frames/s of the colour + segmentation passes alone over `scenes` scene indices."""
    worker = SceneWorker(cfg, out=None)
    built = [worker.sample(i) for i in scenes]
    renderer = worker.renderer
    for _ in renderer.render(built[0]):  # warm-up (shader compilation)
        break
    frames, t0 = 0, time.perf_counter()
    for scene in built:
        for _ in renderer.render(scene):
            frames += 1
    return frames / (time.perf_counter() - t0)


def end_to_end(cfg, n_scenes, workers):
    """Labelled views/s of a full `render_dataset` run into a fresh temporary folder."""
    out = tempfile.mkdtemp(prefix="bench_render_")
    try:
        t0 = time.perf_counter()
        summary = render_dataset(cfg, out, n_scenes, workers=workers, progress=False)
        return summary["views"] / (time.perf_counter() - t0)
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=8)
    p.add_argument("--size", default="640x480")
    p.add_argument("--no-write", action="store_true", help="do not update RESULTS.md")
    args = p.parse_args(argv)
    cfg = copy.deepcopy(DEFAULTS)
    cfg["image"]["width"], cfg["image"]["height"] = (int(v) for v in args.size.split("x"))
    views = args.scenes * cfg["scene"]["views"]
    raster = raster_fps(cfg, range(args.scenes))
    rows = []
    for workers in (1, 2):
        rate = end_to_end(cfg, args.scenes, workers)
        rows.append((workers, rate))
    table = ["| workers | labelled views/s | raster fps (1 process) | labelled / raster |",
             "|---|---|---|---|"]
    table += [f"| {w} | {r:.1f} | {raster:.1f} | {r / raster:.2f} |" for w, r in rows]
    best = rows[-1][1]
    hours = 275_000 / best / 3600
    text = "\n".join(table)
    notes = (f"{args.scenes} scenes x {cfg['scene']['views']} views = {views} views at {args.size}, "
             f"shading '{cfg['lighting']['shading']}', 3-6 objects + 0-2 distractors per scene. "
             f"At {best:.1f} views/s the 275K-image CAMERA training set takes {hours:.1f} h here.\n\n"
             f"Command: `python benchmarks/bench_render.py --scenes {args.scenes} --size {args.size}`")
    last = f"render: {best:.1f} labelled views/s, raster {raster:.1f} fps, ratio {best / raster:.2f}"
    print(text)
    print(notes)
    if not args.no_write:
        update_section("Rendering speed (bench_render.py)", f"{text}\n\n{notes}\n\n`{last}`")
    print(last)


if __name__ == "__main__":
    main()
