"""The size of a meta line's model from the release's `obj_models/` (the one place that knows its layout).

CAMERA (meta `inst class synset model_id`): `<models>/<subset>/<synset>/<model_id>/` with
`bbox.txt` (max corner row, then min corner: NOCS's loader takes row 0 - row 1 as the NOCS-unit
extents), else `model.obj` (the extents of its vertices; its z negation changes no extent).
`<models>` may also be one subset folder itself (`obj_models/train`).
REAL (meta `inst class model_name`): flat `<models>/<subset>/<model_name>.obj` (`real_train`,
`real_test`) or `<models>/<model_name>.obj`, with `<model_name>.txt` beside (the scanned model's
extents in metres, as NOCS's loader and SPD's preparation read them), else the extents of the
`.obj`'s vertices (metres). A REAL model's NOCS extents are the metric ones over their norm, and
its scale (the pose's s) is that norm.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from nocs.errors import DataError
from nocs.input_files import read_text
from nocs.type_aliases import Array, ArrayLike, StrPath


@dataclass(frozen=True)
class ModelSize:
    """extents (3,) in NOCS units (the label's `sizes`); scale_m: the metric box diagonal where the
    release knows it (REAL's scanned models), else None (CAMERA: the pose's scale is fitted)."""

    extents: tuple[float, float, float]
    scale_m: float | None
    path: str


def _obj_extents(path: StrPath) -> Array:
    """(3,) extents of the `v` lines of an OBJ file."""
    vertices = [line.split()[1:4] for line in read_text(path).splitlines() if line.startswith("v ")]
    try:
        v = np.array(vertices, dtype=np.float64)
    except ValueError:
        raise DataError(path, "a 'v' line does not hold three numbers") from None
    if v.ndim != 2 or len(v) < 2 or not np.all(np.isfinite(v)):
        raise DataError(path, "no finite vertices")
    return v.max(axis=0) - v.min(axis=0)


def _numbers(path: StrPath, count: int) -> Array:
    try:
        values = np.array(read_text(path).split(), dtype=np.float64)
    except ValueError:
        raise DataError(path, "expected numbers only") from None
    if values.size != count or not np.all(np.isfinite(values)):
        raise DataError(path, f"expected {count} finite numbers, found {values.size}")
    return values


def _checked(extents: ArrayLike, path: StrPath) -> tuple[Array, float]:
    extents = np.abs(np.asarray(extents, dtype=np.float64))
    norm = float(np.linalg.norm(extents))
    if not norm > 0:
        raise DataError(path, "the model's box is empty")
    return extents, norm


def _subsets(models_root: StrPath) -> list[str]:
    root = os.fspath(models_root)
    try:
        below = sorted(e.path for e in os.scandir(root) if e.is_dir())
    except OSError as err:
        raise DataError(root, err.strerror or str(err)) from None
    return [root] + below


@lru_cache(maxsize=4096)
def model_size(models_root: str, model: str) -> ModelSize:
    """The ModelSize of a meta line's model (`synset/model_id` for CAMERA, a name for REAL) under
    `models_root`; DataError naming what was looked for when no file has it."""
    if "/" in model:
        synset, model_id = model.split("/", 1)
        for folder in (os.path.join(s, synset, model_id) for s in _subsets(models_root)):
            bbox, obj = os.path.join(folder, "bbox.txt"), os.path.join(folder, "model.obj")
            if os.path.isfile(bbox):
                corners = _numbers(bbox, 6).reshape(2, 3)
                extents, _ = _checked(corners[0] - corners[1], bbox)
                return ModelSize(tuple(extents), None, bbox)
            if os.path.isfile(obj):
                extents, _ = _checked(_obj_extents(obj), obj)
                return ModelSize(tuple(extents), None, obj)
        raise DataError(models_root, f"no <subset>/{synset}/{model_id}/bbox.txt or model.obj")
    for subset in _subsets(models_root):
        txt, obj = os.path.join(subset, model + ".txt"), os.path.join(subset, model + ".obj")
        if os.path.isfile(txt):
            extents_m, norm = _checked(_numbers(txt, 3), txt)
        elif os.path.isfile(obj):
            extents_m, norm = _checked(_obj_extents(obj), obj)
            txt = obj
        else:
            continue
        return ModelSize(tuple(extents_m / norm), norm, txt)
    raise DataError(models_root, f"no <subset>/{model}.obj or {model}.txt")
