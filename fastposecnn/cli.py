"""`fpc-train` and `fpc-infer`: thin command lines over fastposecnn.training and .inference.

    fpc-train --config FILE [key=value ...] [--force] [--skip-bad] [--backbone-weights PATH] [--device D]
    fpc-train --resume RUN [key=value ...]   (the run's saved config.yaml, then the overrides)
    fpc-train ... --print-config             (the resolved config as YAML; nothing else is done)
    fpc-infer [--checkpoint CKPT] (--images DIR|FILE ... | --dataset DIR) --out DIR [--force]
    fpc-infer [--checkpoint CKPT] (--video FILE | --camera N) --out DIR [--force]
    fpc-infer --oracle --dataset DIR --out DIR   (labels' dense targets instead of the network)
    fpc-infer ... --depth [--depth-unit-mm MM]    (RGB-D: translations from each image's depth)
    fpc-infer --checkpoint FILE.onnx ...          (ONNX Runtime: --backend torch|onnxruntime)
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from typing import Any

import torch
import yaml

from nocs.output_folder import check_output_folder
from nocs.categories import CategoryTable
from nocs.cli_args import ArgumentParser, checked, finite_float, image_size, int_at_least, intrinsics_text
from nocs.errors import CommandFailed, DataError, UsageError, exit_on_data_error
from nocs.limits import check_image_size
from fastposecnn.config import (DEVICE_CHOICES, INFER_BYTES_PER_PX, check_network_memory,
                                checkpoint_decode, decode_config, device_name, train_config)

SHIPPED_CHECKPOINT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "weights", "fastposecnn_cpu.pt")
AMP = {"none": None, "fp16": torch.float16, "bf16": torch.bfloat16}
BACKENDS = ("torch", "onnxruntime")
DEFAULT_BATCH = 8   # fpc-infer's --batch at the checkpoint's size (e.g. 160x120): 1.4x the images/s of 1
DEFAULT_STREAM_BATCH = 4   # --video / --camera: 1.6x the frames/s of 1 (bench_video.py, loaded 2 cores), 0.1 s latency at 30 frames/s


# ----------------------------------------------------------------------------- fpc-train

def build_train_parser() -> ArgumentParser:
    p = ArgumentParser(prog="fpc-train", description=(
        "Train FastPoseCNN on NOCS-layout data (this project's renders, CAMERA, REAL275). "
        "Config: built-in defaults <- --config YAML <- key=value overrides (dotted keys, e.g. "
        "data.train=out/train optim.batch_size=4). Writes config.yaml, run.json, log.csv, "
        "curves.png and checkpoints/ into output_dir."))
    p.add_argument("--config", help="YAML file (configs/train/*.yaml)")
    p.add_argument("overrides", nargs="*", metavar="key=value")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", nargs="?", const=True, default=False, metavar="RUN",
                       help="continue the run in folder RUN from its checkpoints/last_state.pt, with "
                            "its saved config.yaml (key=value overrides still apply; run_resume_N.json "
                            "records the command line); a bare --resume continues output_dir with "
                            "the config the rest of the command line gives")
    again.add_argument("--force", action="store_true",
                       help="replace an earlier run in output_dir as a whole")
    p.add_argument("--skip-bad", action="store_true",
                   help="leave out views with missing or corrupt files (counted and reported)")
    p.add_argument("--backbone-weights", metavar="PATH",
                   help="torchvision state dict (.pth) of the encoder named by model.backbone "
                        "(e.g. ImageNet mobilenet_v2 or resnet18 weights; same as backbone_weights=PATH)")
    p.add_argument("--device", type=_device_text, metavar="D",
                   help=f"{DEVICE_CHOICES} (same as device=D; default auto)")
    p.add_argument("--print-config", action="store_true",
                   help="print the resolved config (every key) as YAML and exit")
    return p


def _device_text(text: str) -> str:
    try:
        return device_name(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def resolve_train_config(args: argparse.Namespace) -> tuple[dict[str, Any], str | None, bool]:
    """(resolved config, the config file it started from, resume) of an fpc-train command line.
    --resume RUN: RUN/config.yaml (the run's resolved config) <- overrides, output_dir RUN; an
    old-style `--resume key=value` is an override and a bare --resume."""
    overrides = list(args.overrides) + (["data.skip_bad=true"] if args.skip_bad else []) + (
        [f"backbone_weights={args.backbone_weights}"] if args.backbone_weights else []) + (
        [f"device={args.device}"] if args.device else [])
    run, path = args.resume, args.config
    if isinstance(run, str) and "=" in run:       # fpc-train ... --resume output_dir=RUN
        overrides, run = [run] + overrides, True
    if isinstance(run, str):
        if args.config:
            raise UsageError(f"--resume {run} continues with the run's config.yaml: leave out "
                             f"--config (give changes as key=value)")
        path = os.path.join(run, "config.yaml")
        if not os.path.isfile(path):
            raise DataError(path, "file not found: not a fpc-train run folder (nothing to resume)")
        cfg = train_config(path, overrides)
        if os.path.abspath(cfg["output_dir"]) != os.path.abspath(run):
            given = [o for o in overrides if o.split("=", 1)[0].strip() == "output_dir"]
            if given:
                raise UsageError(f"--resume {run} with {given[-1]}: a resumed run stays in its folder")
            cfg["output_dir"] = run                # the run folder was moved since
        return cfg, path, True
    return train_config(path, overrides), path, bool(run)


@exit_on_data_error
def train_main(argv: Sequence[str] | None = None) -> int:
    from fastposecnn.training import TrainingDiverged, train

    args = build_train_parser().parse_intermixed_args(argv)
    cfg, config_path, resume = resolve_train_config(args)
    if args.print_config:
        print(yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True), end="")
        return 0
    if not cfg["data"]["train"]:
        raise DataError("data.train", "not set (give it in the config or as data.train=DIR)")
    try:
        summary = train(cfg, resume=resume, force=args.force, config_path=config_path)
    except TrainingDiverged as err:
        last = os.path.join(cfg["output_dir"], "checkpoints", "last.pt")
        kept = f"; the last good checkpoint is {last}" if os.path.isfile(last) else ""
        raise CommandFailed(f"training diverged at {err}{kept} (lower optim.lr?)", code=3) from None
    if int(os.environ.get("RANK", "0")) != 0:  # under torchrun only rank 0 reports
        return 0
    print(f"trained {summary['steps']} steps -> {summary['output_dir']}/checkpoints/last.pt"
          + (f"; best validation {cfg['val']['best_metric']} {summary['best']:.1f}"
             if summary["best"] > float("-inf") else "")
          + (f"; skipped {summary['skipped']} bad view(s)" if summary["skipped"] else ""))
    return 0


# ----------------------------------------------------------------------------- fpc-infer

def _check_size(size: tuple[int, int] | str) -> None:
    if isinstance(size, tuple):
        check_image_size("--size", *size)


_size_arg = checked(image_size(words=("checkpoint", "input")), _check_size)


def build_infer_parser() -> ArgumentParser:
    p = ArgumentParser(prog="fpc-infer", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", help="fastposecnn checkpoint (.pt), or its fpc-export file (.onnx: "
                                        "run by ONNX Runtime); default: the shipped one, " + SHIPPED_CHECKPOINT)
    p.add_argument("--oracle", action="store_true",
                   help="feed the dense targets built from each view's mask and label (--dataset) "
                        "through the same post-processing instead of the network: the decoding ceiling")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--images", nargs="+", metavar="PATH", help="image files and/or folders")
    src.add_argument("--dataset", metavar="DIR",
                     help="NOCS-layout folder: GT from each view's _label.pkl goes into the results")
    src.add_argument("--video", metavar="FILE",
                     help="a video file OpenCV reads: writes overlay.mp4 and detections.jsonl (one "
                          "JSON line per frame); Ctrl-C stops it and keeps the frames done")
    src.add_argument("--camera", metavar="N", type=int_at_least(0),
                     help="capture device N, as --video until Ctrl-C")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (one run; see --force)")
    p.add_argument("--force", action="store_true", help="replace a non-empty output folder as a whole")
    p.add_argument("--intrinsics", default=None, type=intrinsics_text,
                   help="camera | real (fitted to each image's size, square pixels) | fx,fy,cx,cy@WxH "
                        "(for WxH images, rescaled to others of that aspect ratio) | fx,fy,cx,cy (for "
                        "images of one size) (default: a --dataset's manifest or intrinsics file, "
                        "else camera)")
    p.add_argument("--device", type=_device_text, default="cpu", help=f"{DEVICE_CHOICES} (default cpu)")
    p.add_argument("--batch", type=int_at_least(1), default=None,
                   help="images per forward pass (default: 8 at the checkpoint's size, else 1; "
                        "4 for --video / --camera; the detections do not depend on it)")
    p.add_argument("--size", type=_size_arg, default="checkpoint", metavar="WxH",
                   help="size the network sees: WxH (every input resized to it), 'checkpoint' "
                        "(default: the size it was trained at; an input of another aspect ratio "
                        "gets that many pixels; intrinsics follow) or 'input' (no resizing)")
    p.add_argument("--backend", choices=BACKENDS, default=None,
                   help="what runs the network: torch (a .pt checkpoint) or onnxruntime (a "
                        "fpc-export .onnx file); default: by the --checkpoint's suffix")
    p.add_argument("--amp", choices=sorted(AMP), default="none",
                   help="autocast dtype of the network (bf16 is fast on CPUs with AMX)")
    p.add_argument("--no-overlays", action="store_true", help="skip the overlay PNGs")
    p.add_argument("--threads", type=int_at_least(1), default=None,
                   help="the network's CPU threads, torch's or ONNX Runtime's (default: one per core)")
    add_depth_arguments(p)
    p.add_argument("--decode-config", default=None, metavar="YAML", help="decode settings file")
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="decode settings (min_area, num_hypotheses, num_voters, cos_threshold, "
                        "min_score, seed, pose_from: heads | nocs, poses from a NOCS head's map by "
                        "geometry, Umeyama against the depth with --depth, else PnP; support_plane: "
                        "none | snap, the upright-on-a-table prior, with max_snap_deg; laptop_yaw: none | "
                        "screen, a laptop's yaw from its screen's depth points with --depth)")
    return p


def add_depth_arguments(p: ArgumentParser) -> None:
    """fpc-infer's RGB-D options (fastposecnn.inference.depth_input)."""
    from fastposecnn.postprocess.depth_pose import DEPTH_OFFSETS, DEPTH_SIZES, DepthSettings

    p.add_argument("--depth", action="store_true",
                   help="RGB-D mode: translations from each image's depth (a --dataset view's "
                        "_depth.png; an --images file's <stem>_depth.png beside <stem>_color.png, "
                        "or depth/<stem>.png beside color/<stem>); uint16 or CAMERA's 3-channel form, 0 = hole")
    p.add_argument("--depth-unit-mm", type=finite_float(1e-6, 1e6), default=1.0, metavar="MM",
                   help="millimetres per unit of the depth PNGs (default 1; 0.2 for 1/5 mm)")
    p.add_argument("--depth-offset", choices=DEPTH_OFFSETS, default=DepthSettings.offset,
                   help="from the visible surface's depth to the box centre's (default %(default)s)")
    p.add_argument("--depth-size", choices=DEPTH_SIZES, default=DepthSettings.size,
                   help="metric size: the network's, or scaled with the depth correction "
                        "(default %(default)s)")


def depth_input(args: argparse.Namespace, items: Sequence[Any], table: CategoryTable) -> Any:
    """The run's DepthInput (its depth files checked, so a missing one is named before any
    work; the offset factors of `table`'s categories), or None without --depth."""
    from fastposecnn.inference.depth_input import DepthInput
    from fastposecnn.postprocess.depth_pose import DepthSettings

    if not args.depth:
        return None
    depth = DepthInput(args.depth_unit_mm, DepthSettings(
        offset=args.depth_offset, size=args.depth_size, factors=DepthSettings.factors_of(table.class_names)))
    depth.check_files(items)
    return depth


def make_source(args: argparse.Namespace, device: torch.device, prefixes: Sequence[str] | None = None
                ) -> tuple[Any, dict[str, Any], Any, CategoryTable, dict[str, Any] | None]:
    """(raw-output source, run info, training size (W, H) or None, category table, checkpoint
    dict or None) of this run: the oracle (the --dataset's table), or the checkpoint's network
    (BatchNorm folded, channels_last; the checkpoint's table, which a --dataset must share), run
    by torch or, for an fpc-export file, ONNX Runtime (backend_of). The video path uses it too.
    prefixes: the --dataset's views (their renders' tables, nocs.dataset_io.dataset_table)."""
    from fastposecnn.checkpoint import checkpoint_provenance, checkpoint_table, load_checkpoint
    from fastposecnn.torch_files import read_file_bytes
    from nocs.dataset_io import dataset_table
    from fastposecnn.inference import network_source
    from fastposecnn.model.fuse import prepare_for_inference

    if args.oracle:
        from fastposecnn.inference.oracle import oracle_source
        table = dataset_table(args.dataset, prefixes)
        return oracle_source(device, table), {"source": "oracle"}, None, table, None
    path = args.checkpoint or SHIPPED_CHECKPOINT
    if backend_of(args) == "onnxruntime":
        return onnx_run_source(args, path, device, prefixes)
    data = read_file_bytes(path, "checkpoint file", missing="checkpoint not found")
    model, ckpt = load_checkpoint(path, device, data=data)
    table = checkpoint_table(ckpt, path)
    check_dataset_table(args.dataset, table, path, prefixes)
    size = trained_size(ckpt)
    info = {"checkpoint": path, "model_config": ckpt["model_config"], "source": "network",
            "checkpoint_record": checkpoint_provenance(ckpt, path, data)}
    return network_source(prepare_for_inference(model, inplace=True), device, AMP[args.amp]), info, size, table, ckpt


def check_pose_from(decode_kwargs: dict[str, Any], ckpt: dict[str, Any] | None, path: str | None) -> None:
    """Refuse decode setting pose_from: nocs where the network makes no NOCS map (a checkpoint
    without model.nocs_head, the oracle)."""
    if decode_kwargs.get("pose_from") != "nocs":
        return
    if path is None:
        raise UsageError("pose_from=nocs: --oracle gives no NOCS map (use pose_from=heads)")
    if not ((ckpt or {}).get("model_config") or {}).get("nocs_head"):
        raise DataError(path, "pose_from=nocs: this checkpoint has no NOCS head (train one with "
                              "model.nocs_head=true), use pose_from=heads")


def check_dataset_table(dataset: str | None, table: CategoryTable, path: str,
                        prefixes: Sequence[str] | None = None) -> None:
    """Refuse a --dataset (its views `prefixes`) of other categories than the model's (file `path`)."""
    from nocs.dataset_io import dataset_table

    if dataset is None:
        return
    data_table = dataset_table(dataset, prefixes)
    if data_table != table:
        raise DataError(dataset, f"a dataset of other categories ({', '.join(data_table.names)}) "
                                 f"than the checkpoint's ({', '.join(table.names)}, {path})")


def trained_size(ckpt: dict[str, Any]) -> Any:
    """The (W, H) a checkpoint dict (or an ONNX file's summary of one) was trained at, or None."""
    return ((ckpt.get("extra") or {}).get("train_config") or {}).get("data", {}).get("size")


def backend_of(args: argparse.Namespace) -> str:
    """The run's network backend: --backend, else onnxruntime for a --checkpoint FILE.onnx, else
    torch; UsageError where the checkpoint's kind or the other options do not fit it."""
    from fastposecnn.inference.onnx_source import is_onnx_path

    path = args.checkpoint or SHIPPED_CHECKPOINT
    onnx_file = is_onnx_path(path)
    backend = args.backend or ("onnxruntime" if onnx_file and not args.oracle else "torch")
    if args.oracle and args.backend is not None:
        raise UsageError("--backend: --oracle runs no network")
    if backend == "onnxruntime" and not onnx_file:
        raise UsageError(f"--backend onnxruntime runs an ONNX file, not {path} "
                         "(make one with fpc-export CHECKPOINT --out FILE.onnx)")
    if backend == "torch" and onnx_file and not args.oracle:
        raise UsageError(f"--backend torch runs a .pt checkpoint, not the ONNX file {path}")
    if backend == "onnxruntime" and args.amp != "none":
        raise UsageError("--amp: the onnxruntime backend runs the exported float32 graph")
    return backend


def onnx_run_source(args: argparse.Namespace, path: str, device: torch.device,
                    prefixes: Sequence[str] | None = None) -> tuple[Any, dict[str, Any], Any, CategoryTable, dict[str, Any] | None]:
    """make_source's tuple for an fpc-export file run by ONNX Runtime (--threads intra-op
    threads); the 'checkpoint' dict is the summary the file carries."""
    from fastposecnn.checkpoint import checkpoint_provenance, checkpoint_table
    from fastposecnn.inference.onnx_source import OnnxModel, onnx_source

    model = OnnxModel(path, device, args.threads)
    table = checkpoint_table(model.summary, path)
    check_dataset_table(args.dataset, table, path, prefixes)
    info = {"checkpoint": path, "model_config": model.summary["model_config"], "source": "network",
            "backend": "onnxruntime", "checkpoint_record": checkpoint_provenance(model.summary, path, model.data)}
    return onnx_source(model, device), info, trained_size(model.summary), table, model.summary


def processing_size(requested: tuple[int, int] | str, trained: Sequence[int] | None) -> tuple[int, int] | None:
    """The (W, H) the network is given: --size WxH (exactly), the checkpoint's training size
    (fitted to each input's aspect ratio: inference.fitted_size), or None (each input's own size)."""
    if isinstance(requested, tuple):
        return requested
    if requested == "checkpoint" and trained:
        width, height = (int(v) for v in trained)
        return width, height
    return None


@exit_on_data_error
def infer_main(argv: Sequence[str] | None = None) -> int:
    from fastposecnn.inference import collect_inputs, run_geometry, run_inference
    from fastposecnn.inference.infer import COMMAND, intrinsics_summary
    from nocs.dataset_kind import dataset_record

    args = build_infer_parser().parse_args(argv)
    if args.oracle and args.dataset is None:
        raise UsageError("--oracle needs --dataset (it reads each view's mask and _label.pkl)")
    if args.depth and (args.video is not None or args.camera is not None):
        raise UsageError("--depth reads depth images (--dataset views, --images pairs); "
                         "--video and --camera give colour only")
    from fastposecnn.device import device_line, resolve_device
    try:
        device = resolve_device(args.device)
    except ValueError as err:
        raise UsageError(f"argument --device: {err}") from None
    if args.device == "auto":
        print(f"fpc-infer: {device_line(args.device, device)}", flush=True)
    checkpoint = None if args.oracle else args.checkpoint or SHIPPED_CHECKPOINT
    stream = args.video is not None or args.camera is not None
    # every file the run reads is an input the output folder may not hold (nor replace)
    inputs = ([args.dataset] if args.dataset else [args.video] if args.video else
              [] if stream else list(args.images)) + [p for p in (checkpoint, args.decode_config) if p]
    check_output_folder(args.out, args.force, inputs, COMMAND)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    decode_kwargs = decode_config(args.decode_config, args.overrides)
    items = [] if stream else collect_inputs(args.images, args.dataset)
    capture = None
    if stream:             # a bad video is refused before the checkpoint loads
        from fastposecnn.inference.video import open_camera, open_video
        capture = open_video(args.video) if args.video is not None else open_camera(args.camera)
    source, info, trained_size, table, ckpt = make_source(args, device, [it.prefix for it in items if it.prefix])
    if args.dataset is not None:      # what fpc-metrics eval records the run scored
        info["dataset_record"] = dataset_record(args.dataset, len(items))
    depth = depth_input(args, items, table)
    if depth is not None and args.images:   # their depth folders are read too (color/ + depth/)
        from fastposecnn.inference.depth_input import depth_path
        inputs += sorted({os.path.dirname(depth_path(item)) for item in items})
    decode_kwargs = checkpoint_decode(decode_kwargs, ckpt, scoring=args.dataset is not None,
                                      modality="rgbd" if args.depth else "rgb")
    check_pose_from(decode_kwargs, ckpt, checkpoint)
    if args.batch is None:     # results are batch-independent: batch for speed where inputs are small
        args.batch = (DEFAULT_STREAM_BATCH if stream else
                      DEFAULT_BATCH if args.size == "checkpoint" and trained_size else 1)
    batch = args.batch if stream else min(args.batch, len(items))
    geometry = run_geometry(args.intrinsics, args.dataset, processing_size(args.size, trained_size),
                            fit=not isinstance(args.size, tuple),
                            check=lambda w, h: check_network_memory(f"--size {w}x{h} with --batch {batch}",
                                                                    w, h, batch, INFER_BYTES_PER_PX))
    if stream:
        return _infer_stream(args, capture, source, geometry, decode_kwargs, info, inputs, table)
    report = run_inference(items, source, args.out, geometry, decode_kwargs=decode_kwargs,
                           batch_size=args.batch, device=device, with_gt=args.dataset is not None,
                           overlays=not args.no_overlays, run_info=info, force=args.force,
                           inputs=inputs, table=table, depth=depth)
    n = sum(len(im["detections"]) for im in report["images"])
    sizes = ", ".join("{}x{}".format(*s["processed_size_wh"]) for s in report["run"]["sizes"])
    print(f"fpc-infer: {len(report['images'])} image(s), {n} detection(s) at {sizes} -> {args.out}")
    print(intrinsics_summary(report["run"]))
    return 0


def _infer_stream(args: argparse.Namespace, capture: Any, source: Any, geometry: Any,
                  decode_kwargs: dict[str, Any], info: dict[str, Any], inputs: list[str],
                  table: CategoryTable) -> int:
    """--video / --camera: run_stream, then its summary and frames/s. Exit status 0; 130 when
    Ctrl-C stopped a video file before its end (the frames done are published)."""
    from nocs.cameras import Intrinsics
    from fastposecnn.inference.video import run_stream

    record = run_stream(capture, source, args.out, geometry, decode_kwargs=decode_kwargs,
                        batch_size=args.batch, device=args.device, overlays=not args.no_overlays,
                        run_info=info, force=args.force, inputs=inputs, table=table)
    steady = record["steady_frames_per_s"]
    print(f"fpc-infer: {record['frames']} frame(s), {record['detections']} detection(s) at "
          + "{}x{}".format(*record["processed_size_wh"]) + f" -> {args.out}"
          + (" (stopped by Ctrl-C)" if record["stopped"] else ""))
    print(f"fpc-infer: {record['frames_per_s']:.1f} frames/s over the stream"
          + (f", {steady:.1f} frames/s steady (past the first tenth)" if steady else "")
          + "; intrinsics {}@{}x{} ({})".format(Intrinsics(**record["intrinsics"]).text(),
                                                 *record["input_size_wh"], record["intrinsics_source"]))
    return 130 if record["stopped"] and not capture.live else 0
