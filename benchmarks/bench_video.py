"""`fpc-infer --video` on a 640x480 video as a user runs it (the shipped checkpoint at its size,
160x120, overlays into the MP4 on): frames/s of the whole command and in steady state ->
with --write, the section "fpc-infer --video (bench_video.py)" of benchmarks/RESULTS.md.

    python benchmarks/bench_video.py [--frames 300] [--threads N] [--batches 1 4] [--repeats 3] [--write]

The video: --frames renders of a camera circling one default scene (seed 7300;
scripts/orbit_video.py), 30 frames/s, mp4v. Per --batch value (runs interleaved, median of
--repeats): the whole command's wall time from start to exit (imports, checkpoint, every frame,
the folder published) as frames/s, and the two rates the command prints: over the stream (from
opening the video to the last frame done) and steady (past the first tenth of the frames).
"""

import argparse
import os
import re
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402

SECTION = "fpc-infer --video (bench_video.py)"
RATES = re.compile(r"([\d.]+) frames/s over the stream(?:, ([\d.]+) frames/s steady)?")


def orbit_video(path, frames, seed=7300):
    """Render the benchmark's video (640x480, `frames` frames) to `path` unless it is there."""
    if os.path.isfile(path):
        return path
    from scripts.orbit_video import render_orbit_video
    return render_orbit_video(path, frames, seed=seed)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: one per core)")
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--batches", nargs="+", type=int, default=[1, 4],
                   help="--batch values timed (4 is the stream default)")
    p.add_argument("--repeats", type=int, default=3, help="whole-command runs per --batch value (median)")
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_video"))
    p.add_argument("--write", action="store_true", help="write the section of benchmarks/RESULTS.md")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    video = orbit_video(os.path.join(args.out, f"orbit_{args.frames}.mp4"), args.frames)
    cmd = [os.path.join(lr.BIN, "fpc-infer"), "--video", video, "--out", os.path.join(args.out, "run"), "--force"]
    cmd += ["--checkpoint", args.checkpoint] if args.checkpoint else []
    cmd += ["--threads", str(args.threads)] if args.threads else []
    load_before = os.getloadavg()
    runs = {batch: [] for batch in args.batches}
    for _ in range(args.repeats):                  # interleaved: slow spells hit every setting
        for batch in args.batches:
            t0 = time.perf_counter()
            proc = subprocess.run(cmd + ["--batch", str(batch)], check=True, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            stream, steady = RATES.search(proc.stdout).groups()
            runs[batch].append((wall, float(stream), float(steady or "nan")))
    load_after = os.getloadavg()
    rows = ["| --batch | command wall s | whole command frames/s | over the stream frames/s | "
            "steady frames/s |", "|---|---|---|---|---|"]
    for batch, got in runs.items():
        wall, stream, steady = (float(np.median(col)) for col in zip(*got))
        rows.append(f"| {batch} | {wall:.1f} | {args.frames / wall:.1f} | {stream:.1f} | {steady:.1f} |")
    body = (f"`{' '.join(['fpc-infer', '--video', 'FILE', '--out', 'OUT'] + cmd[6:])} --batch B` on a "
            f"{args.frames}-frame 640x480 video of renders (a camera circling one scene), the shipped "
            f"checkpoint unless stated (160x120), overlays on, torch threads {args.threads or 'default'}; "
            f"median of {args.repeats} run(s) per --batch, interleaved. Load average (1, 5, 15 min) "
            + "{:.1f}, {:.1f}, {:.1f} before the runs, {:.1f}, {:.1f}, {:.1f} after.\n\n".format(*load_before, *load_after)
            + "\n".join(rows))
    print(body)
    if args.write:
        update_section(SECTION, body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
