"""`fpc-export`: a checkpoint as an ONNX file for ONNX Runtime / TensorRT (fastposecnn.export.onnx_export).

    fpc-export CHECKPOINT --out FILE.onnx [--force]
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence

from nocs.cli_args import ArgumentParser
from nocs.errors import DataError, UsageError, exit_on_data_error

SUFFIX = ".onnx"


def build_export_parser() -> ArgumentParser:
    p = ArgumentParser(prog="fpc-export", description=(
        "Export a FastPoseCNN checkpoint as ONNX: BatchNorm folded, inputs images (B, 3, H, W) and "
        "K (B, 3, 3) with B, H, W dynamic, stride-form raw outputs; the category table and decode "
        "settings in its metadata. Run it with fpc-infer --checkpoint FILE.onnx."))
    p.add_argument("checkpoint", metavar="CHECKPOINT", help="fastposecnn checkpoint (.pt)")
    p.add_argument("--out", required=True, metavar="FILE.onnx", help="the ONNX file written")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    return p


def check_output_file(out: str, force: bool, checkpoint: str) -> None:
    """Refuse an --out that fpc-infer would not take for ONNX, that is the checkpoint, or that
    exists (without --force) or is not a file."""
    if not out.lower().endswith(SUFFIX):
        raise UsageError(f"--out {out}: name the file FILE{SUFFIX} (fpc-infer picks ONNX Runtime by it)")
    if os.path.exists(out) and os.path.exists(checkpoint) and os.path.samefile(out, checkpoint):
        raise UsageError(f"--out {out} is the checkpoint")
    if os.path.isdir(out):
        raise DataError(out, "is a directory, not an ONNX file")
    if os.path.lexists(out) and not force:
        raise DataError(out, "exists (--force replaces it)")


@exit_on_data_error
def export_main(argv: Sequence[str] | None = None) -> int:
    from fastposecnn.export.onnx_export import KEY, export_onnx

    args = build_export_parser().parse_args(argv)
    check_output_file(args.out, args.force, args.checkpoint)
    props = export_onnx(args.checkpoint, args.out)
    names = ", ".join(json.loads(props[KEY + "class_names"])[1:])
    print(f"fpc-export: {args.checkpoint} -> {args.out} ({os.path.getsize(args.out) / 1e6:.1f} MB; "
          f"classes {names}; trained at {props[KEY + 'train_size_wh']})")
    return 0
