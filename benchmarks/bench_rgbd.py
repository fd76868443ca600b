"""fpc-infer's RGB-D mode (--depth) against its RGB mode: the shipped checkpoint on fresh held-out
renders of 1 view per scene (render seeds no training or selection pool uses), through the
commands a user runs (`datagen render`, `fpc-infer --dataset [--depth ...]`, then the scoring of
`fpc-metrics eval`: reference 3D IoU, pose-only AP), with each fpc-infer command's whole wall time
(start to exit; on the first seed, the median of --repeats rounds in which every mode's command
runs in turn; "vs rgb": the median of the rounds' ratios to the first mode's). Conditions: default 640x480 renders with their own
depth; `noisy`: the same with datagen's sensor model on the written depth (output.depth_noise=
kinect); RGB-D composites over the real capture of datagen.testing.real_capture (Middlebury
"Motorcycle", its stereo depth as the background's). Modes: the depth offsets and sizes of
postprocess/depth_pose.py, and the support-plane prior (decode setting support_plane,
postprocess/support_plane.py: snap onto the plane fitted to the depth, the RGB mode's
consensus snap), and a laptop's yaw from its screen (decode setting laptop_yaw,
postprocess/screen_yaw.py); every mode states its support_plane and laptop_yaw, so a changed
default changes no row. With several --seeds (render seeds) each cell is the mean ± sd over them. Prints the table
(mean AP, %); with --write also the section "RGB-D mode (bench_rgbd.py)" of RESULTS.md. --fit
instead fits fastposecnn.postprocess.depth_pose.SURFACE_FACTORS with the oracle (exact masks,
rotations, sizes) on renders of another seed (4242) and prints them.

    python benchmarks/bench_rgbd.py [--scenes 100] [--seeds 90210 ...] [--conditions default noisy real]
    python benchmarks/bench_rgbd.py --fit [--scenes 40] [--seed 4242]
"""

import argparse
import glob
import os
import platform
import statistics
import subprocess
import sys
import time
from datetime import date

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402
from datagen.testing.real_capture import write_motorcycle_frames  # noqa: E402
from metrics.evaluate import evaluate  # noqa: E402
from nocs.categories import NOCS  # noqa: E402
from nocs.results_io import load_result  # noqa: E402

METRICS = ("3D25", "3D50", "5°5cm", "10°10cm")
# name -> fpc-infer flags; the first is the RGB baseline the times are compared with
_NO_PLANE = ["--set", "support_plane=none"]
MODES = {
    "rgb": _NO_PLANE,
    "rgbd (category offset)": ["--depth", *_NO_PLANE],
    "rgbd, offset none": ["--depth", "--depth-offset", "none", *_NO_PLANE],
    "rgbd, half-extent": ["--depth", "--depth-offset", "half-extent", *_NO_PLANE],
    "rgbd, visible-box": ["--depth", "--depth-offset", "visible-box", *_NO_PLANE],
    "rgbd (category), scaled size": ["--depth", "--depth-size", "scaled", *_NO_PLANE],
    "rgbd + plane snap": ["--depth", "--set", "support_plane=snap", "laptop_yaw=none"],
    "rgbd + plane snap + laptop screen": ["--depth", "--set", "support_plane=snap", "laptop_yaw=screen"],
    "rgb + consensus snap": ["--set", "support_plane=snap"],
}
CONDITIONS = {"default": [], "noisy": ["output.depth_noise=kinect"], "real": None}   # render overrides


def render_condition(name, out, scenes, seed):
    folder = os.path.join(out, f"{name}_{seed}")
    extra = CONDITIONS[name] or []
    if name == "real":
        frames = os.path.join(out, "motorcycle_frames")
        if not os.path.isdir(frames):
            write_motorcycle_frames(frames)
        extra = ["--backgrounds", frames]
    lr.render(folder, scenes, (640, 480), seed, views=1, overrides=extra)
    return folder


def run_infer(dataset, out, flags):
    """fpc-infer over dataset into out -> the command's wall seconds (start to exit)."""
    t0 = time.perf_counter()
    subprocess.run([os.path.join(lr.BIN, "fpc-infer"), "--dataset", dataset, "--out", out, "--force",
                    "--no-overlays", *flags], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def score(out):
    """The mean-AP row (%) of an fpc-infer output folder, scored as fpc-metrics eval does."""
    return evaluate(sorted(glob.glob(os.path.join(out, "results_*.pkl")))).summary().loc["mean"]


def interleaved_walls(dataset, runs, rounds):
    """Wall seconds of each mode's command, the modes run in turn `rounds` times (so a slower
    stretch of a shared machine falls on all of them) -> {mode: [seconds per round]}."""
    walls = {mode: [] for mode in runs}
    for _ in range(rounds):
        for mode, out in runs.items():
            walls[mode].append(run_infer(dataset, out, MODES[mode]))
    return walls


def fit_surface_factors(out, scenes, seed):
    """{category: median of (true centre z - surface z) / visible-box offset} over the oracle's
    detections (matched to the truth of their class within 5 cm across the ray) on `scenes`
    default renders of `seed`."""
    dataset = render_condition("default", out, scenes, seed)
    runs = {}
    for offset in ("none", "visible-box"):
        runs[offset] = os.path.join(out, "fit", offset)
        subprocess.run([os.path.join(lr.BIN, "fpc-infer"), "--oracle", "--dataset", dataset, "--out",
                        runs[offset], "--force", "--no-overlays", "--depth", "--depth-offset", offset],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ratios = {}
    for path in sorted(glob.glob(os.path.join(runs["none"], "results_*.pkl"))):
        plain = load_result(path)
        boxed = load_result(os.path.join(runs["visible-box"], os.path.basename(path)))
        t_gt = plain["gt_RTs"][:, :3, 3]
        for i, (cid, t) in enumerate(zip(plain["pred_class_ids"], plain["pred_RTs"][:, :3, 3])):
            same = np.nonzero(plain["gt_class_ids"] == cid)[0]
            j = same[np.argmin(np.linalg.norm(t_gt[same] - t, axis=1))]
            offset = boxed["pred_RTs"][i, 2, 3] - t[2]
            if np.linalg.norm((t_gt[j] - t)[:2]) < 0.05 and offset > 1e-4:
                ratios.setdefault(NOCS.class_names[cid], []).append((t_gt[j, 2] - t[2]) / offset)
    return {name: round(float(np.median(v)), 2) for name, v in sorted(ratios.items())}


SECTION = "RGB-D mode (bench_rgbd.py)"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", type=int, default=None, help="scenes (1 view each) per condition "
                                                            "(default 100; --fit: 40)")
    p.add_argument("--seed", type=int, default=None, help="--fit: render seed (default 4242)")
    p.add_argument("--seeds", type=int, nargs="+", default=[90210],
                   help="render seeds (default 90210, unused by training and selection); several: "
                        "mean ± sd over them")
    p.add_argument("--fit", action="store_true", help="fit SURFACE_FACTORS instead (the oracle)")
    p.add_argument("--conditions", nargs="+", choices=list(CONDITIONS), default=["default", "real"])
    p.add_argument("--modes", nargs="+", choices=list(MODES), default=list(MODES))
    p.add_argument("--repeats", type=int, default=1, help="rounds of the modes' commands timed in turn on "
                                                          "the first seed (the median)")
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_rgbd"))
    p.add_argument("--write", action="store_true", help="also write the table to RESULTS.md")
    args = p.parse_args(argv)
    if args.fit:
        print(fit_surface_factors(args.out, args.scenes or 40, 4242 if args.seed is None else args.seed))
        return
    args.scenes = args.scenes or 100
    seeds = ", ".join(map(str, args.seeds))
    lines = [f"{platform.node()}, {os.cpu_count()} CPU cores, {date.today()}; shipped checkpoint; "
             f"{args.scenes} scenes x 1 view at 640x480 per condition, render seed{'s' * (len(args.seeds) > 1)} "
             f"{seeds}" + (" (mean ± sd over the seeds)" if len(args.seeds) > 1 else "")
             + f"; wall times on seed {args.seeds[0]}: the median of {args.repeats} round(s) of the modes in turn",
             "| condition | mode | " + " | ".join(METRICS) + " | fpc-infer wall s | vs rgb |",
             "|---" * (len(METRICS) + 4) + "|"]
    for condition in args.conditions:
        datasets = {seed: render_condition(condition, args.out, args.scenes, seed) for seed in args.seeds}
        runs = {seed: {mode: os.path.join(args.out, "runs", f"{condition}_{seed}",
                                          mode.replace(", ", "_").replace(" + ", "+").replace(" ", "-"))
                       for mode in args.modes} for seed in args.seeds}
        first = args.seeds[0]
        walls = interleaved_walls(datasets[first], runs[first], args.repeats)
        for seed in args.seeds[1:]:
            for mode, out in runs[seed].items():
                run_infer(datasets[seed], out, MODES[mode])
        base = walls[args.modes[0]]
        for mode in args.modes:
            rows = [[score(runs[seed][mode])[m] for m in METRICS] for seed in args.seeds]
            ratio = statistics.median(w / b for w, b in zip(walls[mode], base))
            lines.append(f"| {condition} | {mode} | " + " | ".join(cell(v) for v in zip(*rows))
                         + f" | {statistics.median(walls[mode]):.2f} | {100 * (ratio - 1):+.0f} % |")
            print(lines[-1], flush=True)
    print("\n".join(lines))
    if args.write:
        with open("/proc/loadavg") as f:
            load = " ".join(f.read().split()[:3])
        update_section(SECTION, lines[0] + f"; load average {load} at the end\n\n" + "\n".join(lines[1:]))


def cell(values):
    """One metric over the seeds: "mean" (one seed) or "mean ± sd" (sample sd)."""
    if len(values) == 1:
        return f"{values[0]:.1f}"
    return f"{statistics.mean(values):.1f} ± {statistics.stdev(values):.1f}"


if __name__ == "__main__":
    main()
