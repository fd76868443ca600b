"""The shipped checkpoint (fastposecnn/weights/fastposecnn_cpu.pt) on freshly rendered held-out
scenes, the way a user runs it: `fpc-infer` with no flags on default 640x480 renders (it resizes
to the checkpoint's size and scales the intrinsics), then `fpc-metrics eval`; and beside it the
same scenes rendered at the checkpoint's own size. Writes the section "Shipped checkpoint
(bench_shipped.py)" of benchmarks/RESULTS.md with the training curve of benchmarks/shipped/.

    python benchmarks/bench_shipped.py [--scenes 20] [--seed 7000] [--out out/bench_shipped]
"""

import argparse
import glob
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402
from fastposecnn.checkpoint import load_checkpoint  # noqa: E402
from fastposecnn.cli import SHIPPED_CHECKPOINT  # noqa: E402
from metrics.evaluate import evaluate  # noqa: E402

SHIPPED_LOG = os.path.join(lr.ROOT, "benchmarks", "shipped")
METRICS = ("3D25", "3D50", "3D75", "5°5cm", "10°5cm", "10°10cm")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", type=int, default=20)
    p.add_argument("--seed", type=int, default=7000, help="render seed (not used in training or selection)")
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_shipped"))
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args(argv)
    model, ckpt = load_checkpoint(SHIPPED_CHECKPOINT)
    extra = ckpt.get("extra") or {}
    cfg = extra.get("train_config", {})
    size = tuple(cfg["data"]["size"])
    full = os.path.join(args.out, "heldout_640x480")
    native = os.path.join(args.out, f"heldout_{size[0]}x{size[1]}")
    lr.render(full, args.scenes, (640, 480), args.seed)
    lr.render(native, args.scenes, size, args.seed)
    infer_dir = os.path.join(args.out, "infer")
    subprocess.run([os.path.join(lr.BIN, "fpc-infer"), "--dataset", full, "--out", infer_dir, "--force",
                    "--batch", "8"], check=True, stdout=subprocess.DEVNULL)
    user = evaluate(sorted(glob.glob(os.path.join(infer_dir, "results_*.pkl")))).summary()
    own = lr.score(model, native, size, cfg["val"]["min_instance_area"])
    mean = user.loc["mean"]

    def aims(table):
        m = table.loc["mean"]
        met = m["3D25"] >= 75 and m["3D50"] >= 45 and m["5°5cm"] >= 10 and m["10°10cm"] >= 45
        return "met" if met else "not met"

    weights_mb = os.path.getsize(SHIPPED_CHECKPOINT) / 2**20
    start = extra.get("backbone_start")
    init = extra.get("init_from")
    began = (f"started from `{init['file']}` (its step {init['step']}, sha256 {init['sha256'][:12]}…)"
             if init else "")
    encoder = (f"encoder from `{start['file']}`" if start else "no pretrained encoder")
    body = (
        f"`{os.path.relpath(SHIPPED_CHECKPOINT, lr.ROOT)}` ({weights_mb:.1f} MB, float16 weights), trained by "
        f"this project with `{extra.get('recipe')}` ({size[0]}x{size[1]}, {cfg['model']['backbone']}, "
        f"{cfg['model'].get('depth', 'metric')} depth, {extra.get('step')} steps of batch "
        f"{cfg['optim']['batch_size']}, {', '.join(x for x in (began, encoder) if x)}; default score "
        f"threshold {extra.get('min_score', 0.0)}; shipped from `{extra.get('shipped_from')}`). "
        f"Scored on {10 * args.scenes} views of {args.scenes} freshly rendered scenes (seed {args.seed}, never "
        "used in training or checkpoint selection), reference 3D IoU, pose-only AP, mean over classes, %.\n\n"
        f"As a user runs it (`fpc-infer --dataset` with no other flag on 640x480 renders: resized to "
        f"{size[0]}x{size[1]}, results at 640x480):\n\n{lr.table_md(user, METRICS)}\n\n"
        f"The same scenes rendered at {size[0]}x{size[1]} (the training data's size), decoded with "
        f"min_area {cfg['val']['min_instance_area']}:\n\n{lr.table_md(own, METRICS)}\n\n"
        f"Aim (issue 16: 3D25 >= 75, 3D50 >= 45, 5°5cm >= 10, 10°10cm >= 45): {aims(own)} at the checkpoint's own size, "
        f"{aims(user)} through the 640x480 path.\n\n"
        "Training curve (validation on the first 100 views of another held-out render, in-process; "
        "log and curves in `benchmarks/shipped/`):\n\n" + "\n".join(lr.curve_lines(SHIPPED_LOG)))
    print(body)
    if not args.no_write:
        update_section("Shipped checkpoint (bench_shipped.py)", body)
    print(f"shipped: 3D25 {mean['3D25']:.1f} 3D50 {mean['3D50']:.1f} 10°10cm {mean['10°10cm']:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
