"""NOCS's own ground truth of the test sets: `gt_RTs` and `gt_handle_visibility` of its released
result pickles (`nocs_results/val/results_val_<scene>_<view>.pkl`,
`nocs_results/real_test/results_test_scene_<n>_<view>.pkl`), matched to a view's instances as
SPD's `annotate_test_data` does: the first ground-truth entry of the same class whose box differs
by at most 5 px in the sum of its four coordinates, each entry matched once.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from nocs.errors import DataError
from nocs.safe_pickle import read_pickle

BOX_TOLERANCE_PX = 5   # SPD: sum |bbox - gt_bbox| <= 5


def index_results(folder: str) -> dict[tuple[str, str], list[str]]:
    """{(scene folder name, view name): paths} of the `results_*_<scene>_<view>.pkl` files found
    anywhere under `folder` (a name is read every way it splits: `results_test_scene_1_0000`
    names ('scene_1', '0000') and ('1', '0000'))."""
    found: dict[tuple[str, str], list[str]] = {}
    for parent, _, files in os.walk(folder, followlinks=True):
        for name in sorted(files):
            if not (name.startswith("results_") and name.endswith(".pkl")):
                continue
            tokens = name[len("results_"):-len(".pkl")].split("_")
            keys = {("_".join(tokens[k:-1]), tokens[-1]) for k in range(1, len(tokens) - 1)}
            path = os.path.join(parent, name)
            for key in keys:
                found.setdefault(key, []).append(path)
    return found


def result_of_view(index: dict[tuple[str, str], list[str]], prefix: str) -> str | None:
    """The result pickle of the view `<...>/<scene>/<view>` in an index_results index, or None;
    DataError when two files name it (two splits in one --gt-results folder)."""
    paths = index.get(view_key(prefix), [])
    if len(paths) > 1:
        raise DataError(paths[1], f"names the same view as {paths[0]} (give one split's folder)")
    return paths[0] if paths else None


def view_key(prefix: str) -> tuple[str, str]:
    """(scene folder name, view name) of a view prefix `<...>/<scene>/<view>`."""
    return os.path.basename(os.path.dirname(prefix)), os.path.basename(prefix)


def read_gt(path: str) -> dict[str, np.ndarray]:
    """gt_class_ids (G,), gt_bboxes (G, 4), gt_RTs (G, 4, 4), gt_handle_visibility (G,) (ones
    when absent) of a result pickle (nocs.safe_pickle)."""
    result: Any = read_pickle(path)
    try:
        gt = {"class_ids": np.asarray(result["gt_class_ids"], dtype=np.int64).reshape(-1),
              "bboxes": np.asarray(result["gt_bboxes"], dtype=np.float64).reshape(-1, 4),
              "RTs": np.asarray(result["gt_RTs"], dtype=np.float64).reshape(-1, 4, 4)}
        hv = result.get("gt_handle_visibility")
        gt["handle_visibility"] = (np.ones(len(gt["class_ids"]), np.int64) if hv is None
                                   else np.asarray(hv, dtype=np.int64).reshape(-1))
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise DataError(path, f"not a NOCS result with ground truth ({type(err).__name__}: {err})") from None
    if len({len(v) for v in gt.values()}) != 1:
        raise DataError(path, "gt_class_ids, gt_bboxes, gt_RTs, gt_handle_visibility differ in length")
    return gt


def match_gt(gt: dict[str, np.ndarray], class_id: int, bbox: np.ndarray, taken: set[int]) -> int | None:
    """Index of the ground-truth entry of `class_id` whose box is within BOX_TOLERANCE_PX of `bbox`
    [y1, x1, y2, x2] (summed over the four), not in `taken`; None when there is none."""
    for j, (c, box) in enumerate(zip(gt["class_ids"], gt["bboxes"])):
        if c == class_id and j not in taken and np.abs(np.asarray(bbox) - box).sum() <= BOX_TOLERANCE_PX:
            return j
    return None
