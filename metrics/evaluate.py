"""The evaluation API: result dicts (or pickle paths) -> EvaluationResult (AP arrays + summary).

The steps 1-9 of metrics/README.md ("Evaluation semantics"), vectorised over all images, pairs
and thresholds. Layout of the arrays is the reference's: row 0 background (zeros), rows 1..K the
classes by id (K = 6 for the NOCS six), the last row the mean over the classes (np.mean, so a NaN
class row makes the mean NaN, as in the reference). Pose thresholds get 360 degrees and 100 cm
appended. The classes and their symmetries are those of the category table the results carry
(nocs.results_io.result_table; absent = the NOCS six, whose semantics are the reference's):
continuous about y, N-fold about y (best 3D IoU over the N turns of the prediction, smallest
rotation error over the N symmetries of the GT), the handle rule where declared.

Value conventions kept from the reference: a class with no GT gives AP 0 if it has no
predictions either and NaN if it has some (recall 0/0); classes left out with `classes=` are NaN
and the mean is over the classes evaluated. Other reference facts reproduced: IoUs are stored as
float32 before matching; recall is float32; sorts are reversed stable ascending sorts (ties: the
later prediction / GT first), the pose walk a stable ascending sort.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass, field
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from nocs import categories
from nocs.results_io import load_result, result_modality, result_table, validate_result
from nocs.errors import DataError
from nocs.metric_names import HEADLINES  # headline name -> thresholds (see there)
from nocs.type_aliases import StrPath, Array
from metrics import ap as ap_mod
from metrics.iou3d import VARIANTS, iou_3d
from metrics.matching import match_3d_groups, match_pose_groups, pair_groups
from metrics.pose_errors import pose_errors

POSE_MODES = ("pose-only", "with-detection")
DEFAULT_IOU_THRESHOLDS = np.linspace(0, 1, 101)
DEFAULT_DEGREE_THRESHOLDS = list(range(0, 61, 1))
DEFAULT_SHIFT_THRESHOLDS = list(np.linspace(0, 1, 31) * 15)
DEFAULT_IOU_POSE_THRESHOLD = 0.1
APPENDED_DEGREES, APPENDED_CM = 360, 100
N_ROWS = categories.NUM_CLASSES + 2    # the NOCS six's; a table of K classes has K + 2 rows



@dataclass
class EvaluationResult:
    """AP arrays in the reference layout and what produced them.

    iou_aps: (K + 2, T) AP per class row and IoU threshold; pose_aps: (K + 2, nd + 1, ns + 1) per
    degree and cm threshold (360 and 100 appended). counts: per class n_gt, n_pred, n_gt_pose.
    table: the category table of the results (K classes; the NOCS six: K = 6).
    """
    iou_thresholds: np.ndarray
    degree_thresholds: list
    shift_thresholds: list
    iou_aps: np.ndarray
    pose_aps: np.ndarray
    iou_variant: str
    pose_mode: str
    iou_pose_threshold: float
    classes: tuple
    n_images: int
    counts: pd.DataFrame
    skipped: list = field(default_factory=list)
    table: categories.CategoryTable = categories.NOCS
    modality: str = "rgb"          # the results' test-time input: rgb | rgbd

    def headline(self, name: str, row: Any = -1) -> float:
        """AP (fraction) of a headline metric at a class row (class id, or -1 = mean); NaN if the
        metric's thresholds are not among those evaluated."""
        index = self._headline_index(name)
        if index is None:
            return float("nan")
        return float(self.iou_aps[row, index[0]] if len(index) == 1 else self.pose_aps[(row,) + index])

    def _headline_index(self, name: str) -> Any:
        """(i,) into iou_aps columns or (d, s) into pose_aps, or None if not evaluated."""
        spec = HEADLINES[name]
        if spec[0] == "iou":
            i = _find(self.iou_thresholds, spec[1])
            return None if i is None else (i,)
        d = -1 if spec[1] is None else _find(self.degree_thresholds[:-1], spec[1])
        s = -1 if spec[2] is None else _find(self.shift_thresholds[:-1], spec[2])
        return None if d is None or s is None else (d, s)

    def available_headlines(self) -> list[str]:
        """Names of the headline metrics whose thresholds were evaluated."""
        return [name for name in HEADLINES if self._headline_index(name) is not None]

    def summary(self) -> pd.DataFrame:
        """DataFrame of the headline metrics in percent: index = class names + 'mean'."""
        names = self.available_headlines()
        rows = list(self.classes) + [-1]
        index = [self.table.class_names[c] for c in self.classes] + ["mean"]
        data = [[100 * self.headline(n, r) for n in names] for r in rows]
        return pd.DataFrame(data, index=pd.Index(index, name="class"), columns=names)


def _find(values: Sequence[float] | Array, x: Any) -> int | None:
    values = np.asarray(values, dtype=np.float64)
    hit = np.nonzero(np.isclose(values, x, rtol=0, atol=1e-9))[0]
    return int(hit[0]) if len(hit) else None


def collect_result_files(paths: Iterable[StrPath]) -> list[StrPath]:
    """Folders (their results_*.pkl, sorted) and files -> list of paths; DataError when empty,
    and when one file is reached twice (the same folder or file given twice, also through
    another path or a link to it): its images would be counted twice."""
    files: list[StrPath] = []
    seen: dict[tuple[int, int], StrPath] = {}
    for p in paths:
        found: list[StrPath]
        if os.path.isdir(p):
            found = list(sorted(glob.glob(os.path.join(p, "results_*.pkl"))))
            if not found:
                raise DataError(p, "no results_*.pkl files in this folder")
        elif os.path.exists(p):
            found = [p]
        else:
            raise DataError(p, "not found")
        for f in found:
            st = os.stat(f)
            first = seen.setdefault((st.st_dev, st.st_ino), f)
            if first is not f:
                raise DataError(p, f"gives {f}, the same file as {first}: each result would be "
                                   "counted twice (give every run once)")
        files += found
    return files


def _load_all(results: Any, skip_bad: bool, progress: bool) -> Any:
    """results: dicts or paths (a folder is not accepted here) -> validated dicts, skipped msgs."""
    out, skipped = [], []
    items = tqdm(results, desc="reading results", unit="file", disable=not progress, leave=False)
    for i, item in enumerate(items):
        try:
            if isinstance(item, dict):
                out.append(validate_result(item, f"<results[{i}]>"))
            else:
                out.append(load_result(os.fspath(item)))
        except DataError as err:
            if not skip_bad:
                raise
            skipped.append(str(err))
    return out, skipped


def common_table(results: Sequence[dict[str, Any]]) -> categories.CategoryTable:
    """The one category table of validated result dicts; DataError when they carry two."""
    tables: dict[categories.CategoryTable, Any] = {}
    for r in results:
        tables.setdefault(result_table(r), r.get("image_path", r.get("image_id", "?")))
    if len(tables) > 1:
        (a, where_a), (b, where_b) = list(tables.items())[:2]
        raise DataError("<results>", f"results of two category tables ({', '.join(a.names)} in "
                                     f"{where_a}; {', '.join(b.names)} in {where_b}): evaluate each "
                                     "table's results apart")
    return next(iter(tables), categories.NOCS)


def common_modality(results: Sequence[dict[str, Any]]) -> str:
    """The one test-time input (rgb | rgbd) of validated result dicts; DataError when they mix two."""
    found: dict[str, Any] = {}
    for r in results:
        found.setdefault(result_modality(r), r.get("image_path", r.get("image_id", "?")))
    if len(found) > 1:
        (a, where_a), (b, where_b) = list(found.items())[:2]
        raise DataError("<results>", f"results of two input modalities ({a} in {where_a}; {b} in "
                                     f"{where_b}): evaluate each modality's results apart")
    return next(iter(found), "rgb")


def _flatten(results: Any, classes: Any, n_rows: int = N_ROWS) -> Any:
    """Concatenate all instances: dict of per-GT and per-prediction arrays, classes filtered."""
    def cat(key: Any, shape: Any, dtype: Any = np.float64) -> Any:
        parts = [r[key] for r in results]
        return np.concatenate(parts).astype(dtype) if parts else np.zeros((0,) + shape, dtype)

    def image_index(key: Any) -> Any:
        return np.repeat(np.arange(len(results)), [len(r[key]) for r in results]).astype(np.int64)

    gt = dict(img=image_index("gt_class_ids"), cls=cat("gt_class_ids", (), np.int64),
              RT=cat("gt_RTs", (4, 4)), scale=cat("gt_scales", (3,)),
              hv=cat("gt_handle_visibility", (), np.int64))
    pr = dict(img=image_index("pred_class_ids"), cls=cat("pred_class_ids", (), np.int64),
              RT=cat("pred_RTs", (4, 4)), scale=cat("pred_scales", (3,)),
              score=cat("pred_scores", ()))
    keep_g, keep_p = np.isin(gt["cls"], classes), np.isin(pr["cls"], classes)
    gt = {k: v[keep_g] for k, v in gt.items()}
    pr = {k: v[keep_p] for k, v in pr.items()}
    # Group key = image * n_rows + class; predictions in descending score order inside each group
    # (ties: the later one first), GTs in their original order.
    gt["key"] = gt["img"] * n_rows + gt["cls"]
    pr["key"] = pr["img"] * n_rows + pr["cls"]
    p_order = np.lexsort((-np.arange(len(pr["key"])), -pr["score"], pr["key"]))
    g_order = np.argsort(gt["key"], kind="stable")
    return {k: v[g_order] for k, v in gt.items()}, {k: v[p_order] for k, v in pr.items()}


def _symmetry(cls: Array, hv: Array, table: categories.CategoryTable) -> tuple[Array, Array]:
    """(n,) class ids and handle visibility -> ((n,) bool continuous about y, (n,) int folds about
    y: 1 none, N N-fold), by the table's symmetry and handle rule (evaluation rule)."""
    orders = table.symmetry_orders(cls, hv)
    return orders == 0, np.maximum(orders, 1)


def _class_aps(tp: Callable[[Array], Array], pred_cls: Array, scores: Array, n_gt: Array,
               classes: Sequence[int], n_thr: int, n_rows: int = N_ROWS) -> Array:
    """tp(rows) -> (n, T) TP flags of predictions (global order) -> (K + 2, T) AP rows incl. mean."""
    aps = np.zeros((n_rows, n_thr))
    for c in range(1, n_rows - 1):
        if c not in classes:
            aps[c] = np.nan
            continue
        rows = np.nonzero(pred_cls == c)[0]
        rows = rows[ap_mod.score_order(scores[rows])]
        aps[c] = ap_mod.average_precision_sorted(tp(rows), int(n_gt[c]))
    aps[-1] = np.mean(aps[list(classes)], axis=0)
    return aps


def evaluate(results: Any, iou_thresholds: Sequence[float] | Array = DEFAULT_IOU_THRESHOLDS,
             degree_thresholds: Sequence[float] | Array = DEFAULT_DEGREE_THRESHOLDS,
             shift_thresholds: Sequence[float] | Array = DEFAULT_SHIFT_THRESHOLDS, iou_variant: Any = "reference",
             pose_mode: Any = "pose-only", iou_pose_threshold: Any = DEFAULT_IOU_POSE_THRESHOLD,
             classes: Any | None = None, skip_bad: bool = False,
             progress: bool = False) -> EvaluationResult:
    """Score per-image NOCS results.

    results: list of result dicts or of pickle paths (in image order), or one folder of
    results_*.pkl (read in sorted order); iou_thresholds (T,);
    degree_thresholds (nd,) and shift_thresholds (ns,) in degrees / cm, without the appended
    360 / 100; iou_variant "reference" | "per-axis"; pose_mode "pose-only" (pose matching among
    detections matched at 3D IoU > iou_pose_threshold) | "with-detection" (no pre-filter);
    classes: ids or names (default all of the results' category table); skip_bad: leave out bad files (listed in .skipped)
    instead of raising DataError; progress: a tqdm bar while reading. An empty input raises
    DataError.
    """
    if iou_variant not in VARIANTS:
        raise ValueError(f"unknown 3D IoU variant {iou_variant!r} (known: {', '.join(VARIANTS)})")
    if pose_mode not in POSE_MODES:
        raise ValueError(f"unknown pose mode {pose_mode!r} (known: {', '.join(POSE_MODES)})")
    if isinstance(results, (str, os.PathLike)):
        results = collect_result_files([results])
    results = list(results)
    if not results:
        raise DataError("<results>", "no result files to evaluate")
    loaded, skipped = _load_all(results, skip_bad, progress)
    if not loaded:
        raise DataError("<results>", f"no usable result files ({len(skipped)} bad)")
    table = common_table(loaded)
    modality = common_modality(loaded)
    classes = resolve_classes(classes, table)
    n_rows = table.num_classes + 2
    iou_thr = np.asarray(iou_thresholds, dtype=np.float64)
    deg_list = list(degree_thresholds) + [APPENDED_DEGREES]
    cm_list = list(shift_thresholds) + [APPENDED_CM]
    gt, pr = _flatten(loaded, classes, n_rows)
    n_gt = np.bincount(gt["cls"], minlength=n_rows)

    # 3D IoU of all (prediction, GT) pairs of one image and class; matched at every threshold
    # plus the pose pre-filter threshold (last column).
    groups = pair_groups(pr["key"], gt["key"])
    sym, folds = _symmetry(gt["cls"][groups.pair_gt], gt["hv"][groups.pair_gt], table)
    iou = iou_3d(pr["RT"][groups.pair_pred], pr["scale"][groups.pair_pred],
                 gt["RT"][groups.pair_gt], gt["scale"][groups.pair_gt], sym, iou_variant, folds)
    iou = iou.astype(np.float32).astype(np.float64)
    m3 = match_3d_groups(groups, iou, np.r_[iou_thr, iou_pose_threshold])
    iou_aps = _class_aps(lambda rows: m3.pred_tp(rows)[:, :-1], pr["cls"], pr["score"], n_gt,
                         classes, len(iou_thr), n_rows)

    # Pose matching, among the detections matched at iou_pose_threshold ("pose only").
    if pose_mode == "pose-only":
        keep_p, gt_rows = m3.matched_at(len(iou_thr))
        keep_g = np.zeros(len(gt["cls"]), dtype=bool)
        keep_g[gt_rows] = True
    else:
        keep_p, keep_g = np.ones(len(pr["cls"]), bool), np.ones(len(gt["cls"]), bool)
    gp = {k: v[keep_g] for k, v in gt.items()}
    pp = {k: v[keep_p] for k, v in pr.items()}
    pgroups = pair_groups(pp["key"], gp["key"])
    psym, pfolds = _symmetry(gp["cls"][pgroups.pair_gt], gp["hv"][pgroups.pair_gt], table)
    deg, cm = pose_errors(pp["RT"][pgroups.pair_pred], gp["RT"][pgroups.pair_gt], psym, pfolds)
    mp = match_pose_groups(pgroups, deg, cm, deg_list, cm_list)
    n_gt_pose = np.bincount(gp["cls"], minlength=n_rows)
    nd, ns = len(deg_list), len(cm_list)
    pose_aps = _class_aps(lambda rows: mp.pred_tp(rows).reshape(len(rows), nd * ns), pp["cls"],
                          pp["score"], n_gt_pose, classes, nd * ns, n_rows).reshape(n_rows, nd, ns)

    sel = list(classes)
    counts = pd.DataFrame(
        {"n_gt": n_gt[sel], "n_pred": np.bincount(pr["cls"], minlength=n_rows)[sel],
         "n_gt_pose": n_gt_pose[sel], "n_pred_pose": np.bincount(pp["cls"], minlength=n_rows)[sel]},
        index=pd.Index([table.class_names[c] for c in classes], name="class"))
    return EvaluationResult(iou_thr, deg_list, cm_list, iou_aps, pose_aps, iou_variant, pose_mode,
                            float(iou_pose_threshold), classes, len(loaded), counts, skipped, table,
                            modality)


class UnknownClasses(ValueError):
    """A class selection (`classes=`) naming no class, or one the category table does not have."""


def resolve_classes(classes: Any, table: categories.CategoryTable = categories.NOCS) -> tuple[int, ...]:
    """None (all), or ids / names of `table` -> sorted tuple of class ids; UnknownClasses (a
    ValueError) for unknown ones."""
    if classes is None:
        return table.ids
    ids = set()
    for c in classes:
        try:
            ids.add(table.by_id(c).id if isinstance(c, (int, np.integer)) or str(c).isdigit()
                    else table.by_name(str(c)).id)
        except KeyError as err:
            raise UnknownClasses(str(err).strip("'\"")) from None
    if not ids:
        raise UnknownClasses("no classes selected")
    return tuple(sorted(ids))
