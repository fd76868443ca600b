"""One view of a NOCS release -> its `_label.pkl` dict (the keys of datagen's writer, SPD's too).

Per meta line of a labelled class (not 0) whose id is in the mask, as SPD's `process_data`:
the mask's box (y2, x2 exclusive); the instance is left out when its box is wider than 600 / 640
or taller than 440 / 480 of the image (SPD: a CAMERA rendering error; SPD drops the whole view,
here only that instance, so that every view keeps a label its readers find) or when fewer than
64 of its pixels have depth (SPD's rule). Its size comes from obj_models (datagen.release.models),
its pose from NOCS's result pickle where one is given and matches (datagen.release.gt_results),
else from the NOCS map: CAMERA models (no metric size) by a similarity fit to the back-projected
depth, REAL's scanned models (known size) by PnP (nocs.align); a bad fit is left out.
Mugs keep the NOCS convention (tight-box frame; SPD's mug_meta re-labelling is not applied).
Handle visibility: NOCS's where given, else estimated from the NOCS map (`handle_seen`).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage

from datagen.config import DEFAULTS
from nocs.align import fit_problem, pnp_known_scale, similarity_ransac
from datagen.release.gt_results import match_gt
from datagen.release.models import model_size
from nocs import categories
from nocs.dataset_io import BACKGROUND_MASK_VALUE, read_coord, read_depth, read_mask, read_meta
from nocs.errors import DataError
from nocs.pose import backproject_pixels, bbox_from_mask, make_RT, split_RT

MIN_DEPTH_PIXELS = 64                        # SPD: fewer valid depth pixels -> instance dropped
WIDE_BOX_FRACTION = (600 / 640, 440 / 480)   # SPD: a box wider / taller than this -> rendering error
HANDLE_MARGIN = 0.01                         # NOCS units beyond the body's radius that count as handle
MIN_HANDLE_PIXELS = DEFAULTS["labels"]["min_handle_pixels"]   # as datagen render's labels
LABELLED_BY = "datagen labels"               # the `labelled_by` value of this command's labels


@dataclass
class ViewResult:
    """What labelling one view gave: the label (None: the view could not be read), lines naming
    each instance left out and why, notes (e.g. no ground truth in --gt-results), counts."""

    label: dict[str, Any] | None
    left_out: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    from_gt: int = 0
    aligned: int = 0


def handle_seen(nocs: np.ndarray, extents: np.ndarray) -> int:
    """1 when at least MIN_HANDLE_PIXELS of a mug's NOCS points (N, 3) lie beyond its body, else 0.

    The NOCS mug stands on +y with its handle toward +x and a round body, so the body's diameter
    is the box's z extent and its axis lies that radius in from the box's -x face (the rule SPD's
    mug re-centring uses): handle points have x - 0.5 > -extent_x / 2 + extent_z + HANDLE_MARGIN.
    """
    limit = -extents[0] / 2 + extents[2] + HANDLE_MARGIN
    return int(np.count_nonzero(np.asarray(nocs)[:, 0] - 0.5 > limit) >= MIN_HANDLE_PIXELS)


def _empty_label() -> dict[str, Any]:
    return {"class_ids": [], "instance_ids": [], "model_list": [], "bboxes": np.zeros((0, 4), np.int32),
            "scales": np.zeros(0, np.float32), "rotations": np.zeros((0, 3, 3), np.float32),
            "translations": np.zeros((0, 3), np.float32), "sizes": np.zeros((0, 3), np.float32),
            "handle_visibility": np.zeros(0, np.int64)}


def _finish(rows: list[dict[str, Any]], table: categories.CategoryTable) -> dict[str, Any]:
    label: dict[str, Any] = _empty_label()
    if rows:
        label = {"class_ids": [r["class_id"] for r in rows], "instance_ids": [r["inst_id"] for r in rows],
                 "model_list": [r["model"] for r in rows],
                 "bboxes": np.array([r["bbox"] for r in rows], np.int32),
                 "scales": np.array([r["s"] for r in rows], np.float32),
                 "rotations": np.array([r["R"] for r in rows], np.float32),
                 "translations": np.array([r["t"] for r in rows], np.float32),
                 "sizes": np.array([r["extents"] for r in rows], np.float32),
                 "handle_visibility": np.array([r["hv"] for r in rows], np.int64)}
    n = len(rows)
    label["size"] = label["sizes"].copy()
    label["poses"] = np.array([make_RT(r["s"], r["R"], r["t"]) for r in rows], np.float32).reshape(n, 4, 4)
    label["symmetry_axes"] = np.tile(categories.SYMMETRY_AXIS, (n, 1)).astype(np.float32)
    label["symmetry_orders"] = table.symmetry_orders(label["class_ids"], label["handle_visibility"])
    label["labelled_by"] = LABELLED_BY
    return label


def label_view(prefix: str, models_root: str, K: np.ndarray, gt: dict[str, np.ndarray] | None = None,
               table: categories.CategoryTable = categories.NOCS) -> ViewResult:
    """Label the view `prefix` (its _mask.png, _coord.png, _depth.png, _meta.txt) with camera
    matrix K (3, 3) and the release's obj_models folder; gt: datagen.release.gt_results.read_gt of
    its NOCS result pickle, or None. DataError when a file of the view cannot be read."""
    mask = read_mask(prefix + "_mask.png")
    size = (mask.shape[1], mask.shape[0])
    coord = read_coord(prefix + "_coord.png", size)
    depth_m = read_depth(prefix + "_depth.png", size).astype(np.float64) / 1000.0
    meta = read_meta(prefix + "_meta.txt")
    ids = np.where(mask == BACKGROUND_MASK_VALUE, 0, mask)
    boxes = ndimage.find_objects(ids)             # box i: the slices of id i + 1
    present = {i + 1 for i, box in enumerate(boxes) if box is not None}
    rng = np.random.default_rng(zlib.crc32(prefix.encode()))
    result = ViewResult(None)
    entries: list[dict[str, Any]] = []
    taken: set[int] = set()
    for line in meta:
        if line.class_id == 0 or line.inst_id not in present:
            continue
        name = table.by_id(line.class_id).name if 1 <= line.class_id <= table.num_classes else "?"

        def leave_out(why: str) -> None:
            result.left_out.append(f"{prefix}: instance {line.inst_id} ({name}) left out: {why}")

        if not 1 <= line.class_id <= table.num_classes:
            leave_out(f"class id {line.class_id} is not in the category table")
            continue
        rows, cols = boxes[line.inst_id - 1]      # everything below inside the instance's box
        inst = mask[rows, cols] == line.inst_id
        bbox = bbox_from_mask(inst) + np.array([rows.start, cols.start] * 2, np.int32)
        box_w, box_h = int(bbox[3] - bbox[1]), int(bbox[2] - bbox[0])
        if box_w > WIDE_BOX_FRACTION[0] * size[0] or box_h > WIDE_BOX_FRACTION[1] * size[1]:
            leave_out(f"its box is {box_w} x {box_h} px, nearly the whole image (SPD: a rendering error)")
            continue
        crop_coord, crop_depth = coord[rows, cols], depth_m[rows, cols]
        has_coord = np.any(crop_coord > 0, axis=-1)
        valid = inst & (crop_depth > 0) & has_coord
        n_valid = int(np.count_nonzero(valid))
        if n_valid < MIN_DEPTH_PIXELS:
            leave_out(f"{n_valid} pixels with depth and NOCS values (< {MIN_DEPTH_PIXELS})")
            continue
        try:
            model = model_size(models_root, line.model)
        except DataError as err:
            leave_out(f"model {line.model} not found ({err})")
            continue
        extents = np.array(model.extents)
        v, u = np.nonzero(inst & has_coord)
        nocs = crop_coord[v, u]
        j = match_gt(gt, line.class_id, bbox, taken) if gt is not None else None
        if j is not None and gt is not None:   # (j is None without gt)
            taken.add(j)
            s, R, t = split_RT(gt["RTs"][j])
            hv = int(gt["handle_visibility"][j])
            result.from_gt += 1
        else:
            if gt is not None:
                result.notes.append(f"{prefix}: instance {line.inst_id} ({name}): no ground truth of its "
                                    "class and box in the result pickle, aligned instead")
            if model.scale_m is not None:
                uv = np.stack([u + cols.start, v + rows.start], axis=1)
                fit = pnp_known_scale(nocs, uv, K, model.scale_m)
            else:
                vd, ud = np.nonzero(valid)
                points = backproject_pixels(K, (ud + cols.start).astype(np.float64),
                                            (vd + rows.start).astype(np.float64), crop_depth[vd, ud])
                fit = similarity_ransac(crop_coord[vd, ud], points, rng)
            problem = fit_problem(fit)
            if problem is not None:
                leave_out(problem)
                continue
            s, R, t = fit.scale_m, fit.R, fit.t_m
            hv = handle_seen(nocs, extents) if table.by_id(line.class_id).handle else 1
            result.aligned += 1
        entries.append({"class_id": line.class_id, "inst_id": line.inst_id, "model": line.model.split("/")[-1],
                     "bbox": bbox, "s": s, "R": R, "t": t, "extents": extents, "hv": hv})
    result.label = _finish(entries, table)
    return result
