"""`fpc-infer`: run a FastPoseCNN checkpoint on images or a NOCS-layout dataset.

    fpc-infer --checkpoint CKPT (--images DIR|FILE ... | --dataset DIR) --out DIR
    fpc-infer --oracle --dataset DIR --out DIR   (labels' dense targets instead of the network)
              [--intrinsics camera|real|fx,fy,cx,cy] [--device cpu|cuda] [--batch B]
              [--size WxH] [--amp none|fp16|bf16] [--no-overlays] [--decode-config YAML]
              [--set KEY=VALUE ...]   (decode settings: min_area, num_hypotheses, ...)
"""

import argparse
import sys

import torch

from nocs.dataset_io import read_manifest_intrinsics
from nocs.cameras import parse_size as parse_image_size
from nocs.config import resolve_config
from nocs.errors import DataError, exit_on_data_error
from fastposecnn.checkpoint import load_checkpoint
from fastposecnn.infer import collect_inputs, network_source, run_inference
from fastposecnn.model.fuse import prepare_for_inference
from fastposecnn.postprocess.decode import DECODE_DEFAULTS

AMP = {"none": None, "fp16": torch.float16, "bf16": torch.bfloat16}


def parse_size(text):
    try:
        return parse_image_size(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def build_parser():
    p = argparse.ArgumentParser(prog="fpc-infer", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", help="fastposecnn checkpoint (.pt); required unless --oracle")
    p.add_argument("--oracle", action="store_true",
                   help="feed the dense targets built from each view's mask and label (--dataset) "
                        "through the same post-processing instead of the network: the decoding ceiling")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--images", nargs="+", metavar="PATH", help="image files and/or folders")
    src.add_argument("--dataset", metavar="DIR",
                     help="NOCS-layout folder: GT from each view's _label.pkl goes into the results")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--intrinsics", default=None,
                   help="camera | real | fx,fy,cx,cy of the input images (default: a --dataset's "
                        "manifest.json, else camera for 640x480 images)")
    p.add_argument("--device", default="cpu", help="cpu | cuda | cuda:N")
    p.add_argument("--batch", type=int, default=1, help="images per forward pass")
    p.add_argument("--size", type=parse_size, default=None, metavar="WxH",
                   help="resize the images to WxH before the network (intrinsics follow)")
    p.add_argument("--amp", choices=sorted(AMP), default="none", help="autocast dtype of the network (bf16 is fast on CPUs with AMX)")
    p.add_argument("--no-overlays", action="store_true", help="skip the overlay PNGs")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: one per core)")
    p.add_argument("--decode-config", default=None, metavar="YAML", help="decode settings file")
    p.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", dest="overrides",
                   help=f"decode settings ({', '.join(DECODE_DEFAULTS)})")
    return p


def check_device(parser, device):
    try:
        dev = torch.device(device)
    except RuntimeError:
        parser.error(f"--device {device!r}: expected cpu, cuda or cuda:N")
    if dev.type == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda: no CUDA device is available here")
    return dev


def make_source(args, device):
    """The raw-output source for this run: the checkpoint's network (BatchNorm folded,
    channels_last)."""
    if args.oracle:
        from fastposecnn.oracle import oracle_source
        return oracle_source(device), {"source": "oracle"}
    model, ckpt = load_checkpoint(args.checkpoint, device)
    fast = prepare_for_inference(model)
    info = {"checkpoint": args.checkpoint, "model_config": ckpt["model_config"], "source": "network"}
    return network_source(fast, device, AMP[args.amp]), info


@exit_on_data_error
def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.batch < 1:
        parser.error("--batch must be at least 1")
    if args.oracle and args.dataset is None:
        parser.error("--oracle needs --dataset (it reads each view's mask and _label.pkl)")
    if not args.oracle and not args.checkpoint:
        parser.error("--checkpoint is required (or --oracle with --dataset)")
    device = check_device(parser, args.device)
    if args.threads is not None:
        if args.threads < 1:
            parser.error("--threads must be at least 1")
        torch.set_num_threads(args.threads)
    try:
        cfg = resolve_config(DECODE_DEFAULTS, args.decode_config, args.overrides)
    except (KeyError, ValueError, OSError) as err:
        parser.error(str(err).strip("'\""))
    items = collect_inputs(args.images, args.dataset)
    intrinsics = args.intrinsics
    if intrinsics is None and args.dataset:
        recorded = read_manifest_intrinsics(args.dataset)  # a datagen render records its own
        if recorded is not None:
            intrinsics = f"{recorded.fx},{recorded.fy},{recorded.cx},{recorded.cy}"
    source, info = make_source(args, device)
    report = run_inference(items, source, args.out, intrinsics, device, args.batch, args.size,
                           cfg, with_gt=args.dataset is not None, overlays=not args.no_overlays,
                           run_info=info)
    n = sum(len(im["detections"]) for im in report["images"])
    print(f"fpc-infer: {len(report['images'])} image(s), {n} detection(s) -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
