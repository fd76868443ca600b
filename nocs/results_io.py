"""Per-image result pickles `results_*.pkl` (the input of NOCS evaluation): load, validate, save.

Keys: image_id, image_path, gt_class_ids (N,), gt_bboxes (N, 4) [y1 x1 y2 x2], gt_RTs (N, 4, 4)
[[sR, t], [0 0 0 1]] (t in metres), gt_scales (N, 3) NOCS-unit extents, gt_handle_visibility (N,)
(missing = ones), pred_class_ids (M,), pred_bboxes (M, 4), pred_RTs (M, 4, 4), pred_scores (M,),
pred_scales (M, 3). This project adds `categories` where the class ids are not the NOCS six: the
category table's entries (nocs.categories.table_entries; absent = the NOCS six), and `modality`,
the test-time input of the method that made them: 'rgb' (absent means 'rgb') or 'rgbd'.
"""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np

from nocs import categories
from nocs.atomic import atomic_write_bytes
from nocs.errors import ConfigError, DataError
from nocs.safe_pickle import read_pickle
from nocs.pose import make_RT
from nocs.type_aliases import StrPath, Array, ArrayLike

_ARRAYS = {
    "gt_class_ids": ("gt", ()), "gt_bboxes": ("gt", (4,)), "gt_RTs": ("gt", (4, 4)),
    "gt_scales": ("gt", (3,)), "gt_handle_visibility": ("gt", ()),
    "pred_class_ids": ("pred", ()), "pred_bboxes": ("pred", (4,)), "pred_RTs": ("pred", (4, 4)),
    "pred_scores": ("pred", ()), "pred_scales": ("pred", (3,)),
}
REQUIRED_KEYS = tuple(k for k in _ARRAYS if k != "gt_handle_visibility")
TABLE_KEY = "categories"
MODALITY_KEY = "modality"
MODALITIES = ("rgb", "rgbd")
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def validate_result(result: dict[str, Any], path: StrPath) -> dict[str, Any]:
    """Check one result dict; return a copy with numpy arrays of the canonical dtypes.

    Raises DataError('<path>: <problem>') for a missing key, mismatched lengths, a non-finite
    value, an RT whose last row is not [0 0 0 1], a non-positive scale, a bad category table or a
    class id not in it.
    """
    if not isinstance(result, dict):
        raise DataError(path, f"result must be a dict, got {type(result).__name__}")
    missing = [k for k in REQUIRED_KEYS if k not in result]
    if missing:
        raise DataError(path, f"missing key(s) {', '.join(missing)}")
    out = dict(result)
    result_modality(result, path)
    table = result_table(result, path)
    n_gt = len(np.atleast_1d(result["gt_class_ids"]))
    if "gt_handle_visibility" not in out:
        out["gt_handle_visibility"] = np.ones(n_gt, dtype=np.int64)
    n = {"gt": n_gt, "pred": len(np.atleast_1d(result["pred_class_ids"]))}
    for key, (side, shape) in _ARRAYS.items():
        arr = np.asarray(out[key], dtype=np.float64)
        if arr.size == 0:
            arr = arr.reshape((0,) + shape)
        if arr.shape != (n[side],) + shape:
            raise DataError(path, f"{key} has shape {arr.shape}, expected {(n[side],) + shape}")
        if not np.isfinite(arr).all():
            raise DataError(path, f"{key} holds non-finite values")
        out[key] = arr
    for side in ("gt", "pred"):
        RTs = out[f"{side}_RTs"]
        if (np.abs(RTs[:, 3, :] - _LAST_ROW) > 1e-6).any():
            raise DataError(path, f"{side}_RTs: last row is not [0 0 0 1]")
        if len(RTs) and (np.linalg.det(RTs[:, :3, :3]) <= 0).any():
            raise DataError(path, f"{side}_RTs: scale (cube root of det) is zero or negative")
        if (out[f"{side}_scales"] <= 0).any():
            raise DataError(path, f"{side}_scales: zero or negative extent")
        ids = out[f"{side}_class_ids"]
        bad = ids[(ids != np.round(ids)) | (ids < 1) | (ids > table.num_classes)]
        if bad.size:
            raise DataError(path, f"{side}_class_ids: unknown class id {bad[0]:g}")
        out[f"{side}_class_ids"] = ids.astype(np.int64)
    out["gt_handle_visibility"] = out["gt_handle_visibility"].astype(np.int64)
    return out


def result_table(result: dict[str, Any], path: StrPath = "<result>") -> categories.CategoryTable:
    """The category table a result dict carries (nocs.categories; absent = the NOCS six);
    DataError naming `path` when its entries are bad."""
    try:
        return categories.carried_table(result.get(TABLE_KEY), path)
    except ConfigError as err:
        raise DataError(path, f"bad category table ({err})") from None


def result_modality(result: dict[str, Any], path: StrPath = "<result>") -> str:
    """The test-time input a result dict records ('rgb' when it has no MODALITY_KEY); DataError
    naming `path` for another value."""
    value = result.get(MODALITY_KEY, "rgb")
    if value not in MODALITIES:
        raise DataError(path, f"{MODALITY_KEY} {value!r} is not one of {', '.join(MODALITIES)}")
    return str(value)


def load_result(path: StrPath) -> dict[str, Any]:
    """Read (nocs.safe_pickle: restricted, latin-1 for Python 2 files) and validate one result
    pickle -> dict of numpy arrays."""
    return validate_result(read_pickle(path), path)


def save_result(path: StrPath, result: dict[str, Any]) -> None:
    """Validate and write one result dict atomically (pickle protocol 4)."""
    atomic_write_bytes(path, pickle.dumps(validate_result(result, path), protocol=4))


def gt_fields(class_ids: ArrayLike, bboxes: ArrayLike, scales: Array, rotations: ArrayLike,
              translations: ArrayLike, extents: ArrayLike,
              handle_visibility: ArrayLike | None = None) -> dict[str, Array]:
    """The gt_* fields of a result dict from per-instance arrays (N instances).

    class_ids (N,); bboxes (N, 4) [y1 x1 y2 x2]; scales (N,) box diagonal (m); rotations
    (N, 3, 3) R_obj2cam; translations (N, 3) m; extents (N, 3) NOCS units; handle_visibility
    (N,) or None (= ones). gt_RTs = make_RT(scale, R, t); gt_scales = the extents.
    """
    n = len(np.atleast_1d(class_ids))
    rotations = np.asarray(rotations, dtype=np.float64).reshape(n, 3, 3)
    translations = np.asarray(translations, dtype=np.float64).reshape(n, 3)
    scales = np.asarray(scales, dtype=np.float64).reshape(n)
    RTs = np.stack([make_RT(s, R, t) for s, R, t in zip(scales, rotations, translations)]) \
        if n else np.zeros((0, 4, 4))
    return {"gt_class_ids": np.asarray(class_ids, dtype=np.int64).reshape(n),
            "gt_bboxes": np.asarray(bboxes, dtype=np.float64).reshape(n, 4),
            "gt_RTs": RTs,
            "gt_scales": np.asarray(extents, dtype=np.float64).reshape(n, 3),
            "gt_handle_visibility": (np.ones(n, dtype=np.int64) if handle_visibility is None
                                     else np.asarray(handle_visibility, dtype=np.int64).reshape(n))}


def gt_fields_from_label(label: dict[str, Any], path: StrPath = "<label>") -> dict[str, Array]:
    """Validated `_label.pkl` dict -> the gt_* fields of a result dict (see gt_fields; the
    label's `scales` are the diagonals, its `sizes` the extents). A label without `sizes`
    raises DataError(path, ...): extents cannot be derived from it."""
    if "sizes" not in label:
        raise DataError(path, "label has no 'sizes' (NOCS-unit extents), needed for gt_scales")
    return gt_fields(label["class_ids"], label["bboxes"], label["scales"], label["rotations"],
                     label["translations"], label["sizes"], label.get("handle_visibility"))


def no_gt_fields() -> dict[str, Array]:
    """The gt_* fields of an image without ground truth."""
    return gt_fields(np.zeros(0), np.zeros((0, 4)), np.zeros(0), np.zeros((0, 3, 3)),
                     np.zeros((0, 3)), np.zeros((0, 3)))


def result_record(image_id: str, image_path: str, gt: dict[str, Any], pred: dict[str, Any],
                  table: categories.CategoryTable = categories.NOCS,
                  modality: str | None = None) -> dict[str, Any]:
    """One NOCS result dict (the format above) -> the record `fpc-metrics eval` scores.

    gt: gt_* fields (gt_fields, gt_fields_from_label or no_gt_fields); pred: per detection
    arrays class_ids (M,), bboxes (M, 4) [y1 x1 y2 x2], RTs (M, 4, 4) [[sR, t], [0 0 0 1]],
    scores (M,), extents (M, 3) NOCS units; table: the category table of the class ids (carried
    under TABLE_KEY unless it is the NOCS six); modality: the input the predictions were made
    from, 'rgb' or 'rgbd' (carried under MODALITY_KEY; None: not recorded).
    """
    m = len(np.atleast_1d(pred["class_ids"]))
    entries = categories.table_entries(table)
    carried = {} if entries is None else {TABLE_KEY: entries}
    if modality is not None:
        carried[MODALITY_KEY] = modality
    return {**carried, "image_id": image_id, "image_path": image_path, **gt,
            "pred_class_ids": np.asarray(pred["class_ids"], dtype=np.int64).reshape(m),
            "pred_bboxes": np.asarray(pred["bboxes"], dtype=np.float64).reshape(m, 4),
            "pred_RTs": np.asarray(pred["RTs"], dtype=np.float64).reshape(m, 4, 4),
            "pred_scores": np.asarray(pred["scores"], dtype=np.float64).reshape(m),
            "pred_scales": np.asarray(pred["extents"], dtype=np.float64).reshape(m, 3)}
