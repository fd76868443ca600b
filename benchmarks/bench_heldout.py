"""Checkpoints on fresh held-out renders under the conditions users meet, run as a user runs
them: `fpc-infer --dataset DIR --checkpoint CKPT` and nothing else (the checkpoint's size, the
folder's intrinsics), then the NOCS evaluation; mean and spread over render seeds never used in
training or checkpoint selection. Writes the section "Held-out conditions (bench_heldout.py)" of
benchmarks/RESULTS.md.

Conditions (640x480 each): default renders; REAL275's intrinsics; fx = fy = 400 and 900; photo
backgrounds (bench_photos.py's public-domain photos, which no training pool uses); RGB-D
composites over rendered sensor frames (datagen.testing.sensor_frames, frames of their own seed).

    python benchmarks/bench_heldout.py [--checkpoint PATH ...] [--seeds 8000 8100 8200] [--scenes 10]
"""

import argparse
import glob
import os
import subprocess
import sys

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.bench_photos import write_photos  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402
from fastposecnn.cli import SHIPPED_CHECKPOINT  # noqa: E402
from fastposecnn.model.backbones import file_sha256  # noqa: E402
from metrics.evaluate import evaluate  # noqa: E402
from nocs.cameras import CAMERA  # noqa: E402

METRICS = ("3D25", "3D50", "5°5cm", "10°10cm")
# condition -> (seed offset, datagen overrides, background kind or None)
CONDITIONS = {
    "default": (0, [], None),
    "REAL275 intrinsics": (10, ["camera.intrinsics=real"], None),
    "fx = fy = 400": (20, ["camera.intrinsics=400,400,319.5,239.5"], None),
    "fx = fy = 900": (30, ["camera.intrinsics=900,900,319.5,239.5"], None),
    "photo backgrounds": (40, [], "photos"),
    "RGB-D composites": (50, [], "rgbd"),
}


def backgrounds(kind, seed, out):
    """The --backgrounds folder of a condition (made once per seed)."""
    folder = os.path.join(out, f"backgrounds_{kind}" + (f"_{seed}" if kind == "rgbd" else ""))
    if not os.path.isdir(folder):
        if kind == "photos":
            write_photos(folder)
        else:
            from datagen.testing.sensor_frames import write_sensor_frames
            write_sensor_frames(folder + ".tmp", 30, CAMERA, seed=seed, captures=3)
            os.replace(folder + ".tmp", folder)
    return folder


def render_condition(name, seed, scenes, out):
    offset, overrides, kind = CONDITIONS[name]
    folder = os.path.join(out, "renders", f"{name.replace(' ', '_').replace('=', '')}_{seed}")
    extra = list(overrides)
    if kind:
        extra = ["--backgrounds", backgrounds(kind, seed + offset + 5, out)] + extra
    lr.render(folder, scenes, (640, 480), seed + offset, overrides=extra)
    return folder


def checkpoint_runs(out, checkpoint):
    """The folder under `out` that keeps a checkpoint's fpc-infer runs, named by its sha256."""
    return os.path.join(out, "infer_" + file_sha256(checkpoint)[:12])


def score_checkpoint(checkpoint, folder, runs):
    """Per-class AP table (%) of `fpc-infer --dataset folder --checkpoint checkpoint` (its results
    in runs/<folder's name>, kept: a finished inference is not rerun)."""
    infer_dir = os.path.join(runs, os.path.basename(folder))
    if not os.path.isfile(os.path.join(infer_dir, "detections.json")):
        subprocess.run([os.path.join(lr.BIN, "fpc-infer"), "--dataset", folder, "--checkpoint", checkpoint,
                        "--out", infer_dir, "--force", "--no-overlays", "--threads", "1"],
                       check=True, stdout=subprocess.DEVNULL)
    return evaluate(sorted(glob.glob(os.path.join(infer_dir, "results_*.pkl")))).summary()


def spread(values):
    v = np.asarray(values, float)
    return f"{np.nanmean(v):.1f} ± {np.nanstd(v, ddof=1) if len(v) > 1 else 0.0:.1f}"


def checkpoint_label(checkpoint, name=None):
    """How RESULTS.md names a checkpoint: `name` (e.g. where an earlier shipped one lives in git)
    or its path in the repository, with its sha256 prefix."""
    where = name or f"`{os.path.relpath(checkpoint, lr.ROOT)}`"
    return f"{where} (sha256 {file_sha256(checkpoint)[:12]})"


def section(label, tables, seeds, scenes):
    """Markdown for one checkpoint: a row per condition (mean ± sd over seeds), the ratio of its
    3D25 to the default's, and the default's per-class 3D50."""
    rows = ["| condition | " + " | ".join(METRICS) + " | 3D25 / default |", "|---" * (len(METRICS) + 2) + "|"]
    base = np.mean([t.loc["mean", "3D25"] for t in tables["default"]])
    for name, per_seed in tables.items():
        cells = [spread([t.loc["mean", m] for t in per_seed]) for m in METRICS]
        ratio = np.mean([t.loc["mean", "3D25"] for t in per_seed]) / base if base > 0 else float("nan")
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {ratio:.2f} |")
    classes = pd.concat([t["3D50"] for t in tables["default"]], axis=1).mean(axis=1).drop("mean")
    per_class = ", ".join(f"{c} {v:.1f}" for c, v in classes.items())
    return (f"{label}: {len(seeds)} seeds ({', '.join(map(str, seeds))} + "
            f"the condition's offset) x {scenes * 10} views per condition; mean over classes, %, mean ± "
            "standard deviation over seeds.\n\n" + "\n".join(rows)
            + f"\n\nDefault renders, 3D50 per class (mean over seeds): {per_class}.")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", nargs="+", default=[SHIPPED_CHECKPOINT])
    p.add_argument("--names", nargs="+", default=[],
                   help="how RESULTS.md names each --checkpoint, in order (default: its path), e.g. "
                        "'stage E, shipped in 0b5a4ba' for a copy of an earlier shipped file")
    p.add_argument("--seeds", nargs="+", type=int, default=[8000, 8100, 8200])
    p.add_argument("--scenes", type=int, default=10, help="scenes per seed and condition (10 views each)")
    p.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_heldout"))
    p.add_argument("--no-write", action="store_true")
    p.add_argument("--render-only", action="store_true", help="make the renders, score nothing")
    args = p.parse_args(argv)
    if len(args.names) > len(args.checkpoint):
        p.error("more --names than --checkpoint files")
    folders = {(c, s): render_condition(c, s, args.scenes, args.out) for s in args.seeds for c in args.conditions}
    if args.render_only:
        return 0
    parts = []
    for i, ckpt in enumerate(args.checkpoint):
        runs = checkpoint_runs(args.out, ckpt)
        tables = {c: [score_checkpoint(ckpt, folders[c, s], runs) for s in args.seeds] for c in args.conditions}
        label = checkpoint_label(ckpt, args.names[i] if i < len(args.names) else None)
        parts.append(section(label, tables, args.seeds, args.scenes))
        print(parts[-1], flush=True)
    body = ("Each checkpoint through `fpc-infer --dataset DIR --checkpoint CKPT --no-overlays --threads 1` "
            "(no other flag: the checkpoint's size and decoding defaults, the folder's intrinsics), "
            "results at 640x480, reference 3D IoU, "
            "pose-only AP. Conditions: " + ", ".join(args.conditions) + " (RGB-D: composites over "
            "rendered sensor frames, 30 frames of their own seed per seed; photos: bench_photos.py's "
            "11 public-domain photos).\n\n" + "\n\n".join(parts))
    if not args.no_write:
        update_section("Held-out conditions (bench_heldout.py)", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
