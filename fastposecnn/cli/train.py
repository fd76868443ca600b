"""`fpc-train --config FILE [key=value ...] [--resume] [--skip-bad]`: train FastPoseCNN."""

import argparse
import os
import sys

from nocs.config import resolve_config
from nocs.errors import exit_on_data_error
from fastposecnn.train import DEFAULTS, ConfigError, train


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="fpc-train", description=(
        "Train FastPoseCNN on NOCS-layout data (this project's renders, CAMERA, REAL275). "
        "Config: built-in defaults <- --config YAML <- key=value overrides (dotted keys, e.g. "
        "data.train=out/train optim.batch_size=4). Writes config.yaml, run.json, log.csv, "
        "curves.png and checkpoints/ into output_dir."))
    p.add_argument("--config", help="YAML file (configs/train/*.yaml)")
    p.add_argument("overrides", nargs="*", metavar="key=value")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in output_dir from checkpoints/last_state.pt")
    p.add_argument("--skip-bad", action="store_true",
                   help="leave out views with missing or corrupt files (counted and reported)")
    p.add_argument("--backbone-weights", metavar="PATH",
                   help="torchvision ResNet ImageNet state dict (.pth) for the encoder "
                        "(same as backbone_weights=PATH)")
    return p.parse_args(argv)


@exit_on_data_error
def main(argv=None):
    args = parse_args(argv)
    try:
        cfg = resolve_config(DEFAULTS, args.config, args.overrides)
    except (KeyError, ValueError, OSError) as err:
        print(f"error: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        return 2
    if args.skip_bad:
        cfg["data"]["skip_bad"] = True
    if args.backbone_weights:
        cfg["backbone_weights"] = args.backbone_weights
    if not cfg["data"]["train"]:
        print("error: data.train is not set (give it in the config or as data.train=DIR)", file=sys.stderr)
        return 2
    try:
        summary = train(cfg, resume=args.resume)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if int(os.environ.get("RANK", "0")) != 0:  # under torchrun only rank 0 reports
        return 0
    last = summary["last_val"] or {}
    metrics = " ".join(f"{k} {last[k]:.1f}" for k in ("3D25", "3D50", "5°5cm", "10°5cm", "10°10cm") if k in last)
    print(f"trained {summary['steps']} steps -> {summary['output_dir']}/checkpoints/last.pt"
          + (f"; last validation: {metrics}" if metrics else "")
          + (f"; skipped {summary['skipped']} bad view(s)" if summary["skipped"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
