"""The main job on the embedded default, in one command (under ten minutes on two CPU cores):

1. the loop: render a small training and validation set (procedural meshes and backgrounds, no
   download) and the validation set's preview sheet, train briefly with the small CPU recipe,
   `fpc-infer` with that checkpoint, `fpc-metrics eval` (a few hundred steps learn little: this
   part shows the commands working together);
2. a network that works: the checkpoint this project trained and ships
   (fastposecnn/weights/fastposecnn_cpu.pt) on freshly rendered held-out scenes at the default
   640x480, through `fpc-infer` with no checkpoint or size flag, `fpc-metrics eval` and
   `fpc-metrics compare` beside the published numbers;
then print both tables, the comparison, and the paths of the plots, overlays and reports.

    python scripts/demo_loop.py [--out out/demo] [--train-scenes 40] [--val-scenes 10]
                                [--heldout-scenes 10] [--steps 300] [--fresh]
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
sys.path.insert(0, ROOT)
from nocs.dataset_io import MANIFEST_NAME  # noqa: E402


def step(title, args, log_dir, name):
    """Run one console script of this project, its output in <log_dir>/<name>.log (a plain file
    name, e.g. fpc-infer_loop); exit on failure."""
    t0 = time.perf_counter()
    print(f"== {title}", flush=True)
    os.makedirs(log_dir, exist_ok=True)
    log = os.path.join(log_dir, f"{name}.log")
    with open(log, "w") as f:
        proc = subprocess.run([os.path.join(BIN, args[0])] + [str(a) for a in args[1:]], stdout=f,
                              stderr=subprocess.STDOUT,
                              env=dict(os.environ, PYOPENGL_PLATFORM=os.environ.get("PYOPENGL_PLATFORM", "egl")))
    if proc.returncode != 0:
        with open(log) as f:
            tail = f.read()[-2000:]
        print(tail, file=sys.stderr)
        sys.exit(f"demo_loop: {title} failed (exit {proc.returncode}); log: {log}")
    print(f"   done in {time.perf_counter() - t0:.0f} s (log {os.path.relpath(log, ROOT)})", flush=True)


def render(title, folder, scenes, size, seed, logs, name):
    if not os.path.isfile(os.path.join(folder, MANIFEST_NAME)):
        step(title, ["datagen", "render", "--scenes", scenes, "--out", folder, "--size", size,
                     "--seed", seed, "--workers", "2", "--quiet"], logs, name)


def mean_table(summary_csv, title):
    import pandas as pd

    table = pd.read_csv(summary_csv, index_col=0)
    cols = [c for c in ("3D25", "3D50", "3D75", "5°5cm", "10°5cm", "10°10cm") if c in table.columns]
    print(f"{title} (AP %):")
    print(table[cols].round(1).to_string())


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=os.path.join(ROOT, "out", "demo"))
    p.add_argument("--train-scenes", type=int, default=40, help="10 views each")
    p.add_argument("--val-scenes", type=int, default=10, help="10 views each; enough that every class has GT")
    p.add_argument("--heldout-scenes", type=int, default=10, help="640x480 scenes for the shipped checkpoint")
    p.add_argument("--size", default="160x120", help="render and training size WxH of the loop")
    p.add_argument("--steps", type=int, default=300, help="training steps of the loop (the small recipe, shortened)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fresh", action="store_true", help="delete --out first")
    args = p.parse_args(argv)
    out = os.path.abspath(args.out)
    if args.fresh and os.path.isdir(out):
        shutil.rmtree(out)
    t0 = time.perf_counter()
    logs = os.path.join(out, "logs")
    data = os.path.join(out, "data")
    train_dir, val_dir, held_dir = (os.path.join(data, d) for d in ("train", "val", "heldout_640x480"))
    w, h = (int(v) for v in args.size.lower().split("x"))

    print("-- 1. the loop: render, train briefly, infer, evaluate", flush=True)
    render("datagen render (train)", train_dir, args.train_scenes, args.size, 100 + args.seed, logs, "datagen_render_train")
    render("datagen render (val)", val_dir, args.val_scenes, args.size, 200 + args.seed, logs, "datagen_render_val")
    preview = os.path.join(out, "preview.png")
    step("datagen preview", ["datagen", "preview", val_dir, "--out", preview, "--views", "4"], logs, "datagen_preview")
    run_dir = os.path.join(out, "train")
    step("fpc-train", ["fpc-train", "--config", os.path.join(ROOT, "configs", "train", "cpu_small.yaml"),
                       f"data.train={train_dir}", f"data.val={val_dir}", f"output_dir={run_dir}",
                       f"data.size=[{w},{h}]", "data.crop=null", "schedule.stage1_steps=0",
                       f"schedule.stage2_steps={args.steps}", f"schedule.val_every_steps={args.steps}",
                       f"seed={args.seed}", "--force"], logs, "fpc-train")
    loop_infer, loop_eval = os.path.join(out, "loop_infer"), os.path.join(out, "loop_eval")
    step("fpc-infer (the loop's checkpoint)", ["fpc-infer", "--checkpoint", os.path.join(run_dir, "checkpoints", "last.pt"),
                                               "--dataset", val_dir, "--out", loop_infer, "--batch", "4",
                                               "--force"], logs, "fpc-infer_loop")
    step("fpc-metrics eval (the loop)", ["fpc-metrics", "eval", loop_infer, "--out", loop_eval, "--force"], logs, "fpc-metrics_eval_loop")

    print("-- 2. the shipped checkpoint on fresh 640x480 scenes", flush=True)
    render("datagen render (held-out, 640x480)", held_dir, args.heldout_scenes, "640x480", 300 + args.seed, logs, "datagen_render_heldout")
    infer_dir, eval_dir, cmp_dir = (os.path.join(out, d) for d in ("infer", "eval", "compare"))
    step("fpc-infer (shipped checkpoint)", ["fpc-infer", "--dataset", held_dir, "--out", infer_dir,
                                            "--batch", "4", "--force"], logs, "fpc-infer_shipped")
    step("fpc-metrics eval (shipped)", ["fpc-metrics", "eval", infer_dir, "--out", eval_dir, "--force"], logs, "fpc-metrics_eval_shipped")
    step("fpc-metrics compare", ["fpc-metrics", "compare", eval_dir, "--dataset", "CAMERA25", "--modality", "all", "--out", cmp_dir,
                                 "--force"], logs, "fpc-metrics_compare")

    print()
    mean_table(os.path.join(loop_eval, "summary.csv"), f"1. the loop: {args.steps} training steps, validation views")
    print()
    mean_table(os.path.join(eval_dir, "summary.csv"),
               f"2. the shipped checkpoint, {10 * args.heldout_scenes} fresh held-out 640x480 views")
    table = os.path.join(cmp_dir, "comparison.md")
    if os.path.isfile(table):
        text = open(table, encoding="utf-8").read()
        head, _, rest = text.partition("\n## ")
        means = rest.split("\n### ")[1] if "\n### " in rest else rest   # the first "Mean over classes"
        print("\n" + head.strip() + "\n\n## " + rest.split("\n", 1)[0] + "\n\n### " + means.strip()
              + f"\n\n(differences, class-wise tables and sources: {os.path.relpath(table, os.getcwd())})")
    print("\nplots and reports:")
    for path in ([preview, os.path.join(run_dir, "curves.png"), os.path.join(eval_dir, "report.html"),
                  os.path.join(cmp_dir, "report.html")] + sorted(glob.glob(os.path.join(eval_dir, "*.png")))
                 + sorted(glob.glob(os.path.join(cmp_dir, "*.png")))):
        print("  " + os.path.relpath(path, os.getcwd()))
    overlays = sorted(glob.glob(os.path.join(infer_dir, "overlays", "*.png")))
    print(f"overlays of the shipped checkpoint ({len(overlays)}): {os.path.relpath(os.path.join(infer_dir, 'overlays'), os.getcwd())}/"
          + (f", e.g. {os.path.relpath(overlays[0], os.getcwd())}" if overlays else ""))
    print(f"demo_loop: done in {(time.perf_counter() - t0) / 60:.1f} min -> {os.path.relpath(out, os.getcwd())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
