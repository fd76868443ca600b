"""The whole `fpc-infer` command on 640x480 images, as a user runs it (`--images DIR`, the shipped
checkpoint, its size, overlays on), and where its time goes -> the section "fpc-infer command
(bench_infer_command.py)" of benchmarks/RESULTS.md.

    python benchmarks/bench_infer_command.py [--images 100] [--threads N] [--checkpoint CKPT]
        [--batches 8 1] [--repeats 3]

Images: the colour images of fresh default renders (seed 7200). Wall time of the command from
start to exit (median of --repeats runs, the --batch values interleaved), and, in one process
that has imported torch already, the same run's start-up (the project's imports, checkpoint)
and the busy time of each stage: reading and resizing (reader thread), the network and
decoding (main thread), writing (pickles, overlays, JSON; writer thread). The stages overlap
(fastposecnn.inference.infer), so the busy times add up to more than the run's wall time.
"""

import argparse
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402


def in_process_split(folder, out, threads, checkpoint, batch):
    """Seconds per stage of one run inside this process (the command's decoding defaults)."""
    t0 = time.perf_counter()
    import torch
    from fastposecnn.checkpoint import load_checkpoint
    from fastposecnn.cli import SHIPPED_CHECKPOINT
    from fastposecnn.config import DECODE, checkpoint_decode
    from fastposecnn.inference import collect_inputs, network_source, run_geometry, run_inference
    from fastposecnn.model.fuse import prepare_for_inference
    if threads:
        torch.set_num_threads(threads)
    model, ckpt = load_checkpoint(checkpoint or SHIPPED_CHECKPOINT)
    network = network_source(prepare_for_inference(model), "cpu")
    size = ckpt["extra"]["train_config"]["data"]["size"]
    timings = {"start-up (imports, checkpoint)": time.perf_counter() - t0, "network": 0.0}

    def source(batch):
        t = time.perf_counter()
        outputs = network(batch)
        timings["network"] += time.perf_counter() - t
        return outputs

    t_run = time.perf_counter()
    run_inference(collect_inputs([folder]), source, out, run_geometry(None, None, tuple(size)),
                  decode_kwargs=checkpoint_decode(DECODE, ckpt), batch_size=batch, force=True,
                  progress=False, timings=timings)
    timings["run wall (stages overlapped)"] = time.perf_counter() - t_run
    timings["decode"] = timings.pop("infer") - timings["network"]
    timings["read and resize"] = timings.pop("read")
    timings["write (pickles, overlays)"] = timings.pop("write")
    return timings


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--images", type=int, default=100)
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: one per core)")
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_infer_command"))
    p.add_argument("--batches", nargs="+", type=int, default=[8, 1],
                   help="--batch values timed (the first one is also split by stage; 8 is the default)")
    p.add_argument("--repeats", type=int, default=3, help="whole-command runs per --batch value (median)")
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args(argv)
    folder = lr.image_folder(args.out, args.images, (640, 480), 7200)
    cmd = [os.path.join(lr.BIN, "fpc-infer"), "--images", folder, "--out", os.path.join(args.out, "run"), "--force"]
    cmd += ["--checkpoint", args.checkpoint] if args.checkpoint else []
    cmd += ["--threads", str(args.threads)] if args.threads else []
    load_before = os.getloadavg()[0]
    runs = {batch: [] for batch in args.batches}
    for _ in range(args.repeats):                  # interleaved: slow spells hit every setting
        for batch in args.batches:
            t0 = time.perf_counter()
            subprocess.run(cmd + ["--batch", str(batch)], check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            runs[batch].append(time.perf_counter() - t0)
    walls = {batch: float(np.median(w)) for batch, w in runs.items()}
    spans = {batch: f"{min(w):.1f}-{max(w):.1f} s" for batch, w in runs.items()}
    wall = walls[args.batches[0]]
    split = in_process_split(folder, os.path.join(args.out, "run_split"), args.threads, args.checkpoint,
                             args.batches[0])
    run_wall = split.pop("run wall (stages overlapped)")
    total = split["start-up (imports, checkpoint)"] + run_wall
    rows = ["| stage | busy s | ms / image |", "|---|---|---|"]
    for stage, sec in split.items():
        rows.append(f"| {stage} | {sec:.2f} | {1000 * sec / args.images:.1f} |")
    rows.append(f"| images, wall (stages overlapped) | {run_wall:.2f} | {1000 * run_wall / args.images:.1f} |")
    body = (f"`{' '.join(['fpc-infer', '--images', 'DIR', '--out', 'OUT'] + cmd[6:])}` on {args.images} "
            f"640x480 colour images of fresh renders (the shipped checkpoint unless stated, its size, "
            f"overlays on), torch threads {args.threads or 'default'}, `--batch {args.batches[0]}`: "
            f"**{wall:.1f} s wall, "
            f"{args.images / wall:.1f} images/s** for the whole command (start to exit; median of "
            f"{args.repeats} runs, {spans[args.batches[0]]})"
            + "".join(f"; with `--batch {b}`: {w:.1f} s ({spans[b]}), {args.images / w:.1f} images/s"
                      for b, w in walls.items() if b != args.batches[0])
            + f". 1-minute load average {load_before:.1f} before the runs. The `--batch {args.batches[0]}` run "
            f"in one process ({total:.1f} s: start-up, then the images with reading and writing on "
            f"their own threads beside the network), busy time by stage:\n\n" + "\n".join(rows)
            + f"\n\nThe rest of the command's {wall:.1f} s, {wall - total:.1f} s, is the process's own "
            "start and end: Python, its first imports (torch's above all) and torch's teardown at exit.")
    print(body)
    if not args.no_write:
        update_section("fpc-infer command (bench_infer_command.py)", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
