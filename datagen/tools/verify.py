"""`datagen verify`: label/pixel consistency checks over any NOCS-layout folder.

Per view: the files are readable and of one size, and none is missing (the colour image, mask,
meta and label always; the NOCS map and depth when the folder is a datagen render or any view
has one; with a manifest, every view of its scenes x views_per_scene); mask ids have meta lines;
label instances match meta lines (id and class); every label instance has mask pixels (a label
lists the visible instances only, in this project's renders as in SPD's labels, which take their
instances from the mask); each box bounds its mask; and, where depth and a NOCS map are
present, back-projecting each object pixel's depth and carrying it into the object frame with the
label's pose lands on the NOCS map value, within 8-bit rounding plus a depth tolerance:
|K^-1 [u, v, 1] z / s ... - nocs| <= 0.5 / 255 + tol_mm * |K^-1 [u, v, 1]| / s (+ 1e-3 slack),
for PIXEL_PASS_FRACTION of an instance's pixels. tol_mm = 0.5 for rendered depth (its rounding
to whole millimetres); with sensor depth (REAL275: noise of a few mm, mixed depth at edges) use
`sensor_depth` (SENSOR_DEPTH_TOLERANCE_MM, SENSOR_PASS_FRACTION). The intrinsics are each
view's render's (nocs.dataset_io.camera_folder: a pool keeps each render's camera) unless
given. A folder none of whose checked views labels an object fails too.
"""

from __future__ import annotations

import collections
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from datagen.limits import MAX_SCENES, MAX_VIEWS_PER_SCENE
from datagen.output.writer import FILES_RECORD, SCENE_RECORD, VIEW_FILE_KINDS
from nocs.output_folder import check_not_overlapping
from nocs.categories import NOCS, CategoryTable
from nocs.dataset_io import (BACKGROUND_MASK_VALUE, INTRINSICS_FILE_NAME, MANIFEST_NAME, camera_folder,
                             dataset_intrinsics, dataset_table, find_views, image_size, read_color,
                             read_coord, read_depth, read_mask, read_meta, view_prefix)
from nocs.cameras import Intrinsics
from nocs.errors import DataError
from nocs.label_io import load_label
from nocs.pose import backproject, camera_to_nocs
from nocs.type_aliases import Array, StrPath

CHECKS = ("files", "mask_ids", "label_ids", "visible", "boxes", "nocs_depth", "nocs_in_box")
VIEW_SUFFIXES = tuple("_" + kind for kind in VIEW_FILE_KINDS)
OPTIONAL_SUFFIXES = ("_coord.png", "_depth.png")  # CAMERA's release ships its depth apart
PIXEL_PASS_FRACTION = 0.995  # a view passes the NOCS check when this share of its pixels does
RENDERED_DEPTH_TOLERANCE_MM = 0.5
SENSOR_DEPTH_TOLERANCE_MM = 10.0
SENSOR_PASS_FRACTION = 0.9
MAX_DEPTH_TOLERANCE_MM = 100.0  # beyond, the NOCS check accepts poses off by the size of an object


@dataclass
class VerifyReport:
    root: str
    views: int = 0
    intrinsics: str = ""
    depth_tolerance_mm: float = RENDERED_DEPTH_TOLERANCE_MM
    pass_fraction: float = PIXEL_PASS_FRACTION
    instances: int = 0           # label instances over the checked views
    failures: dict[str, int] = field(default_factory=lambda: {c: 0 for c in CHECKS})
    examples: list[str] = field(default_factory=list)
    nocs_errors: list[Array] = field(default_factory=list)
    table: CategoryTable = NOCS  # the folder's category table (nocs.dataset_io.dataset_table)
    per_class: collections.Counter[str] = field(default_factory=collections.Counter)  # name -> instances

    @property
    def ok(self) -> bool:
        return self.views > 0 and self.instances > 0 and not any(self.failures.values())

    def fail(self, check: str, view: str, message: str) -> None:
        self.failures[check] += 1
        if len(self.examples) < 20:
            self.examples.append(f"{view}: {check}: {message}")

    def to_text(self) -> str:
        lines = [f"datagen verify {self.root}: {self.views} views, "
                 + ("all checks passed" if self.ok else "FAILED"),
                 f"  intrinsics {self.intrinsics}; NOCS check: depth tolerance "
                 f"{self.depth_tolerance_mm:g} mm, {100 * self.pass_fraction:g} % of pixels"]
        if self.views and not self.instances:
            lines.append(f"  no labelled object in any of the {self.views} views checked")
        if self.per_class:
            lines.append("  instances per class: " + ", ".join(
                f"{name} {self.per_class[name]}" for name in self.table.names if self.per_class[name]))
        lines += [f"  {c:12s} {self.failures[c]} failing views" for c in CHECKS]
        if self.nocs_errors:
            e = np.concatenate(self.nocs_errors)
            lines.append(f"  NOCS error over {e.size} object pixels: median {np.median(e):.4f}, "
                         f"99th percentile {np.percentile(e, 99):.4f}, max {e.max():.4f} (NOCS units)")
        lines += ["  " + x for x in self.examples]
        return "\n".join(lines)


def check_nocs(depth_mm: Array, coord: Array, mask: Array, label: dict[str, Any], K: Array, report: VerifyReport,
               view: str) -> None:
    """The back-projection check for every labelled instance of one view."""
    points = backproject(K, depth_mm.astype(np.float64) / 1000.0)
    ray_norm = np.linalg.norm(points / np.maximum(points[..., 2:3], 1e-9), axis=-1)
    has_coord = np.any(coord > 0, axis=-1)
    for i, inst in enumerate(label["instance_ids"]):
        sel = (mask == inst) & (depth_mm > 0) & has_coord
        if not sel.any():
            continue
        s = float(label["scales"][i])
        expected = camera_to_nocs(points[sel], s, label["rotations"][i].astype(np.float64),
                                  label["translations"][i].astype(np.float64))
        err = np.abs(expected - coord[sel]).max(axis=1)
        tol = 0.5 / 255 + report.depth_tolerance_mm / 1000 * ray_norm[sel] / s + 1e-3
        report.nocs_errors.append(err.astype(np.float32))
        bad = err > tol
        if bad.mean() > 1 - report.pass_fraction:
            report.fail("nocs_depth", view, f"instance {inst}: {bad.sum()} of {bad.size} pixels off "
                                            f"(max error {err.max():.4f} NOCS units)")
        if "sizes" in label:
            half = np.asarray(label["sizes"][i], float) / 2 + 0.5 / 255 + 1e-3
            outside = np.any(np.abs(coord[sel] - 0.5) > half, axis=1)
            if outside.mean() > 1 - report.pass_fraction:
                report.fail("nocs_in_box", view, f"instance {inst}: {outside.sum()} NOCS values "
                                                 "outside the labelled box")


def verify_view(prefix: str, K: Array, report: VerifyReport, expected: Sequence[str] = OPTIONAL_SUFFIXES) -> None:
    """Run every check on the view at `prefix`, recording failures in `report`; `expected`: the
    optional files (OPTIONAL_SUFFIXES) this folder's views must have."""
    view = os.path.relpath(prefix, report.root)
    try:
        for suffix in expected:
            if not os.path.exists(prefix + suffix):
                raise DataError(prefix + suffix, "file not found (other views of the folder have one)")
        color = read_color(prefix + "_color.png")
        size = (color.shape[1], color.shape[0])
        mask = read_mask(prefix + "_mask.png", size)
        meta = {m.inst_id: m for m in read_meta(prefix + "_meta.txt")}
        label = load_label(prefix + "_label.pkl", report.table)
        coord = read_coord(prefix + "_coord.png", size) if os.path.exists(prefix + "_coord.png") else None
        depth = read_depth(prefix + "_depth.png", size) if os.path.exists(prefix + "_depth.png") else None
    except DataError as err:
        report.fail("files", view, str(err))
        return
    report.instances += len(label["instance_ids"])
    report.per_class.update(report.table.by_id(c).name for c in label["class_ids"])
    ids = set(np.unique(mask).tolist()) - {BACKGROUND_MASK_VALUE}
    if ids - set(meta):
        report.fail("mask_ids", view, f"mask ids {sorted(ids - set(meta))} have no meta line")
    for inst, cid in zip(label["instance_ids"], label["class_ids"]):
        if inst not in meta or meta[inst].class_id != cid:
            report.fail("label_ids", view, f"label instance {inst} (class {cid}, "
                                           f"{report.table.by_id(cid).name}) has no matching meta line")
    for inst, (y1, x1, y2, x2) in zip(label["instance_ids"], np.asarray(label["bboxes"])):
        ys, xs = np.nonzero(mask == inst)
        if not ys.size:
            report.fail("visible", view, f"label instance {inst} has no mask pixels (a label lists "
                                         "visible instances only)")
        elif (ys.min() < y1 or xs.min() < x1 or ys.max() >= y2 or xs.max() >= x2):
            report.fail("boxes", view, f"box of instance {inst} does not bound its mask")
    if coord is not None and depth is not None:
        check_nocs(depth, coord, mask, label, K, report, view)


def dataset_files(root: StrPath, prefixes: Sequence[str]) -> list[str]:
    """Every file a datagen command reads (or a render wrote) in the folder: each view's files,
    the scene records beside them, and the root's manifest and intrinsics file; present or not."""
    files = [os.path.join(root, MANIFEST_NAME), os.path.join(root, INTRINSICS_FILE_NAME)]
    folders = dict.fromkeys(os.path.dirname(p) for p in prefixes)
    files += [os.path.join(d, name) for d in folders for name in (SCENE_RECORD, FILES_RECORD)]
    return files + [p + suffix for p in prefixes for suffix in VIEW_SUFFIXES]


def _input_at(out: StrPath, root: StrPath, prefixes: Sequence[str]) -> str | None:
    """The folder's file (dataset_files) that the path `out` is or holds, else None."""
    forms = {os.path.realpath(out),                       # out followed, and out itself
             os.path.join(os.path.realpath(os.path.dirname(os.path.abspath(out))), os.path.basename(out))}
    real_dirs = {}
    for path in dataset_files(root, prefixes):
        folder = os.path.dirname(path)
        if folder not in real_dirs:
            real_dirs[folder] = os.path.realpath(folder)
        real = os.path.join(real_dirs[folder], os.path.basename(path))
        if any(real == f or real.startswith(f.rstrip(os.sep) + os.sep) for f in forms):
            return path
    return None


def check_output_not_an_input(out: StrPath, root: StrPath, prefixes: Sequence[str], flag: str = "--out") -> None:
    """DataError naming `out` and the input when the output path `out` (given as `flag`) is the
    folder, lies above it, or is (or holds) one of its files (dataset_files): nocs.atomic's
    overlap rule, applied to every file a command reads rather than to the whole folder (an output
    may lie inside it, e.g. preview.png)."""
    try:
        check_not_overlapping(out, [root])
        return                                            # apart from the folder
    except DataError:
        real_out, real_root = os.path.realpath(out), os.path.realpath(root).rstrip(os.sep)
        found = _input_at(out, root, prefixes) if real_out.startswith(real_root + os.sep) else root
    if found is not None:
        raise DataError(out, f"would overwrite the input {found} (this {flag} is, holds or lies above "
                             f"what the command reads): choose another {flag}")


def manifest_views(root: StrPath) -> list[str] | None:
    """[prefix] of every view a datagen render's manifest promises (scenes x views_per_scene), or
    None for a folder without a manifest."""
    path = os.path.join(os.fspath(root), MANIFEST_NAME)
    if not os.path.isfile(path):
        return None
    try:
        with open(path) as f:
            manifest = json.load(f)
        scenes, views = int(manifest["scenes"]), int(manifest["views_per_scene"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise DataError(path, f"unreadable manifest ({type(err).__name__}: {err})") from None
    if not (1 <= scenes <= MAX_SCENES and 1 <= views <= MAX_VIEWS_PER_SCENE):
        raise DataError(path, f"manifest promises {scenes} scenes x {views} views: expected 1..{MAX_SCENES} "
                              f"x 1..{MAX_VIEWS_PER_SCENE}")
    return [view_prefix(root, s, v) for s in range(scenes) for v in range(views)]


def verify_dataset(root: StrPath, max_views: int | None = None, progress: bool = True, intrinsics: str | None = None,
                   sensor_depth: bool = False, depth_tolerance_mm: float | None = None,
                   report_path: StrPath | None = None) -> VerifyReport:
    """Check every view (or the first `max_views`, >= 1) under `root` -> VerifyReport.

    intrinsics: 'camera' | 'real' | 'fx,fy,cx,cy' (default: the folder's, dataset_intrinsics);
    sensor_depth: real sensor depth (tolerance SENSOR_DEPTH_TOLERANCE_MM, pass fraction
    SENSOR_PASS_FRACTION); depth_tolerance_mm overrides the tolerance. report_path: where the
    caller will write the report (refused, before any check, when it is one of the folder's files).
    """
    if max_views is not None and int(max_views) < 1:
        raise ValueError(f"max_views {max_views}: must be at least 1 (or None for every view)")
    all_prefixes = find_views(root)
    if not all_prefixes:
        raise DataError(root, "no views (*_color.png) found")
    if report_path is not None:
        check_output_not_an_input(report_path, root, all_prefixes, "--report")
    promised = manifest_views(root)
    expected = tuple(s for s in OPTIONAL_SUFFIXES
                     if promised is not None or any(os.path.exists(p + s) for p in all_prefixes))
    prefixes = all_prefixes[:max_views] if max_views else all_prefixes
    cameras = {}      # folder -> (Intrinsics, source): each view's render's (a pool keeps each one's)

    def camera_of(prefix: str) -> Intrinsics:
        folder = os.fspath(root) if intrinsics is not None else camera_folder(prefix, root)
        if folder not in cameras:
            cameras[folder] = dataset_intrinsics(folder, intrinsics, image_size(prefix + "_color.png"),
                                                 with_source=True)
        return cameras[folder][0]

    tolerance = depth_tolerance_mm if depth_tolerance_mm is not None else (
        SENSOR_DEPTH_TOLERANCE_MM if sensor_depth else RENDERED_DEPTH_TOLERANCE_MM)
    if not 0 <= tolerance <= MAX_DEPTH_TOLERANCE_MM:
        raise ValueError(f"depth tolerance {tolerance!r} mm: expected 0..{MAX_DEPTH_TOLERANCE_MM:g} mm "
                         "(beyond, the NOCS check would accept poses off by an object's size)")
    report = VerifyReport(root=os.fspath(root), depth_tolerance_mm=float(tolerance),
                          pass_fraction=SENSOR_PASS_FRACTION if sensor_depth else PIXEL_PASS_FRACTION,
                          table=dataset_table(root, all_prefixes))
    present = set(all_prefixes)
    for prefix in promised or ():
        if prefix not in present:
            report.fail("files", os.path.relpath(prefix, report.root),
                        f"view missing ({prefix}_color.png not found; {MANIFEST_NAME} promises it)")
    for prefix in tqdm(prefixes, desc="verify", unit="view", disable=not progress):
        verify_view(prefix, camera_of(prefix).K, report, expected)
        report.views += 1
    report.intrinsics = "; ".join(
        f"fx {k.fx:g} fy {k.fy:g} cx {k.cx:g} cy {k.cy:g} ({source}"
        + (f", {os.path.relpath(folder, root)}" if len(cameras) > 1 else "") + ")"
        for folder, (k, source) in cameras.items())
    return report
