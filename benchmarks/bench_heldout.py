"""Checkpoints on fresh held-out renders under the conditions users meet, run as a user runs
them: `fpc-infer --dataset DIR --checkpoint CKPT` and nothing else (the checkpoint's size, the
folder's intrinsics), then the NOCS evaluation; mean and spread over render seeds never used in
training or checkpoint selection. Writes the section "Held-out conditions (bench_heldout.py)" of
benchmarks/RESULTS.md.

Conditions (640x480 each): default renders; REAL275's intrinsics; fx = fy = 400 and 900; photo
backgrounds (the held-out photos of datagen.scene.photo_sets, which no training pool may use);
RGB-D composites over rendered sensor frames (datagen.testing.sensor_frames, frames of their own
seed). Conditions no training pool may contain: RGB-D composites over the real capture
(datagen.testing.real_capture, as `datagen render --backgrounds` places objects on it) and
photo-colour RGB-D frames (datagen.testing.photo_frames: a held-out photo's colour over a tilted
table plane's depth).

Beside the AP: detections per view, the recall of visible objects (a detection of the right class
with 2D box IoU >= 0.3, metrics.detection_recall) and false detections per view, at the
`fpc-infer --images` default threshold of the checkpoint and at 0. Every condition is sampled
from --scenes scenes x --views views per seed (default 100 x 1: many scenes, not many views).

    python benchmarks/bench_heldout.py [--checkpoint PATH ...] [--seeds 8000 8100 8200] [--scenes 100] [--views 1]
"""

import argparse
import functools
import glob
import operator
import os
import subprocess
import sys

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402
from fastposecnn.cli import SHIPPED_CHECKPOINT  # noqa: E402
from fastposecnn.model.backbones import file_sha256  # noqa: E402
from datagen.scene.photo_sets import HELDOUT_PHOTOS, write_photo_folder  # noqa: E402
from fastposecnn.checkpoint import read_checkpoint  # noqa: E402
from fastposecnn.config import checkpoint_decode  # noqa: E402
from metrics.detection_recall import detection_counts  # noqa: E402
from metrics.evaluate import evaluate  # noqa: E402
from nocs.cameras import CAMERA  # noqa: E402
from nocs.results_io import load_result  # noqa: E402

METRICS = ("3D25", "3D50", "5°5cm", "10°10cm")
# condition -> (seed offset, datagen overrides, background kind or None)
CONDITIONS = {
    "default": (0, [], None),
    "REAL275 intrinsics": (10, ["camera.intrinsics=real"], None),
    "fx = fy = 400": (20, ["camera.intrinsics=400,400,319.5,239.5"], None),
    "fx = fy = 900": (30, ["camera.intrinsics=900,900,319.5,239.5"], None),
    "photo backgrounds": (40, [], "photos"),
    "RGB-D composites": (50, [], "rgbd"),
    "real capture composites": (60, [], "real"),
    "photo-colour RGB-D frames": (70, [], "photo_frames"),
}


def backgrounds(kind, seed, out):
    """The --backgrounds folder of a condition (made once per seed)."""
    folder = os.path.join(out, f"backgrounds_{kind}" + (f"_{seed}" if kind in ("rgbd", "photo_frames") else ""))
    if not os.path.isdir(folder):
        if kind == "photos":
            write_photo_folder(folder + ".tmp", HELDOUT_PHOTOS)
        elif kind == "real":
            from datagen.testing.real_capture import write_motorcycle_frames
            write_motorcycle_frames(folder + ".tmp")
        elif kind == "photo_frames":
            from datagen.testing.photo_frames import write_photo_frames
            write_photo_frames(folder + ".tmp", HELDOUT_PHOTOS, CAMERA, 30, seed=seed, captures=3)
        else:
            from datagen.testing.sensor_frames import write_sensor_frames
            write_sensor_frames(folder + ".tmp", 30, CAMERA, seed=seed, captures=3)
        os.replace(folder + ".tmp", folder)
    return folder


def render_condition(name, seed, scenes, out, views=1):
    offset, overrides, kind = CONDITIONS[name]
    folder = os.path.join(out, "renders", f"{name.replace(' ', '_').replace('=', '')}_{seed}_{scenes}x{views}")
    extra = list(overrides)
    if kind:
        extra = ["--backgrounds", backgrounds(kind, seed + offset + 5, out)] + extra
    lr.render(folder, scenes, (640, 480), seed + offset, views=views, overrides=extra)
    return folder


def checkpoint_runs(out, checkpoint):
    """The folder under `out` that keeps a checkpoint's fpc-infer runs, named by its sha256."""
    return os.path.join(out, "infer_" + file_sha256(checkpoint)[:12])


def score_checkpoint(checkpoint, folder, runs, min_score):
    """(per-class AP table (%), {threshold: metrics.detection_recall.DetectionCounts} at 0 and at
    `min_score`) of `fpc-infer --dataset folder --checkpoint checkpoint` (its results in
    runs/<folder's name>, kept: a finished inference is not rerun)."""
    infer_dir = os.path.join(runs, os.path.basename(folder))
    if not os.path.isfile(os.path.join(infer_dir, "detections.json")):
        subprocess.run([os.path.join(lr.BIN, "fpc-infer"), "--dataset", folder, "--checkpoint", checkpoint,
                        "--out", infer_dir, "--force", "--no-overlays", "--threads", "1"],
                       check=True, stdout=subprocess.DEVNULL)
    paths = sorted(glob.glob(os.path.join(infer_dir, "results_*.pkl")))
    results = [load_result(p) for p in paths]
    return evaluate(results).summary(), {t: detection_counts(results, t) for t in (0.0, min_score)}


def images_threshold(checkpoint):
    """The score threshold `fpc-infer --images` uses with this checkpoint by default."""
    return float(checkpoint_decode({"min_score": None}, read_checkpoint(checkpoint))["min_score"])


def spread(values):
    v = np.asarray(values, float)
    return f"{np.nanmean(v):.1f} ± {np.nanstd(v, ddof=1) if len(v) > 1 else 0.0:.1f}"


def checkpoint_label(checkpoint, name=None):
    """How RESULTS.md names a checkpoint: `name` (e.g. where an earlier shipped one lives in git)
    or its path in the repository, with its sha256 prefix."""
    where = name or f"`{os.path.relpath(checkpoint, lr.ROOT)}`"
    return f"{where} (sha256 {file_sha256(checkpoint)[:12]})"


def section(label, tables, counts, seeds, scenes, views, threshold):
    """Markdown for one checkpoint: a row per condition (mean ± sd over seeds), the ratio of its
    3D25 to the default's, detections per view, recall of visible objects and false detections
    per view at the --images threshold and at 0 (pooled over seeds), and the default's per-class
    3D50."""
    rows = ["| condition | " + " | ".join(METRICS) + " | 3D25 / default | detections / view (objects / view) "
            f"at {threshold:g} | recall at {threshold:g} | false / view at {threshold:g} | recall at 0 | "
            "false / view at 0 |", "|---" * (len(METRICS) + 7) + "|"]
    base = np.mean([t.loc["mean", "3D25"] for t in tables["default"]])
    for name, per_seed in tables.items():
        cells = [spread([t.loc["mean", m] for t in per_seed]) for m in METRICS]
        ratio = np.mean([t.loc["mean", "3D25"] for t in per_seed]) / base if base > 0 else float("nan")
        at, zero = (functools.reduce(operator.add, (c[t] for c in counts[name])) for t in (threshold, 0.0))
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {ratio:.2f} | {at.detections_per_view:.2f} "
                    f"({at.visible / at.views:.1f}) | {100 * at.recall:.0f} % | {at.false_per_view:.2f} | "
                    f"{100 * zero.recall:.0f} % | {zero.false_per_view:.2f} |")
    classes = pd.concat([t["3D50"] for t in tables["default"]], axis=1).mean(axis=1).drop("mean")
    per_class = ", ".join(f"{c} {v:.1f}" for c, v in classes.items())
    return (f"{label}: {len(seeds)} seeds ({', '.join(map(str, seeds))} + the condition's offset) x "
            f"{scenes} scenes x {views} view{'s' if views > 1 else ''} per condition "
            f"(`--scenes {scenes} --views {views}`); mean over classes, %, mean ± standard deviation "
            f"over seeds. Recall: visible objects found by a detection of their class with 2D box IoU "
            f">= 0.3 (metrics.detection_recall), at the checkpoint's `fpc-infer --images` threshold "
            f"{threshold:g} and at 0, pooled over seeds.\n\n" + "\n".join(rows)
            + f"\n\nDefault renders, 3D50 per class (mean over seeds): {per_class}.")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", nargs="+", default=[SHIPPED_CHECKPOINT])
    p.add_argument("--names", nargs="+", default=[],
                   help="how RESULTS.md names each --checkpoint, in order (default: its path), e.g. "
                        "'stage E, shipped in 0b5a4ba' for a copy of an earlier shipped file")
    p.add_argument("--seeds", nargs="+", type=int, default=[8000, 8100, 8200])
    p.add_argument("--scenes", type=int, default=100, help="scenes per seed and condition")
    p.add_argument("--views", type=int, default=1, help="views per scene (1-2: many scenes, not many views)")
    p.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_heldout"))
    p.add_argument("--no-write", action="store_true")
    p.add_argument("--render-only", action="store_true", help="make the renders, score nothing")
    args = p.parse_args(argv)
    if len(args.names) > len(args.checkpoint):
        p.error("more --names than --checkpoint files")
    folders = {(c, s): render_condition(c, s, args.scenes, args.out, args.views)
               for s in args.seeds for c in args.conditions}
    if args.render_only:
        return 0
    parts = []
    for i, ckpt in enumerate(args.checkpoint):
        runs = checkpoint_runs(args.out, ckpt)
        threshold = images_threshold(ckpt)
        scored = {c: [score_checkpoint(ckpt, folders[c, s], runs, threshold) for s in args.seeds]
                  for c in args.conditions}
        tables = {c: [t for t, _ in per_seed] for c, per_seed in scored.items()}
        counts = {c: [n for _, n in per_seed] for c, per_seed in scored.items()}
        label = checkpoint_label(ckpt, args.names[i] if i < len(args.names) else None)
        parts.append(section(label, tables, counts, args.seeds, args.scenes, args.views, threshold))
        print(parts[-1], flush=True)
    body = ("Each checkpoint through `fpc-infer --dataset DIR --checkpoint CKPT --no-overlays --threads 1` "
            "(no other flag: the checkpoint's size and decoding defaults, the folder's intrinsics), "
            "results at 640x480, reference 3D IoU, "
            "pose-only AP. Conditions: " + ", ".join(args.conditions) + " (RGB-D: composites over "
            "rendered sensor frames, 30 frames of their own seed per seed; photos: the "
            f"{len(HELDOUT_PHOTOS)} held-out photos of datagen.scene.photo_sets ({', '.join(HELDOUT_PHOTOS)}); "
            "real capture: Middlebury 2014 Motorcycle (datagen.testing.real_capture), which no "
            "training may use; photo-colour RGB-D frames: 30 frames per seed, a held-out photo's "
            "colour over a tilted plane's depth, datagen.testing.photo_frames).\n\n" + "\n\n".join(parts))
    if not args.no_write:
        update_section("Held-out conditions (bench_heldout.py)", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
