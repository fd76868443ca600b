"""`fpc-metrics eval` and `fpc-metrics compare`: thin command lines over metrics.evaluate/compare."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

import numpy as np

from nocs.cli_args import ArgumentParser, finite_float
from nocs.errors import UsageError, exit_on_data_error
from metrics.compare.comparison import COMMAND as COMPARE_COMMAND, compare
from metrics.compare.report import console
from metrics.evaluate import (DEFAULT_DEGREE_THRESHOLDS, collect_result_files, DEFAULT_IOU_POSE_THRESHOLD,
                              DEFAULT_IOU_THRESHOLDS, DEFAULT_SHIFT_THRESHOLDS, POSE_MODES, EvaluationResult, UnknownClasses,
                              evaluate)
from metrics.iou3d import VARIANTS
from metrics.compare.published import DATASETS, MODALITIES
from nocs.output_folder import check_output_folder
from nocs.limits import check_memory_estimate
from metrics.report.eval_report import scored_items
from metrics.report.markdown import markdown_table
from metrics.report.run_files import EVAL_COMMAND, write_run
from metrics.scored import scored_record


POSE_BYTES_PER_CELL = 8 * 8 * 4   # (degree, cm) cell: 8 class rows, float64, a few copies
MAX_THRESHOLDS = 10_000
"""Most values of one threshold list (the pose APs hold degrees x shifts cells per class)."""


def parse_thresholds(text: str, integers: bool = False) -> list[float] | list[int]:
    """'start:stop:step' (inclusive, evenly spaced) or 'a,b,c' -> list of floats (or ints)."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            n = int(round((stop - start) / step)) + 1
            if n > MAX_THRESHOLDS:
                raise argparse.ArgumentTypeError(
                    f"threshold list {text!r} has {n:.3g} values, at most {MAX_THRESHOLDS:,} are evaluated")
            values = list(np.linspace(start, stop, n))
        else:
            values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad threshold list {text!r} (use start:stop:step or a,b,c)") from None
    if not values or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"bad threshold list {text!r}")
    if integers and all(float(v).is_integer() for v in values):
        return [int(v) for v in values]
    return [float(v) for v in values]


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog="fpc-metrics", description="NOCS-compatible evaluation.")
    sub = ap.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("eval", help="score result pickles; write AP pickles, summary, report, plots")
    ev.add_argument("results", nargs="+", help="folders of results_*.pkl and/or pickle files")
    ev.add_argument("--out", required=True, help="output folder (written atomically)")
    ev.add_argument("--force", action="store_true", help="replace an existing output folder")
    ev.add_argument("--skip-bad", action="store_true", help="warn about bad files and leave them out")
    ev.add_argument("--iou-variant", choices=VARIANTS, default="reference")
    ev.add_argument("--pose-mode", choices=POSE_MODES, default="pose-only")
    ev.add_argument("--iou-thresholds", type=parse_thresholds, default=None,
                    help="3D IoU thresholds (default 0:1:0.01)")
    ev.add_argument("--degrees", type=lambda t: parse_thresholds(t, True), default=None,
                    help="rotation thresholds, degrees (default 0:60:1; 360 is appended)")
    ev.add_argument("--shifts", type=parse_thresholds, default=None,
                    help="translation thresholds, cm (default 0:15:0.5; 100 is appended)")
    ev.add_argument("--iou-pose-threshold", type=finite_float(0, 1), default=DEFAULT_IOU_POSE_THRESHOLD,
                    help="3D IoU of the pose-only pre-filter (default 0.1)")
    ev.add_argument("--classes", nargs="+", default=None, metavar="CLASS",
                    help="class names or ids, space- or comma-separated (bottle mug, bottle,mug; "
                         "default all)")
    ev.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    cp = sub.add_parser("compare", help="compare eval runs with each other and the published numbers")
    cp.add_argument("runs", nargs="+", help="fpc-metrics eval output folders")
    cp.add_argument("--dataset", default=None, help=f"{' | '.join(DATASETS)} | all (default: the runs' "
                    "test set where it is one of those, else all)")
    cp.add_argument("--modality", default=None, help=f"only published methods with this test-time "
                    f"input: {' | '.join(MODALITIES)} | all (default: the runs' input)")
    cp.add_argument("--methods", default=None,
                    help="comma-separated method names of published.yaml (default all)")
    cp.add_argument("--out", default=None,
                    help="folder for comparison.csv, differences.csv, comparison.md, plots, report.html")
    cp.add_argument("--force", action="store_true", help="replace an existing output folder")
    return ap


def no_ground_truth(result: EvaluationResult) -> list[str]:
    """Names of the evaluated classes without a single ground-truth instance."""
    return [name for name, n in result.counts["n_gt"].items() if n == 0]


def run_eval(args: argparse.Namespace) -> int:
    check_output_folder(args.out, args.force, args.results, EVAL_COMMAND)
    n_deg = len(args.degrees if args.degrees is not None else DEFAULT_DEGREE_THRESHOLDS) + 1
    n_cm = len(args.shifts if args.shifts is not None else DEFAULT_SHIFT_THRESHOLDS) + 1
    check_memory_estimate(f"--degrees x --shifts ({n_deg} x {n_cm} cells per class)",
                          POSE_BYTES_PER_CELL * n_deg * n_cm)
    files = collect_result_files(args.results)
    scored = scored_record(files)        # what they scored: fpc-infer's records beside them
    # names and ids of the category table the results carry (evaluate reads it): checked there
    classes = [c.strip() for c in ",".join(args.classes).split(",") if c.strip()] if args.classes else None
    try:
        result = evaluate(
            files,
            iou_thresholds=args.iou_thresholds if args.iou_thresholds is not None else DEFAULT_IOU_THRESHOLDS,
            degree_thresholds=args.degrees if args.degrees is not None else DEFAULT_DEGREE_THRESHOLDS,
            shift_thresholds=args.shifts if args.shifts is not None else DEFAULT_SHIFT_THRESHOLDS,
            iou_variant=args.iou_variant, pose_mode=args.pose_mode,
            iou_pose_threshold=args.iou_pose_threshold, classes=classes, skip_bad=args.skip_bad,
            progress=True)
    except UnknownClasses as err:
        raise UsageError(f"argument --classes: {' '.join(args.classes)!r}: {err}") from None
    for msg in result.skipped:
        print(f"warning: {msg} (skipped)", file=sys.stderr)
    for name in no_ground_truth(result):
        print(f"warning: class {name} has no ground truth in these results: as in the NOCS reference, "
              "its 3D IoU AP is NaN if it has predictions (the 3D mean too) and its pose-only AP is 0, "
              "counted in the pose mean (metrics/README.md)", file=sys.stderr)
    written = write_run(result, args.out, plots_too=not args.no_plots, force=args.force,
                        inputs=args.results, scored=scored)
    print(markdown_table(result.summary()))
    for line in scored_items(result, scored):      # what it scored, as report.md says it
        print(line)
    print(f"{result.n_images} images ({len(result.skipped)} skipped), 3D IoU variant "
          f"{result.iou_variant}, {result.pose_mode}; {len(written)} files in {args.out}")
    return 0


def run_compare(args: argparse.Namespace) -> int:
    if args.out:
        check_output_folder(args.out, args.force, args.runs, COMPARE_COMMAND)
    methods = args.methods.split(",") if args.methods else None
    comp, _ = compare(args.runs, args.dataset, args.out, args.force, args.modality, methods)
    print(console(comp))
    if args.out:
        print(f"report: {os.path.join(args.out, 'report.html')} (and comparison.md with the runs' "
              "provenance, differences and sources; comparison.csv, differences.csv, the plots)")
    else:
        print("the full comparison (the runs' provenance, differences, class-wise values, sources): "
              "give --out DIR")
    return 0


@exit_on_data_error
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_eval(args) if args.command == "eval" else run_compare(args)


if __name__ == "__main__":
    main()
