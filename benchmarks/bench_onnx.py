"""PyTorch against ONNX Runtime on the shipped checkpoint at its training size (160x120) -> the
section "ONNX Runtime against PyTorch (bench_onnx.py)" of benchmarks/RESULTS.md (with --write).

    python benchmarks/bench_onnx.py [--onnx FILE] [--threads 2] [--batches 1 8] [--runs 30]
        [--images 40] [--repeats 3] [--processes 5] [--write]

Network only: the two sources fpc-infer builds (fastposecnn.cli.make_source): the torch
backend's network_source over the BatchNorm-folded channels_last network, against the
onnxruntime backend's onnx_source over the fpc-export file (CPU provider), each fed the batch
dict fpc-infer's first stage makes (network_input of uint8 RGB, K), --threads threads each
(torch threads; ONNX Runtime intra-op threads). The two alternate call by call, each timed call
after an untimed one of the same backend (so neither is timed while the other's thread pool
settles); median ms per image over --runs timed calls each, in each of --processes fresh
processes (the median of theirs; each process's speed-up is listed: they differ more than calls). Whole command: `fpc-infer --images
DIR --threads N --batch B` on --images 160x120 renders (overlays on), the torch checkpoint
against --checkpoint FILE.onnx, median wall seconds of --repeats runs; "rest" is the wall time
less the network's share (start-up: imports and loading the model; reading, decoding, writing).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402

SECTION = "ONNX Runtime against PyTorch (bench_onnx.py)"


def interleaved_ms_per_image(calls, batch, runs):
    """{name: median ms per image} of the zero-argument `calls`, alternated: two warm-up calls
    each, then `runs` rounds (the order reversed every other round) in which each call is timed
    once, right after an untimed call of its own."""
    for call in calls.values():
        call()                               # warm-up (allocations, ORT's first run)
        call()
    times = {name: [] for name in calls}
    for r in range(runs):
        for name in (list(calls) if r % 2 == 0 else list(calls)[::-1]):
            calls[name]()
            t0 = time.perf_counter()
            calls[name]()
            times[name].append(time.perf_counter() - t0)
    return {name: 1000 * float(np.median(t)) / batch for name, t in times.items()}


PROVIDERS = {"cpu": "CPUExecutionProvider", "cuda": "CUDAExecutionProvider",
             "tensorrt": "TensorrtExecutionProvider"}


def network_times(onnx_path, threads, batches, runs, provider="cpu", size_wh=None):
    """{(backend, batch): ms per image}, the largest |ONNX - PyTorch| output difference and the
    size (W, H) timed (default: the checkpoint's). provider cpu | cuda | tensorrt: ONNX Runtime's
    execution provider; torch runs on the GPU for cuda and tensorrt (the batch made there, as
    fpc-infer makes it; ONNX Runtime's host-device copies are timed)."""
    import torch
    from fastposecnn.checkpoint import load_checkpoint
    from fastposecnn.cli import SHIPPED_CHECKPOINT
    from fastposecnn.inference import network_source
    from fastposecnn.inference.onnx_source import OnnxModel, onnx_source
    from fastposecnn.model.fuse import prepare_for_inference
    from fastposecnn.preprocess import network_input

    torch.set_num_threads(threads)
    device = torch.device("cpu" if provider == "cpu" else "cuda")
    model, ckpt = load_checkpoint(SHIPPED_CHECKPOINT, device)
    sources = {"torch": network_source(prepare_for_inference(model, inplace=True), device),
               "onnxruntime": onnx_source(OnnxModel(onnx_path, threads=threads, providers=list(dict.fromkeys(
                   [PROVIDERS[provider], PROVIDERS["cuda"] if provider == "tensorrt" else PROVIDERS["cpu"],
                    PROVIDERS["cpu"]]))), device)}
    w, h = size_wh or ckpt["extra"]["train_config"]["data"]["size"]
    out, diff = {}, 0.0
    for batch in batches:
        rgb = np.random.default_rng(batch).integers(0, 256, (batch, h, w, 3), dtype=np.uint8)
        K = np.array([[144.375, 0.0, w / 2 - 0.5], [0.0, 144.375, h / 2 - 0.5], [0.0, 0.0, 1.0]])
        feed = {"images": network_input(rgb, device), "K": np.stack([K] * batch)}

        def call(source):
            def run():
                result = source(feed)
                if device.type == "cuda":
                    torch.cuda.synchronize()
                return result
            return run

        calls = {name: call(source) for name, source in sources.items()}
        times = interleaved_ms_per_image(calls, batch, runs)
        out.update({(name, batch): ms for name, ms in times.items()})
        ref, got = calls["torch"](), calls["onnxruntime"]()
        diff = max([diff] + [float((got[k] - ref[k]).abs().max()) for k in got if torch.is_tensor(got[k])])
    return out, diff, (w, h)


def network_times_in_processes(onnx_path, threads, batches, runs, processes, size_wh=None):
    """network_times in `processes` fresh processes, one after another (a process's thread pools
    and memory placement move its figures more than the calls within it do) -> ({(backend, batch):
    median ms per image over the processes}, the largest output difference, size (W, H),
    {batch: each process's speed-up torch / onnxruntime})."""
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(processes):
            path = os.path.join(tmp, f"{i}.json")
            subprocess.run([sys.executable, os.path.abspath(__file__), "--network-json", path, "--onnx", onnx_path,
                            "--threads", str(threads), "--runs", str(runs), "--batches", *map(str, batches),
                            *(["--size", f"{size_wh[0]}x{size_wh[1]}"] if size_wh else [])], check=True)
            with open(path) as f:
                results.append(json.load(f))
    net = {(backend, b): float(np.median([r["ms"][f"{backend} {b}"] for r in results]))
           for b in batches for backend in ("torch", "onnxruntime")}
    ratios = {b: [r["ms"][f"torch {b}"] / r["ms"][f"onnxruntime {b}"] for r in results] for b in batches}
    return net, max(r["diff"] for r in results), tuple(results[0]["size"]), ratios


def network_table(net, batches):
    rows = ["| batch | backend | network ms/image | speed-up |", "|---|---|---|---|"]
    for b in batches:
        for backend in ("torch", "onnxruntime"):
            rows.append(f"| {b} | {backend} | {net[(backend, b)]:.2f} | {net[('torch', b)] / net[(backend, b)]:.2f}x |")
    return "\n".join(rows)


def command_seconds(folder, out, checkpoint, threads, batch, repeats):
    """Median wall seconds of the whole fpc-infer command."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([os.path.join(lr.BIN, "fpc-infer"), "--images", folder, "--out", out, "--force",
                        "--threads", str(threads), "--batch", str(batch), *(["--checkpoint", checkpoint]
                                                                           if checkpoint else [])],
                       check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--onnx", default=None, help="an fpc-export file of the shipped checkpoint "
                                                "(default: exported afresh into --out)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--batches", nargs="+", type=int, default=[1, 8])
    p.add_argument("--runs", type=int, default=30, help="network calls timed per case (median)")
    p.add_argument("--images", type=int, default=40, help="images of the whole-command runs")
    p.add_argument("--repeats", type=int, default=3, help="whole-command runs per case (median)")
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_onnx"))
    p.add_argument("--write", action="store_true", help="write the section of benchmarks/RESULTS.md")
    p.add_argument("--provider", choices=sorted(PROVIDERS), default="cpu",
                   help="ONNX Runtime's execution provider; cuda / tensorrt: the network on the GPU "
                        "only, against torch on the GPU (scripts/gpu_check.sh), never written")
    p.add_argument("--size", default=None, metavar="WxH", help="network size (default: the checkpoint's)")
    p.add_argument("--processes", type=int, default=5, help="fresh processes the network is timed in, one "
                                                            "after another (the median of theirs)")
    p.add_argument("--network-json", default=None, help=argparse.SUPPRESS)   # one process's network times
    args = p.parse_args(argv)
    size_wh = tuple(int(v) for v in args.size.split("x")) if args.size else None
    if args.network_json:
        net, diff, size = network_times(args.onnx, args.threads, args.batches, args.runs, size_wh=size_wh)
        with open(args.network_json, "w") as f:
            json.dump({"ms": {f"{k[0]} {k[1]}": v for k, v in net.items()}, "diff": diff, "size": size}, f)
        return
    os.makedirs(args.out, exist_ok=True)
    onnx_path = args.onnx or os.path.join(args.out, "fastposecnn_cpu.onnx")
    if not args.onnx:                # exported afresh: a file left by an older build is another graph
        from fastposecnn.cli import SHIPPED_CHECKPOINT
        from fastposecnn.export.onnx_export import export_onnx
        t0 = time.perf_counter()
        export_onnx(SHIPPED_CHECKPOINT, onnx_path)
        print(f"exported {onnx_path} in {time.perf_counter() - t0:.0f} s")

    if args.provider != "cpu":
        import onnxruntime
        if PROVIDERS[args.provider] not in onnxruntime.get_available_providers():
            print(f"skipped: this onnxruntime has no {PROVIDERS[args.provider]} "
                  f"(it has {', '.join(onnxruntime.get_available_providers())}; onnxruntime-gpu has CUDA)")
            return
        net, diff, size = network_times(onnx_path, args.threads, args.batches, args.runs, args.provider, size_wh)
        print(f"ONNX Runtime {PROVIDERS[args.provider]} against torch on the GPU at {size[0]}x{size[1]}, "
              f"median of {args.runs} calls; largest output difference {diff:.1e}\n"
              + network_table(net, args.batches))
        return
    net, diff, size, ratios = network_times_in_processes(onnx_path, args.threads, args.batches, args.runs,
                                                         args.processes, size_wh)
    folder = lr.image_folder(args.out, args.images, size, 7300)
    with tempfile.TemporaryDirectory(dir=args.out) as tmp:
        cmd = {(backend, b): command_seconds(folder, os.path.join(tmp, backend), ckpt, args.threads, b,
                                             args.repeats)
               for b in args.batches for backend, ckpt in (("torch", None), ("onnxruntime", onnx_path))}

    n = args.images
    rows = ["| batch | backend | network ms/image | network speed-up | command s | command images/s | "
            "network share of the command s | rest s |", "|---|---|---|---|---|---|---|---|"]
    for b in args.batches:
        for backend in ("torch", "onnxruntime"):
            ms, wall = net[(backend, b)], cmd[(backend, b)]
            share = ms * n / 1000
            speedup = f"{np.median(ratios[b]):.2f}x" if backend == "onnxruntime" else "1.00x"
            if backend == "onnxruntime" and len(ratios[b]) > 1:
                speedup += f" ({min(ratios[b]):.2f}-{max(ratios[b]):.2f}x)"
            rows.append(f"| {b} | {backend} | {ms:.2f} | {speedup} | {wall:.2f} | "
                        f"{n / wall:.1f} | {share:.2f} | {wall - share:.2f} |")
    body = "\n".join(
        [f"The shipped checkpoint at its {size[0]}x{size[1]}, {args.threads} threads each (torch "
         f"threads; ONNX Runtime intra-op threads, CPU provider); network: fpc-infer's two sources, "
         f"alternated, median of {args.runs} calls each on random images, stride outputs, BatchNorm "
         f"folded, in each of {args.processes} fresh processes; ms/image: the median over the processes; speed-up: "
         f"the median of the processes' speed-ups (in brackets: their lowest and highest); command: `fpc-infer --images` of {n} "
         f"renders at {size[0]}x{size[1]} (overlays on), median of {args.repeats} runs. Largest raw-"
         f"output difference ONNX Runtime - PyTorch: {diff:.1e}. \"rest\": the command's wall time "
         "less the network's (start-up, reading, decoding, writing).", ""] + rows)
    print(body)
    print(f"load average: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if args.write:
        update_section(SECTION, body)


if __name__ == "__main__":
    main()
