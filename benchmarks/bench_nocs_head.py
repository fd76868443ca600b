"""The NOCS-map decoder (model.nocs_head) against today's heads at equal steps: two fine-tunes of
the shipped checkpoint (init_weights) on the same pool with the same recipe (configs/train/
shipped_cpu.yaml, --steps steps, seed 0), one with the NOCS head added, one without; then each
checkpoint scored on a fresh held-out render (1 view per scene, a seed no training pool uses)
through the commands a user runs: `fpc-infer --dataset` in RGB and RGB-D (--depth) mode, decoded
from the heads (pose_from=heads) and, for the NOCS-head run, from the NOCS map (pose_from=nocs:
PnP + RANSAC in RGB, Umeyama + RANSAC against the depth in RGB-D), scored as `fpc-metrics eval`
does (reference 3D IoU, pose-only AP). The shipped checkpoint itself is the first row. Prints a
Markdown table (mean AP, %; "support plane": the decode setting each run used, fpc-infer's default for its mode; "by nocs": the share of detections the NOCS fit posed); --write also
writes the section "NOCS head (bench_nocs_head.py)" of RESULTS.md.

    python benchmarks/bench_nocs_head.py [--steps 300] [--scenes 40] [--seed 8500] [--pool DIR]

Without --pool, the pool is rendered (`datagen render --scenes 200 --views-per-scene 2 --seed
3300`, datagen's defaults at 640x480). Finished steps (renders, a run whose last.pt has --steps
steps, inference folders) are reused, so a rerun only completes what is missing.
"""

import argparse
import glob
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402
from fastposecnn.checkpoint import read_checkpoint  # noqa: E402
from metrics.evaluate import evaluate  # noqa: E402

METRICS = ("3D25", "3D50", "5°5cm", "10°10cm")
SHIPPED = os.path.join(lr.ROOT, "fastposecnn", "weights", "fastposecnn_cpu.pt")
RECIPE = os.path.join(lr.ROOT, "configs", "train", "shipped_cpu.yaml")
MODES = {"rgb": [], "rgbd": ["--depth"]}
SECTION = "NOCS head (bench_nocs_head.py)"
WALL_FILE = "train_wall_s.txt"   # a run's training wall seconds, beside its checkpoints/


def trained_steps(run):
    """The step of run/checkpoints/last.pt, or None when there is none."""
    path = os.path.join(run, "checkpoints", "last.pt")
    if not os.path.isfile(path):
        return None
    return read_checkpoint(path)["extra"].get("step")


def fine_tune(run, pool, steps, nocs_head, threads):
    """fpc-train of the shipped recipe from the shipped checkpoint -> (last.pt, wall seconds of its
    training, kept in run/WALL_FILE for a rerun that reuses it; None where an earlier run left none)."""
    if trained_steps(run) != steps:
        t0 = time.perf_counter()
        subprocess.run([os.path.join(lr.BIN, "fpc-train"), "--config", RECIPE, f"data.train={pool}",
                        f"init_weights={SHIPPED}", f"model.nocs_head={'true' if nocs_head else 'false'}",
                        f"schedule.stage2_steps={steps}", f"optim.warmup_steps={max(1, steps // 10)}",
                        f"schedule.ckpt_every_steps={steps}", "data.val=null", f"threads={threads}",
                        "seed=0", f"output_dir={run}", "--force"], check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        with open(os.path.join(run, WALL_FILE), "w") as f:
            f.write(f"{wall:.1f}\n")
    else:
        wall_path = os.path.join(run, WALL_FILE)
        wall = float(open(wall_path).read()) if os.path.isfile(wall_path) else None
    return os.path.join(run, "checkpoints", "last.pt"), wall


def infer_and_score(checkpoint, dataset, out, flags, threads):
    """fpc-infer --dataset with `flags` into out (reused when done) -> (mean-AP row (%), share of
    detections posed by the NOCS fit, or None for heads decoding, the support_plane it decoded with)."""
    if not os.path.isfile(os.path.join(out, "detections.json")):
        subprocess.run([os.path.join(lr.BIN, "fpc-infer"), "--checkpoint", checkpoint, "--dataset", dataset,
                        "--out", out, "--force", "--no-overlays", "--threads", str(threads), *flags],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(os.path.join(out, "detections.json")) as f:
        record = json.load(f)
    dets = [d for im in record["images"] for d in im["detections"]]
    fitted = [d["pose_from"] == "nocs" for d in dets if "pose_from" in d]
    share = 100.0 * sum(fitted) / len(fitted) if fitted else None
    mean = evaluate(sorted(glob.glob(os.path.join(out, "results_*.pkl")))).summary().loc["mean"]
    return mean, share, record["run"]["decode"].get("support_plane", "none")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=300, help="fine-tuning steps of each run (default 300)")
    p.add_argument("--scenes", type=int, default=40, help="held-out scenes, 1 view each (default 40)")
    p.add_argument("--seed", type=int, default=8500, help="held-out render seed (default 8500)")
    p.add_argument("--pool", default=None, help="training pool (NOCS layout with _coord.png); default: "
                                                "a render of 200 scenes x 2 views, seed 3300")
    p.add_argument("--threads", type=int, default=1, help="torch threads of every command (default 1)")
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_nocs_head"))
    p.add_argument("--write", action="store_true", help="also write the table to RESULTS.md")
    args = p.parse_args(argv)
    pool = args.pool
    if pool is None:
        pool = os.path.join(args.out, "pool_3300")
        lr.render(pool, 200, (640, 480), 3300, views=2)
    heldout = os.path.join(args.out, f"heldout_{args.seed}")
    lr.render(heldout, args.scenes, (640, 480), args.seed, views=1)
    runs = {"shipped": (SHIPPED, None)}
    for head in ("off", "on"):
        runs[f"+{args.steps} steps, NOCS head {head}"] = fine_tune(os.path.join(args.out, f"train_{head}"), pool,
                                                                  args.steps, head == "on", args.threads)
    lines = [f"shipped checkpoint fine-tuned {args.steps} steps (batch 8, 160x120, seed 0) on {pool}, "
             f"with and without the NOCS head; held-out: {args.scenes} scenes x 1 view at 640x480, render "
             f"seed {args.seed}; {args.threads} torch thread(s)",
             "| checkpoint | mode | poses from | support plane | " + " | ".join(METRICS) + " | by nocs | train wall s |",
             "|---" * (len(METRICS) + 6) + "|"]
    for name, (checkpoint, wall) in runs.items():
        decodings = ("heads", "nocs") if name.endswith("head on") else ("heads",)
        for mode, flags in MODES.items():
            for pose_from in decodings:
                out = os.path.join(args.out, "infer", name.split(",")[-1].strip().replace(" ", "_"),
                                   f"{mode}_{pose_from}")
                mean, share, plane = infer_and_score(checkpoint, heldout, out, flags + ["--set", f"pose_from={pose_from}"],
                                              args.threads)
                lines.append(f"| {name} | {mode} | {pose_from} | {plane} | " + " | ".join(f"{mean[m]:.1f}" for m in METRICS)
                             + f" | {'' if share is None else f'{share:.0f} %'} | {'' if wall is None else f'{wall:.0f}'} |")
                print(lines[-1], flush=True)
    print("\n".join(lines))
    if args.write:
        update_section(SECTION, lines[0] + "\n\n" + "\n".join(lines[1:]))


if __name__ == "__main__":
    main()
