"""Rendering speed: labelled views/s (1 and 2 workers) in both background modes, the bare raster rate,
and where a view's CPU time goes.

- Labelled views/s = `datagen.run.render_dataset` end to end (sampling, colour + segmentation
  passes, composite, contact shadows, NOCS map, labels, PNG encoding, obj_models, atomic writes),
  counted two ways: "wall" includes the worker processes' start-up (imports, GL context,
  shaders); "steady" = (views of an N-scene run - views of a 2-scene run) / (time difference),
  the rate once the workers are up.
- Raster fps = pyrender's own colour + segmentation passes alone (its public readback) over the
  same synthetic-table scenes in one process, GL context warm, scenes built, llvmpipe's default
  threads: the denominator of the ratio.
- Per-stage CPU (ms per view): one in-process worker with LP_NUM_THREADS=1; Python stages are
  thread CPU time of the main thread (sample, raster = scene build + GL submission + readback,
  composite, shadows, labels) and of the writer thread (PNG encoding + writes, obj_models);
  "llvmpipe" is the rest of the process CPU time (the rasteriser's thread).
- Encode (ms per image, one thread, best of 5, the views of the stage-split run): nocs.png (numpy
  Sub filter + ISA-L deflate at output.png_compression) beside OpenCV's encoder with the flags the
  writer used until 2026-12 (level 1, Sub filter, RLE strategy for colour), same arrays, same
  decoded pixels; and the files' mean size.
- The RGB-D mode runs on frames made by datagen.testing.sensor_frames (12 frames, 3 captures, at the
  benchmark size; frames are analysed once per worker and cached, as a small capture folder is).

- The clutter mode (`--modes synthetic clutter`) renders configs/datagen/clutter.yaml (5-30 varied,
  textured distractors, photo backgrounds, cameras 0.3-3 m) on the synthetic table; the modes'
  end-to-end runs are interleaved (each worker count runs every mode before the next), so that a
  shared machine's load falls on them alike.

    python benchmarks/bench_render.py [--scenes 16] [--size 640x480] [--modes synthetic rgbd clutter]
"""

import argparse
import copy
import glob
import os
import shutil
import sys
import tempfile
import time

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks.results_md import update_section  # noqa: E402
from datagen.config import DEFAULTS, RULES, render_setup  # noqa: E402
from datagen.run import render_dataset  # noqa: E402
from datagen.worker import SceneWorker  # noqa: E402
from nocs.cameras import CAMERA  # noqa: E402
from nocs.config import resolve_config  # noqa: E402

CLUTTER_YAML = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "configs", "datagen",
                            "clutter.yaml")

STAGES = ("sample", "raster", "composite", "shadows", "labels", "encode (writer thread)",
          "obj_models (writer thread)")


def raster_fps(cfg, scenes):
    """Frames/s of pyrender's colour + segmentation passes alone (public readback) over `scenes`."""
    import numpy as np
    import pyrender
    from datagen.render.renderer import GL_FROM_CV
    worker = SceneWorker(render_setup(cfg, "."), out=None)   # draws, writes nothing
    renderer = worker.renderer
    del renderer.renderer._renderer._read_main_framebuffer  # pyrender's own readback
    built = [(renderer._build(s), s.cam2world) for s in (worker.sample(i) for i in scenes)]
    flags = pyrender.RenderFlags.RGBA | pyrender.RenderFlags.FLAT
    (gl, seg, cam), poses = built[0]
    renderer.renderer.render(gl, flags=flags)  # warm-up (shader compilation, uploads)
    frames, t0 = 0, time.perf_counter()
    for (gl, seg, cam), poses in built:
        for pose in poses:
            gl.set_pose(cam, np.asarray(pose) @ GL_FROM_CV)
            renderer.renderer.render(gl, flags=flags)
            renderer.renderer.render(gl, flags=pyrender.RenderFlags.SEG, seg_node_map=seg)
            frames += 1
    return frames / (time.perf_counter() - t0)


def end_to_end(cfg, n_scenes, workers):
    """(labelled views/s, seconds, views) of a full `render_dataset` run into a fresh folder."""
    out = tempfile.mkdtemp(prefix="bench_render_")
    try:
        t0 = time.perf_counter()
        summary = render_dataset(cfg, os.path.join(out, "train"), n_scenes, workers=workers,
                                 progress=False)
        seconds = time.perf_counter() - t0
        return summary["views"] / seconds, seconds, summary["views"]
    finally:
        shutil.rmtree(out, ignore_errors=True)


ENCODED = ("color", "mask", "coord", "depth")


def _best_thread_ms(fn, repeats=5):
    best = float("inf")
    for _ in range(repeats):
        t = time.thread_time()
        fn()
        best = min(best, time.thread_time() - t)
    return 1000 * best


def encode_times(folder, level):
    """{kind: (OpenCV ms, nocs.png ms, OpenCV KiB, nocs.png KiB)} per image over a render's views."""
    import cv2
    import numpy as np
    from nocs.png import encode_png
    flags = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB]
    sums = {k: np.zeros(4) for k in ENCODED}
    paths = sorted(glob.glob(os.path.join(folder, "*", "*_color.png")))
    for path in paths:
        for kind in ENCODED:
            stored = cv2.imread(path.replace("_color.png", f"_{kind}.png"), cv2.IMREAD_UNCHANGED)
            ours = np.ascontiguousarray(stored[:, :, ::-1]) if stored.ndim == 3 else stored
            kind_flags = flags + ([cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE]
                                  if kind == "color" else [])
            theirs = cv2.imencode(".png", stored, kind_flags)[1]
            sums[kind] += [_best_thread_ms(lambda: cv2.imencode(".png", stored, kind_flags)),
                           _best_thread_ms(lambda: encode_png(ours, level)),
                           len(theirs) / 1024, len(encode_png(ours, level)) / 1024]
    return {k: tuple(v / len(paths)) for k, v in sums.items()}


def stage_split(cfg, n_scenes):
    """({stage: CPU ms per view}, encode_times) of one in-process worker (LP_NUM_THREADS=1)."""
    out = tempfile.mkdtemp(prefix="bench_stages_")
    try:
        worker = SceneWorker(render_setup(cfg, os.path.join(out, "train")), os.path.join(out, "train"))
        worker.render_scene(n_scenes)  # warm-up scene (GL context, shaders), not counted
        worker.clock.seconds.clear()
        process0 = time.process_time()
        views = sum(worker.render_scene(i) for i in range(n_scenes))
        process = time.process_time() - process0
        stages = {k: 1000 * worker.clock.seconds[k] / views for k in STAGES}
        python = sum(worker.clock.seconds.values())
        stages["llvmpipe (rasteriser thread)"] = 1000 * (process - python) / views
        stages["total CPU"] = 1000 * process / views
        return stages, encode_times(os.path.join(out, "train"), cfg["output"]["png_compression"])
    finally:
        shutil.rmtree(out, ignore_errors=True)


def rgbd_config(cfg, frames_dir):
    out = copy.deepcopy(cfg)
    out["backgrounds"]["dir"] = frames_dir
    return out


def make_frames(cfg, directory):
    from datagen.testing.sensor_frames import write_sensor_frames
    w, h = cfg["image"]["width"], cfg["image"]["height"]
    write_sensor_frames(directory, 12, CAMERA.resized(w, h), seed=2024, captures=3)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=16)
    p.add_argument("--size", default="640x480")
    p.add_argument("--modes", nargs="+", default=["synthetic", "rgbd"], choices=["synthetic", "rgbd", "clutter"])
    p.add_argument("--no-write", action="store_true", help="do not update RESULTS.md")
    args = p.parse_args(argv)
    cfg = copy.deepcopy(DEFAULTS)
    cfg["image"]["width"], cfg["image"]["height"] = (int(v) for v in args.size.split("x"))
    views = args.scenes * cfg["scene"]["views"]
    frames_dir = tempfile.mkdtemp(prefix="bench_frames_")
    try:
        configs = {"synthetic": cfg}
        if "rgbd" in args.modes:
            make_frames(cfg, frames_dir)
            configs["rgbd"] = rgbd_config(cfg, frames_dir)
        if "clutter" in args.modes:
            configs["clutter"] = resolve_config(DEFAULTS, CLUTTER_YAML, [f"image.width={cfg['image']['width']}",
                                                                        f"image.height={cfg['image']['height']}"], RULES)
        raster = raster_fps(cfg, range(min(args.scenes, 8)))
        rows, splits, encodes = [], {}, {}
        short = {mode: end_to_end(configs[mode], 2, 2) for mode in args.modes}
        for workers in (1, 2):
            for mode in args.modes:           # interleaved: every mode at this worker count
                rate, seconds, n = end_to_end(configs[mode], args.scenes, workers)
                steady = ""
                if workers == 2:
                    steady_rate = (n - short[mode][2]) / max(seconds - short[mode][1], 1e-9)
                    steady = f"{steady_rate:.1f}"
                rows.append((mode, workers, rate, steady))
        rows.sort(key=lambda r: args.modes.index(r[0]))
        for mode in args.modes:
            mcfg = configs[mode]
            lp = os.environ.get("LP_NUM_THREADS")
            os.environ["LP_NUM_THREADS"] = "1"
            splits[mode], encodes[mode] = stage_split(mcfg, min(args.scenes, 4))
            if lp is None:
                os.environ.pop("LP_NUM_THREADS")
            else:
                os.environ["LP_NUM_THREADS"] = lp
    finally:
        shutil.rmtree(frames_dir, ignore_errors=True)
    table = ["| mode | workers | labelled views/s (wall) | steady views/s | raster fps (pyrender, 1 process) | wall / raster | steady / raster |",
             "|---|---|---|---|---|---|---|"]
    for mode, w, r, steady in rows:
        ratio_steady = f"{float(steady) / raster:.2f}" if steady else ""
        table.append(f"| {mode} | {w} | {r:.1f} | {steady} | {raster:.1f} | {r / raster:.2f} | {ratio_steady} |")
    split = ["| stage (CPU ms / view) | " + " | ".join(args.modes) + " |",
             "|---|" + "---|" * len(args.modes)]
    for stage in STAGES + ("llvmpipe (rasteriser thread)", "total CPU"):
        split.append(f"| {stage} | " + " | ".join(f"{splits[m][stage]:.1f}" for m in args.modes) + " |")
    encode = ["| image (ms, KiB) | " + " | ".join(f"{m}: OpenCV ms | {m}: nocs.png ms | {m}: OpenCV KiB | "
                                            f"{m}: nocs.png KiB" for m in args.modes) + " |",
              "|---|" + "---|---|---|---|" * len(args.modes)]
    for kind in ENCODED:
        encode.append(f"| {kind} | " + " | ".join(" | ".join(f"{v:.1f}" for v in encodes[m][kind])
                                                 for m in args.modes) + " |")
    best = {m: max((r for mm, w, r, _ in rows if mm == m)) for m in args.modes}
    notes = (f"{args.scenes} scenes x {cfg['scene']['views']} views = {views} views at {args.size} per run, "
             f"shading '{cfg['lighting']['shading']}', shadows {'on' if cfg['shadows']['enabled'] else 'off'}, "
             "3-6 objects + 0-2 distractors per scene. RGB-D mode: 12 frames of datagen.testing.sensor_frames "
             "(analysed once per worker, then cached). Steady = (views of this run - views of a "
             "2-scene run) / time difference, 2 workers.\n\n"
             f"Command: `python benchmarks/bench_render.py --scenes {args.scenes} --size {args.size}`")
    if "synthetic" in best:
        notes += (f"\n\nAt {best['synthetic']:.1f} views/s the 275K-image CAMERA training set takes "
                  f"{275_000 / best['synthetic'] / 3600:.1f} h here.")
    text = "\n".join(table) + "\n\n" + "\n".join(split) + "\n\n" + "\n".join(encode)
    last = ", ".join(f"{m}: {best[m]:.1f} labelled views/s" for m in args.modes) + f", raster {raster:.1f} fps"
    print(text)
    print(notes)
    if not args.no_write:
        update_section("Rendering speed (bench_render.py)", f"{text}\n\n{notes}\n\n`{last}`")
    print(last)


if __name__ == "__main__":
    main()
