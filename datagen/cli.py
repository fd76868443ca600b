"""`datagen render | preview | verify | labels`: thin wrappers over datagen.run, .preview, .verify
and datagen.release.run."""

from __future__ import annotations

import argparse
import copy
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

import yaml

from datagen.config import DEFAULTS, RULES, check_render_config, mesh_folder_spec
from datagen.interrupts import interrupts_deferred
from datagen.limits import MAX_PREVIEW_VIEWS, check_scene_count, check_side_px
from datagen.tools.verify import MAX_DEPTH_TOLERANCE_MM, SENSOR_DEPTH_TOLERANCE_MM, SENSOR_PASS_FRACTION
from nocs import categories
from nocs.cli_args import ArgumentParser, checked, finite_float, image_size, int_at_least
from nocs.config import resolve_config
from nocs.errors import UsageError, exit_on_data_error
from nocs.output_folder import check_output_folder


def _at_most_views(value: int) -> None:
    if value > MAX_PREVIEW_VIEWS:
        raise ValueError(f"{value}: at most {MAX_PREVIEW_VIEWS} views on one sheet")


def _at_most_tolerance_mm(value: float) -> None:
    if value > MAX_DEPTH_TOLERANCE_MM:
        raise ValueError(f"{value:g} mm: at most {MAX_DEPTH_TOLERANCE_MM:g} mm (beyond, "
                         "the NOCS check would accept poses off by an object's size)")


_positive_int = int_at_least(1)
_size = checked(image_size(minimum=16), lambda size: check_side_px(*size))
_scene_count = checked(_positive_int, check_scene_count)
_preview_views = checked(_positive_int, _at_most_views)
_non_negative_float = finite_float(minimum=0)
_depth_tolerance_mm = checked(_non_negative_float, _at_most_tolerance_mm)


def _png_path(text: str) -> str:
    if not text.lower().endswith(".png"):
        raise argparse.ArgumentTypeError(f"{text!r}: the sheet is a PNG, name it <name>.png")
    return text


def _shard(text: str) -> tuple[int, int]:
    try:
        i, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--shard {text!r}: expected I/N, e.g. 2/8") from None
    if not 1 <= i <= n:
        raise argparse.ArgumentTypeError(f"--shard {text!r}: I must be in 1..N")
    return i - 1, n


def build_parser() -> ArgumentParser:
    p = ArgumentParser(prog="datagen", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a CAMERA-style dataset in the NOCS layout")
    r.add_argument("--scenes", type=_scene_count, help="number of scenes (of all shards; required)")
    r.add_argument("--out", help="output folder (a split, e.g. data/train; required)")
    r.add_argument("--print-config", action="store_true",
                   help="print the resolved config (every key) as YAML and exit (no --scenes, --out)")
    r.add_argument("--config", help="YAML file overriding the defaults (configs/datagen/*.yaml)")
    r.add_argument("--seed", type=int_at_least(0), help="run seed (each scene's seed derives from it)")
    r.add_argument("--workers", type=_positive_int, default=1, help="render processes")
    r.add_argument("--views-per-scene", type=_positive_int, help="camera views per scene (CAMERA: 10)")
    r.add_argument("--size", type=_size, help="image size WxH (default 640x480)")
    r.add_argument("--backgrounds", help="folder of background images, or of RGB-D frames "
                   "(<name>_color.png + <name>_depth.png, or color/ + depth/): objects on their "
                   "real support plane (default: procedural images)")
    r.add_argument("--background-intrinsics", metavar="camera|real|fx,fy,cx,cy",
                   help="intrinsics of the RGB-D frames (default: their manifest.json, "
                        "intrinsics.txt, else REAL's for scene_<n> folders and CAMERA's otherwise)")
    r.add_argument("--background-depth-unit-mm", type=_non_negative_float, metavar="MM",
                   help="millimetres per unit of the frames' depth PNGs (default 1)")
    r.add_argument("--meshes", help="folder of category meshes (default: procedural)")
    r.add_argument("--categories", metavar="FILE",
                   help="category table (YAML: categories: [{name: box, symmetry: 2}, ...]); "
                        "default: the six NOCS categories")
    r.add_argument("--shard", type=_shard, default=(0, 1), help="I/N: render the I-th of N blocks")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("overrides", nargs="*", help="config overrides key=value, e.g. scene.objects=[2,4]")
    pv = sub.add_parser("preview", help="contact sheet of views with labels drawn")
    pv.add_argument("dataset")
    pv.add_argument("--out", type=_png_path, help="PNG path (default <dataset>/preview.png)")
    pv.add_argument("--views", type=_preview_views, default=6,
                    help=f"views on the sheet (1..{MAX_PREVIEW_VIEWS})")
    pv.add_argument("--seed", type=int_at_least(0), default=0, help="which views are picked")
    ve = sub.add_parser("verify", help="check labels against pixels over a NOCS-layout folder")
    ve.add_argument("dataset")
    ve.add_argument("--max-views", type=_positive_int, help="check at most this many views (>= 1)")
    ve.add_argument("--report", help="also write the report (Markdown) here")
    ve.add_argument("--intrinsics", metavar="camera|real|fx,fy,cx,cy",
                    help="intrinsics of the views (default: manifest.json, intrinsics.txt, else "
                         "REAL's for scene_<n> folders and CAMERA's otherwise)")
    ve.add_argument("--sensor-depth", action="store_true",
                    help="depth from a real sensor (REAL275): per-pixel tolerance "
                         f"{SENSOR_DEPTH_TOLERANCE_MM:g} mm and {100 * SENSOR_PASS_FRACTION:g} %% of an "
                         "object's pixels must pass (edges carry mixed depth)")
    ve.add_argument("--depth-tolerance-mm", type=_depth_tolerance_mm, metavar="MM",
                    help="per-pixel depth tolerance of the NOCS check (default 0.5, the rounding of "
                         f"rendered depth to whole millimetres; at most {MAX_DEPTH_TOLERANCE_MM:g})")
    la = sub.add_parser("labels", help="write the _label.pkl of every view of a NOCS release "
                        "(CAMERA / REAL275: views and obj_models only)")
    la.add_argument("dataset", help="release folder (e.g. CAMERA/train, Real/test); every "
                    "<view>_color.png below it is labelled")
    la.add_argument("--models", required=True, metavar="OBJ_MODELS",
                    help="the release's obj_models folder ({train,val}/<synset>/<model_id>/ and "
                         "{real_train,real_test}/<model_name>.obj)")
    la.add_argument("--gt-results", metavar="DIR",
                    help="NOCS's result pickles of a test set (nocs_results/val or real_test): "
                         "their gt_RTs and gt_handle_visibility are taken where they match")
    la.add_argument("--intrinsics", metavar="camera|real|fx,fy,cx,cy",
                    help="intrinsics of the views (default: manifest.json, intrinsics.txt, else "
                         "REAL's for scene_<n> folders and CAMERA's otherwise)")
    la.add_argument("--workers", type=_positive_int, default=1, help="labelling processes")
    la.add_argument("--shard", type=_shard, default=(0, 1), help="I/N: label the I-th of N blocks of views")
    la.add_argument("--force", action="store_true",
                    help="label views again, replacing labels this command did not write too")
    la.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def render_table(args: argparse.Namespace) -> categories.CategoryTable:
    """The category table of a `render` command line: --categories FILE, else the NOCS six."""
    if not args.categories:
        return categories.NOCS
    table = categories.load_table(args.categories)
    from datagen.meshes.procedural import check_generators
    check_generators(table, args.categories)
    return table


def render_config(args: argparse.Namespace,
                  table: categories.CategoryTable = categories.NOCS) -> dict[str, Any]:
    """The resolved, checked datagen config of a `render` command line (its flags are
    overrides like any key=value, checked by the same rules); scene.classes defaults to every
    class of the category table."""
    defaults: dict[str, Any] = DEFAULTS
    if table != categories.NOCS:
        defaults = copy.deepcopy(DEFAULTS)
        defaults["scene"]["classes"] = list(table.ids)
    flags = []
    if args.seed is not None:
        flags.append(f"seed={args.seed}")
    if args.views_per_scene is not None:
        flags.append(f"scene.views={args.views_per_scene}")
    if args.size is not None:
        flags += [f"image.width={args.size[0]}", f"image.height={args.size[1]}"]
    if args.backgrounds:
        flags.append(f"backgrounds.dir={os.path.abspath(args.backgrounds)}")
    if args.background_intrinsics is not None:
        flags.append(f"rgbd.intrinsics={args.background_intrinsics}")
    if args.background_depth_unit_mm is not None:
        flags.append(f"rgbd.depth_unit_mm={args.background_depth_unit_mm}")
    if args.meshes:
        flags.append(f"meshes.dir={os.path.abspath(args.meshes)}")
    return check_render_config(resolve_config(defaults, args.config, list(args.overrides) + flags, RULES),
                               table)


def parse_arguments(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parsed command line; key=value overrides may stand before or after the flags (argparse
    stops collecting them at the first flag, and intermixed parsing does not work with commands)."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    stray = [a for a in extra if a.startswith("-") or "=" not in a or not hasattr(args, "overrides")]
    if stray:
        parser.error(f"unrecognized arguments: {' '.join(stray)}")
    if extra:
        args.overrides = list(args.overrides) + extra
    if args.command == "render" and not args.print_config:   # required unless only printing
        missing = [flag for flag, value in (("--scenes", args.scenes), ("--out", args.out)) if value is None]
        if missing:
            parser.error(f"the following arguments are required: {', '.join(missing)}")
    return args


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@exit_on_data_error
def main(argv: Sequence[str] | None = None) -> int:
    """The `datagen` command (argv None: the process's own command line). Ctrl-C at any moment
    before its work is complete: 'interrupted', exit 130; after it (the summary line, interpreter
    shutdown, where it would only garble the exit with 'Exception ignored' noise) it is ignored."""
    finished = _ignore_sigint if argv is None else (lambda: None)
    code = run_command(parse_arguments(argv), finished)
    finished()
    return code


def run_command(args: argparse.Namespace, finished: Callable[[], None] = lambda: None) -> int:
    """Run a parsed `datagen` command line -> exit code (0, or 1 when verify finds failures);
    `finished()` is called once the work is complete, before the summary line."""
    if args.command == "render":
        with interrupts_deferred(exit_at_once=True):   # trimesh's imports would swallow a Ctrl-C
            from datagen.run import COMMAND, render_dataset
        table = render_table(args)
        cfg = render_config(args, table)
        if args.print_config:
            print(yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True), end="")
            return 0
        check_output_folder(args.out, inputs=[p for p in (cfg["backgrounds"]["dir"], cfg["meshes"]["dir"],
                                                          args.config, args.categories) if p],
                            command=COMMAND, reuse=True)   # resumable: its own earlier scenes are used
        spec = mesh_folder_spec(cfg)            # None: procedural meshes (no meshes.dir)
        if spec is not None:
            from datagen.worker import mesh_source_of
            source = mesh_source_of(spec, table)
            for line in source.describe():
                print(f"datagen: {line}", flush=True)
            for line in source.coverage_warnings(cfg["scene"]["classes"]):
                print(f"warning: {line}", file=sys.stderr, flush=True)
        shard, n_shards = args.shard
        summary = render_dataset(cfg, args.out, args.scenes, args.workers, shard, n_shards,
                                 progress=not args.quiet, log=print, table=table)
        finished()
        print(f"datagen: {summary['rendered']} scenes rendered ({summary['views']} views), "
              f"{summary['skipped']} already there, in {args.out}")
        return 0
    if args.command == "preview":
        from datagen.tools.preview import write_preview
        path = write_preview(args.dataset, args.out, args.views, args.seed)  # refuses an input as --out
        finished()
        print(f"datagen: preview written to {path}")
        return 0
    if args.command == "labels":
        return run_labels(args, finished)
    from datagen.tools.verify import verify_dataset
    from nocs.atomic import atomic_write_bytes
    report = verify_dataset(args.dataset, args.max_views, intrinsics=args.intrinsics,
                            sensor_depth=args.sensor_depth, depth_tolerance_mm=args.depth_tolerance_mm,
                            report_path=args.report)
    print(report.to_text())
    if args.report:
        atomic_write_bytes(args.report, (report.to_text() + "\n").encode())
    return 0 if report.ok else 1


def run_labels(args: argparse.Namespace, finished: Callable[[], None] = lambda: None) -> int:
    """`datagen labels` -> 0, or 1 when a view could not be labelled (each named on its line)."""
    from datagen.release.run import label_release, record_path
    if args.intrinsics is not None:
        from nocs.cameras import parse_intrinsics
        try:
            parse_intrinsics(args.intrinsics)
        except ValueError as err:
            raise UsageError(f"--intrinsics: {err}") from None
    shard, n_shards = args.shard
    record = label_release(args.dataset, args.models, args.gt_results, args.intrinsics, args.workers,
                           shard, n_shards, args.force, progress=not args.quiet)
    finished()
    c = record["counts"]
    rate = record["views_per_second"]
    print(f"datagen: {c['labelled']} views labelled ({c['instances']} instances: {c['from_gt']} from "
          f"--gt-results, {c['aligned']} aligned; {c['left_out']} left out), {c['done']} already "
          f"labelled, {c['kept']} with labels this command did not write (kept; --force replaces "
          f"them), {c['failed']} not labelled, in {record['seconds']:.1f} s"
          + (f" ({rate:.2f} views/s)" if rate else "") + f"; record {record_path(args.dataset, shard, n_shards)}")
    return 1 if c["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
