"""`datagen labels` rate on a stand-in of the NOCS release: fresh 640x480 renders (a seed no
training uses) stripped to the release's CAMERA layout with sensor-like depth
(datagen.testing.release_layout), labelled back through the command with 1 and 2 workers; views/s
of the whole command (start-up included) -> the section "Release labelling (bench_labels.py)" of
benchmarks/RESULTS.md. Take it with nothing else running.

    python benchmarks/bench_labels.py [--scenes 20] [--views 3] [--workers 1 2] [--no-write]
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.results_md import update_section  # noqa: E402
from datagen.testing.release_layout import strip_to_release  # noqa: E402

SECTION = "Release labelling (bench_labels.py)"
BIN = os.path.dirname(sys.executable)


def run(argv):
    """Run a console script of this project -> (seconds, stdout); exits on failure."""
    env = dict(os.environ, PYOPENGL_PLATFORM="egl")
    t0 = time.perf_counter()
    proc = subprocess.run([os.path.join(BIN, argv[0])] + [str(a) for a in argv[1:]],
                          capture_output=True, text=True, env=env)
    seconds = time.perf_counter() - t0
    if proc.returncode not in (0, 1):
        sys.exit(f"{argv[0]} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return seconds, proc.stdout


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenes", type=int, default=20)
    p.add_argument("--views", type=int, default=3)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--seed", type=int, default=7300)
    p.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md as it is")
    args = p.parse_args(argv)
    with open("/proc/loadavg") as f:
        load_before = f.read().split()[:3]
    work = tempfile.mkdtemp(prefix="bench_labels_")
    try:
        render = os.path.join(work, "render")
        run(["datagen", "render", "--scenes", args.scenes, "--views-per-scene", args.views,
             "--size", "640x480", "--seed", args.seed, "--out", render, "--quiet"])
        rows = []
        for workers in args.workers:
            stand_in = os.path.join(work, f"release_{workers}")
            models = strip_to_release(render, stand_in, "camera", noise=True)
            seconds, out = run(["datagen", "labels", stand_in, "--models", models,
                                "--workers", workers])
            views = args.scenes * args.views
            own = re.search(r"\(([\d.]+) views/s\)", out)
            instances = re.search(r"\((\d+) instances: .*?(\d+) left out\)", out)
            rows.append((workers, views, seconds, views / seconds, float(own.group(1)) if own else float("nan"),
                         f"{instances.group(1)} ({instances.group(2)} left out)" if instances else "?"))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    with open("/proc/loadavg") as f:
        load_after = f.read().split()[:3]
    lines = ["| workers | views | instances labelled | seconds (whole command) | views/s (whole command) "
             "| views/s (labelling, as the command reports it) |", "|---|---:|---|---:|---:|---:|"]
    lines += [f"| {w} | {v} | {n} | {s:.1f} | {r:.2f} | {own:.2f} |" for w, v, s, r, own, n in rows]
    body = (f"`datagen labels` on {args.scenes} scenes x {args.views} views of fresh 640x480 renders "
            f"(seed {args.seed}) stripped to the CAMERA release layout with sensor-like depth "
            f"(datagen.testing.release_layout.sensor_noise); load average {' '.join(load_before)} "
            f"before, {' '.join(load_after)} after.\n\n" + "\n".join(lines) + "\n\n"
            f"At the best rate, CAMERA train's 275,000 views take "
            f"{275000 / max(row[4] for row in rows) / 3600:.1f} h on this machine at the labelling rate.")
    print(body)
    if not args.no_write:
        update_section(SECTION, body)


if __name__ == "__main__":
    main()
