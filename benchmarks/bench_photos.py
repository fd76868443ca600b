"""Detections on real photos that hold none of the six categories, against the score threshold,
and what each threshold costs in AP on held-out renders -> the section "Photos without objects
(bench_photos.py)" of benchmarks/RESULTS.md.

    python benchmarks/bench_photos.py [--checkpoint CKPT] [--heldout DIR] [--out out/bench_photos]

The photos are the public-domain ones that ship in scikit-image and matplotlib (PHOTOS), of
several sizes, given to `fpc-infer --images` with no other flag; the held-out renders
(default: 100 fresh 640x480 views, seed 7100) go through `fpc-infer --dataset` once at threshold
0, and each threshold's AP is that run with the lower-scored detections removed, which is what
`--set min_score=T` returns.
"""

import argparse
import glob
import json
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402
from datagen.scene.photo_sets import write_photo_folder  # noqa: E402
from metrics.evaluate import evaluate  # noqa: E402
from nocs.results_io import load_result  # noqa: E402

# skimage.data photos without a bottle, bowl, camera, can, laptop or mug (not coffee, camera)
SKIMAGE_PHOTOS = ("astronaut", "chelsea", "horse", "rocket", "stereo_motorcycle", "hubble_deep_field",
                  "coins", "brick", "grass", "gravel")
THRESHOLDS = (0.0, 0.3, 0.5, 0.6, 0.7, 0.75, 0.8, 0.9)
PRED_KEYS = ("pred_class_ids", "pred_scores", "pred_RTs", "pred_scales", "pred_bboxes")


def write_photos(folder):
    """Write the photos as PNG files into folder -> their names (datagen.scene.photo_sets reads them)."""
    return write_photo_folder(folder, SKIMAGE_PHOTOS + ("grace_hopper",))


def infer(args, inputs, out):
    cmd = [os.path.join(lr.BIN, "fpc-infer"), *inputs, "--out", out, "--force", "--set", "min_score=0"]
    if args.checkpoint:
        cmd += ["--checkpoint", args.checkpoint]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return json.load(open(os.path.join(out, "detections.json")))


def above(result, threshold):
    """A result dict with the predictions scored below `threshold` removed."""
    keep = np.asarray(result["pred_scores"]) >= threshold
    return {**result, **{k: np.asarray(result[k])[keep] for k in PRED_KEYS if k in result}}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", default=None, help="default: the shipped checkpoint")
    p.add_argument("--heldout", default=None, help="NOCS-layout renders (default: rendered fresh)")
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_photos"))
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args(argv)
    photos_dir = os.path.join(args.out, "photos")
    names = write_photos(photos_dir)
    report = infer(args, ["--images", photos_dir], os.path.join(args.out, "infer_photos"))
    scores = [[d["score"] for d in im["detections"]] for im in report["images"]]
    heldout = args.heldout or os.path.join(args.out, "heldout_640x480")
    if args.heldout is None:
        lr.render(heldout, 10, (640, 480), 7100)
    infer_dir = os.path.join(args.out, "infer_heldout")
    infer(args, ["--dataset", heldout], infer_dir)
    results = [load_result(f) for f in sorted(glob.glob(os.path.join(infer_dir, "results_*.pkl")))]
    rows = ["| score threshold | detections on the 11 photos | per photo | held-out 3D25 | 3D50 | 10°10cm |",
            "|---|---|---|---|---|---|"]
    for t in THRESHOLDS:
        n = sum(sum(s >= t for s in per) for per in scores)
        mean = evaluate([above(r, t) for r in results]).summary().loc["mean"]
        rows.append(f"| {t:g} | {n} | {n / len(names):.2f} | {mean['3D25']:.1f} | {mean['3D50']:.1f} | "
                    f"{mean['10°10cm']:.1f} |")
    per_photo = ", ".join(f"{name} {sum(s >= 0.0 for s in per)}" for name, per in zip(names, scores))
    body = (f"Checkpoint: `{args.checkpoint or 'the shipped one'}`. Photos (public domain, from "
            f"scikit-image and matplotlib, {len(names)} of several sizes, none of the six "
            f"categories): {', '.join(names)}, through `fpc-infer --images` (each photo's CAMERA "
            f"intrinsics scaled to its size). Held-out: {len(results)} views of `{os.path.relpath(heldout, lr.ROOT)}` "
            "through `fpc-infer --dataset`; mean AP over the six classes, %, reference 3D IoU, "
            "pose-only. Detections per photo at threshold 0: " + per_photo + ".\n\n" + "\n".join(rows))
    print(body)
    if not args.no_write:
        update_section("Photos without objects (bench_photos.py)", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
