"""Inference speed of FastPoseCNN, stage by stage, as the paper's timing table.

    python benchmarks/bench_inference.py --size WxH --device cpu|cuda [--checkpoint CKPT]
        [--batch B] [--runs N] [--warmup N] [--dataset DIR] [--amp none|fp16|bf16]
        [--model KEY=VALUE ...] [--no-write]

The network runs on real images (the first views of --dataset, else random pixels: its cost does
not depend on content). An untrained network's masks are noise, so post-processing is fed
realistic work instead: the network's outputs with the mask logits and fields replaced by those
of known instances (the --dataset views' instance masks and classes, else 3-6 random ellipses per
image), in the same stride-4 form the inference pipeline decodes. Each stage is timed with the
device synchronised before and after, warm, over --runs runs; the table holds medians.
The last line: `inference WxH <device>: <ms> ms/image (<fps> fps), post-processing <p>%`.
"""

import argparse
import os
import statistics
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks.results_md import update_section  # noqa: E402
from nocs.cameras import CAMERA  # noqa: E402
from nocs.dataset_io import find_views, read_color, read_mask  # noqa: E402
from nocs.label_io import load_label  # noqa: E402
from nocs.resize import resize_image, resize_nearest  # noqa: E402
from fastposecnn.checkpoint import load_checkpoint  # noqa: E402
from fastposecnn.config import DECODE  # noqa: E402
from fastposecnn.model import FastPoseCNN, prepare_for_inference  # noqa: E402
from fastposecnn.model.outputs import POSE_FIELDS  # noqa: E402
from fastposecnn.postprocess.decode import STAGES as DECODE_STAGES, decode, make_generator  # noqa: E402
from fastposecnn.preprocess import network_input  # noqa: E402
from fastposecnn.testing.synthetic_outputs import ellipse_scene, raw_outputs_from_instances  # noqa: E402

STAGES = ("feature extractor",) + DECODE_STAGES
# FastPoseCNN paper (Davalos and Aminian, arXiv 2406.11063), Table "Total Model Time-Breakdown",
# in ms, rounded to 0.1 (18.570, 2.660, 12.894, 4.808, 3.769; total 43.355 "(23fps)"). The paper
# names no GPU for these timings (its voting needs CUDA) and lists no mask-breaking time; its five
# stages sum to 42.7 ms, not the 43.4 ms total.
PAPER_MS = {"feature extractor": 18.6, "class compression": 2.7, "mask breaking": None,
            "hough voting": 12.9, "aggregation": 4.8, "RT calculation": 3.8, "total": 43.4}
PAPER_COLUMN = "paper (ms/image, GPU not named)"
AMP = {"none": None, "fp16": torch.float16, "bf16": torch.bfloat16}


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--size", default="640x480", help="WxH of the images")
    p.add_argument("--device", default="cpu")
    p.add_argument("--checkpoint", default=None, help="time this model instead of the default")
    p.add_argument("--batch", type=int, default=1)
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--dataset", default=None, help="rendered NOCS-layout folder for images + masks")
    p.add_argument("--amp", choices=sorted(AMP), default="none",
                   help="autocast dtype of the network (CUDA, or CPU: bf16 uses AMX where present)")
    p.add_argument("--model", nargs="+", default=[], metavar="KEY=VALUE",
                   help="model config overrides for an untrained model (e.g. pyramid_channels=256)")
    p.add_argument("--sets", type=int, default=10,
                   help="different batches (views / blob layouts) the timed runs cycle through")
    p.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads (default: torch's, one per core)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-write", action="store_true", help="do not update benchmarks/RESULTS.md")
    args = p.parse_args(argv)
    try:
        args.width, args.height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        p.error(f"--size {args.size!r}: expected WxH")
    return args


def load_inputs(args, rng):
    """-> (S*B, H, W, 3) uint8 images, S*B (H, W) int64 instance maps and class-id arrays, where
    S = --sets batches of different content (timed runs cycle through them)."""
    W, H, B = args.width, args.height, args.batch * args.sets
    if args.dataset:
        views = find_views(args.dataset)
        if not views:
            raise SystemExit(f"error: {args.dataset}: no views found")
        views = [views[i] for i in np.linspace(0, len(views) - 1, B).round().astype(int)]
        images, maps, cids = [], [], []
        for v in views:
            images.append(resize_image(read_color(v + "_color.png"), (W, H)))
            m = resize_nearest(read_mask(v + "_mask.png"), (W, H))
            label = load_label(v + "_label.pkl")
            imap = np.zeros((H, W), np.int64)
            for j, inst in enumerate(label["instance_ids"]):
                imap[m == inst] = j + 1
            maps.append(imap)
            cids.append(np.asarray(label["class_ids"], np.int64))
        return (np.stack(images), maps, cids,
                f"{len(set(views))} rendered view(s) of {args.dataset} (their instance masks)")
    images = rng.integers(0, 256, (B, H, W, 3), dtype=np.uint8)
    maps, cids = [], []
    for _ in range(B):
        m, c = ellipse_scene(H, W, int(rng.integers(3, 7)), rng)
        maps.append(m)
        cids.append(c)
    return images, maps, cids, "random images; 3-6 random ellipse instances per image"


def seeded_outputs(net_out, maps, cids, rng):
    """The network's stride-form outputs with known instances drawn in (same shapes)."""
    full, _ = raw_outputs_from_instances(np.stack(maps), cids, rng, noise=0.05)
    dev = net_out["mask"].device
    out = {"mask": full["mask"].to(dev), "stride": net_out["stride"]}
    for k in POSE_FIELDS:
        h, w = net_out[k].shape[-2:]
        s = net_out["stride"]
        t = F.pad(full[k], (0, w * s - full[k].shape[-1], 0, h * s - full[k].shape[-2]))
        out[k] = F.avg_pool2d(t, s).to(dev)
    return out


def main(argv=None):
    args = parse_args(argv)
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        print(f"skipped: --device {args.device} but CUDA is not available here")
        return 0
    if device.type == "cuda":
        torch.backends.cudnn.benchmark = True
    if args.threads:
        torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)
    load_start = os.getloadavg()[0]
    if args.checkpoint:
        model, ckpt = load_checkpoint(args.checkpoint, device)
        model_desc = f"checkpoint {args.checkpoint}"
    else:
        cfg = {}
        for item in args.model:
            k, v = item.split("=", 1)
            cfg[k] = v.lower() == "true" if v.lower() in ("true", "false") else (
                int(v) if v.lstrip("-").isdigit() else v)
        torch.manual_seed(args.seed)
        model = FastPoseCNN(**cfg).to(device).eval()
        model_desc = "untrained"
    net = prepare_for_inference(model, channels_last=True)
    images, maps, cids, input_desc = load_inputs(args, rng)
    B = args.batch
    xs = [network_input(images[i * B:(i + 1) * B], device).contiguous(memory_format=torch.channels_last)
          for i in range(args.sets)]
    x = xs[0]
    K = torch.as_tensor(CAMERA.resized(args.width, args.height).K, dtype=torch.float32,
                        device=device).expand(B, 3, 3)
    dcfg = {**DECODE, "masks": False}
    amp = AMP[args.amp]

    def sync():
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    def network(x):
        with torch.autocast(device.type, dtype=amp, enabled=amp is not None):
            return net(x, full_resolution=False, K=K[:x.shape[0]])

    def encoder_only(x):
        with torch.autocast(device.type, dtype=amp, enabled=amp is not None):
            return net.encoder(net.pad(x))

    with torch.inference_mode():
        seeded_sets = [seeded_outputs(network(x), maps[i * B:(i + 1) * B], cids[i * B:(i + 1) * B], rng)
                       for i in range(args.sets)]

        def one_run(r):
            times = {}
            x, seeded = xs[r % args.sets], seeded_sets[r % args.sets]
            sync()
            t0 = time.perf_counter()
            network(x)
            sync()
            times["feature extractor"] = (time.perf_counter() - t0) * 1e3

            def stage_done(name):
                nonlocal t0
                sync()
                times[name] = (time.perf_counter() - t0) * 1e3
                t0 = time.perf_counter()

            sync()
            t0 = time.perf_counter()
            dets = decode(seeded, K, **dcfg, generator=make_generator(device, args.seed + r), on_stage=stage_done)
            sync()
            t0 = time.perf_counter()
            encoder_only(x)
            sync()
            times["encoder"] = (time.perf_counter() - t0) * 1e3
            return times, sum(len(d) for d in dets)

        for r in range(args.warmup):
            one_run(r)
        runs, n_inst = [], []
        for r in range(args.runs):
            t, count = one_run(r)
            runs.append(t)
            n_inst.append(count)
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    totals = [sum(r[s] for s in STAGES) for r in runs]
    total = statistics.median(totals)
    post = statistics.median(sum(r[s] for s in STAGES[1:]) for r in runs)
    load_end = os.getloadavg()[0]
    ms_img = total / B
    fps = 1e3 / ms_img
    post_pct = 100.0 * post / total
    threads = torch.get_num_threads() if device.type == "cpu" else "-"
    dev_name = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU"
    lines = [f"{args.width}x{args.height}, batch {B}, device {args.device} ({dev_name}), "
             f"torch {torch.__version__}, threads {threads}, amp {args.amp}; "
             f"model: {model_desc}, config {net.config}, BatchNorm folded, channels_last; "
             f"inputs: {input_desc}; "
             f"{np.mean(n_inst) / B:.1f} detections per image (mean over runs); "
             f"{args.warmup} warm-up + {args.runs} timed runs cycling through {args.sets} "
             f"different batches, medians, device synchronised around each stage.", "",
             f"| stage | ms per batch | ms per image | {PAPER_COLUMN} |", "|---|---|---|---|"]
    for s in STAGES:
        paper = PAPER_MS[s]
        lines.append(f"| {s} | {med[s]:.2f} | {med[s] / B:.2f} | {'-' if paper is None else paper} |")
        if s == "feature extractor":
            lines.append(f"| (of which encoder) | {med['encoder']:.2f} | {med['encoder'] / B:.2f} | - |")
    lines.append(f"| **total** | {total:.2f} | {ms_img:.2f} | {PAPER_MS['total']} |")
    lines += ["", "Paper column: FastPoseCNN's Table \"Total Model Time-Breakdown\" (its GPU is not "
                  "named; no mask-breaking time is listed, and its stages sum to 42.7 of the 43.4 ms).",
              "", f"Post-processing: {post / B:.2f} ms/image = {post_pct:.1f}% of the total; "
                  f"{fps:.1f} fps. 1-minute load average {load_start:.1f} before, {load_end:.1f} "
                  f"after the run on {os.cpu_count()} cores (other jobs share the machine: "
                  f"timings are noisy)."]
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        amp_tag = "" if args.amp == "none" else f" {args.amp}"
        update_section(f"Inference speed (bench_inference.py): {args.width}x{args.height} "
                       f"{args.device}{amp_tag} batch {B}", body)
    print(f"inference {args.width}x{args.height} {args.device}: {ms_img:.1f} ms/image "
          f"({fps:.1f} fps), post-processing {post_pct:.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
