"""Make the shipped checkpoint from a training run: its chosen checkpoint in half precision at
fastposecnn/weights/fastposecnn_cpu.pt (what fpc-infer uses without --checkpoint), and the run's
log and curves under benchmarks/shipped/ (RESULTS.md's "Shipped checkpoint" section reads them).

    python scripts/ship_checkpoint.py RUN_DIR [--checkpoint best.pt] [--recipe configs/train/shipped_cpu.yaml]
        [--min-score T]
"""

import argparse
import os
import sys
from datetime import datetime, timezone

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from fastposecnn.checkpoint import checkpoint_table, load_checkpoint, save_checkpoint  # noqa: E402
from fastposecnn.cli import SHIPPED_CHECKPOINT  # noqa: E402
from fastposecnn.score_threshold import set_by_hand, with_min_score  # noqa: E402
from fastposecnn.training.log import copy_run_record  # noqa: E402
from nocs.errors import exit_on_data_error  # noqa: E402

SHIPPED_LOG_DIR = os.path.join(ROOT, "benchmarks", "shipped")
MAX_BYTES = 25 * 1024 * 1024


@exit_on_data_error
def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="fpc-train output_dir")
    p.add_argument("--checkpoint", default="best.pt", help="file in RUN/checkpoints")
    p.add_argument("--recipe", default="configs/train/shipped_cpu.yaml", help="recorded in the checkpoint")
    p.add_argument("--min-score", type=float, default=None,
                   help="fpc-infer's default score threshold for it (benchmarks/bench_photos.py); "
                        "default: the one fpc-train chose")
    p.add_argument("--out", default=SHIPPED_CHECKPOINT)
    args = p.parse_args(argv)
    model, ckpt = load_checkpoint(os.path.join(args.run, "checkpoints", args.checkpoint))
    extra = dict(ckpt.get("extra") or {})
    extra.update({"recipe": args.recipe, "shipped_from": f"{os.path.basename(os.path.abspath(args.run))}/"
                  f"checkpoints/{args.checkpoint}",
                  "shipped_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                  "precision": "float16 weights (loaded as float32)"})
    if args.min_score is not None:    # else the threshold fpc-train chose (fastposecnn.score_threshold)
        extra = with_min_score(extra, set_by_hand(args.min_score, "scripts/ship_checkpoint.py --min-score"))
    save_checkpoint(args.out, model, extra, half=True, table=checkpoint_table(ckpt))
    size = os.path.getsize(args.out)
    if size > MAX_BYTES:
        raise SystemExit(f"error: {args.out}: {size / 2**20:.1f} MB, over the 25 MB the repository takes")
    copy_run_record(args.run, SHIPPED_LOG_DIR)
    print(f"shipped step {extra.get('step')} of {args.run} -> {args.out} ({size / 2**20:.1f} MB); "
          f"log, curves and config -> {os.path.relpath(SHIPPED_LOG_DIR, ROOT)}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
