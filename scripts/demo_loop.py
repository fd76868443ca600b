"""The whole loop on the embedded default, in one command (under ten minutes on two CPU cores):

render a small training and validation set (procedural meshes and backgrounds, no download)
and the validation set's preview sheet,
train briefly with the small CPU recipe, run `fpc-infer` on the validation set, score it with
`fpc-metrics eval`, compare with the published numbers with `fpc-metrics compare`, and print
the table and the paths of the plots. A few hundred CPU steps leave the scores near zero: the
point is the loop; benchmarks/bench_learning.py trains the small recipe for 20 minutes and shows
the learning curve.

    python scripts/demo_loop.py [--out out/demo_loop] [--train-scenes 40] [--val-scenes 10]
                                [--steps 400] [--fresh]
"""

import argparse
import glob
import os
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.dirname(sys.executable)


def step(title, args, log_dir):
    """Run one console script of this project, its output in <log_dir>/<name>.log; exit on failure."""
    name = title.replace(" ", "_").replace("(", "").replace(")", "")
    t0 = time.perf_counter()
    print(f"== {title}", flush=True)
    os.makedirs(log_dir, exist_ok=True)
    log = os.path.join(log_dir, f"{name}.log")
    with open(log, "w") as f:
        proc = subprocess.run([os.path.join(BIN, args[0])] + args[1:], stdout=f, stderr=subprocess.STDOUT,
                              env=dict(os.environ, PYOPENGL_PLATFORM=os.environ.get("PYOPENGL_PLATFORM", "egl")))
    if proc.returncode != 0:
        with open(log) as f:
            tail = f.read()[-2000:]
        print(tail, file=sys.stderr)
        sys.exit(f"demo_loop: {title} failed (exit {proc.returncode}); log: {log}")
    print(f"   done in {time.perf_counter() - t0:.0f} s (log {os.path.relpath(log, ROOT)})", flush=True)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=os.path.join(ROOT, "out", "demo_loop"))
    p.add_argument("--train-scenes", type=int, default=40, help="10 views each")
    p.add_argument("--val-scenes", type=int, default=10, help="10 views each; enough that every class has GT")
    p.add_argument("--size", default="160x120", help="render and training size WxH")
    p.add_argument("--steps", type=int, default=400, help="training steps (a quarter mask-only)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fresh", action="store_true", help="delete --out first")
    args = p.parse_args(argv)
    out = os.path.abspath(args.out)
    if args.fresh and os.path.isdir(out):
        shutil.rmtree(out)
    t0 = time.perf_counter()
    logs = os.path.join(out, "logs")
    train_dir, val_dir = os.path.join(out, "data", "train"), os.path.join(out, "data", "val")
    w, h = (int(v) for v in args.size.lower().split("x"))
    for title, folder, scenes, seed in (("datagen render (train)", train_dir, args.train_scenes, 100 + args.seed),
                                        ("datagen render (val)", val_dir, args.val_scenes, 200 + args.seed)):
        if not os.path.isfile(os.path.join(folder, "manifest.json")):
            step(title, ["datagen", "render", "--scenes", str(scenes), "--out", folder, "--size", args.size,
                         "--seed", str(seed), "--workers", "2", "--quiet"], logs)
    preview = os.path.join(out, "preview.png")
    step("datagen preview", ["datagen", "preview", val_dir, "--out", preview, "--views", "4"], logs)
    run_dir = os.path.join(out, "train")
    s1 = args.steps // 4
    step("fpc-train", ["fpc-train", "--config", os.path.join(ROOT, "configs", "train", "cpu_small.yaml"),
                       f"data.train={train_dir}", f"data.val={val_dir}", f"output_dir={run_dir}",
                       f"data.size=[{w},{h}]", f"schedule.stage1_steps={s1}",
                       f"schedule.stage2_steps={args.steps - s1}", f"schedule.val_every_steps={args.steps}",
                       f"seed={args.seed}"], logs)
    infer_dir, eval_dir, cmp_dir = (os.path.join(out, d) for d in ("infer", "eval", "compare"))
    for d in (infer_dir,):
        if os.path.isdir(d):
            shutil.rmtree(d)
    step("fpc-infer", ["fpc-infer", "--checkpoint", os.path.join(run_dir, "checkpoints", "last.pt"),
                       "--dataset", val_dir, "--out", infer_dir, "--intrinsics", "camera", "--batch", "4",
                       "--set", f"min_area={max(10, round(64 * w * h / (640 * 480)))}"], logs)
    step("fpc-metrics eval", ["fpc-metrics", "eval", infer_dir, "--out", eval_dir, "--force"], logs)
    step("fpc-metrics compare", ["fpc-metrics", "compare", eval_dir, "--out", cmp_dir, "--force"], logs)
    table = os.path.join(cmp_dir, "comparison.md")
    if os.path.isfile(table):
        print(open(table).read())
    summary = os.path.join(eval_dir, "summary.csv")
    if os.path.isfile(summary):
        import pandas as pd

        print("fpc-metrics eval, validation views (AP %):")
        print(pd.read_csv(summary, index_col=0).round(1).to_string())
    print("plots:")
    for png in [preview, os.path.join(run_dir, "curves.png")] + sorted(glob.glob(os.path.join(eval_dir, "**", "*.png"), recursive=True)) \
            + sorted(glob.glob(os.path.join(cmp_dir, "*.png"))):
        print("  " + os.path.relpath(png, os.getcwd()))
    print(f"demo_loop: done in {(time.perf_counter() - t0) / 60:.1f} min -> {os.path.relpath(out, os.getcwd())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
