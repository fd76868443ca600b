"""What an evaluation scored, as evaluation.json records it (key `scored`).

From the `infer_config.json` that fpc-infer writes beside its result pickles: the dataset (its
`dataset_record`: absolute path, kind, test set, views; nocs.dataset_kind) and the checkpoint
(its `checkpoint_record`: path, sha256, training data as fpc-train recorded it). Result files
without one (another tool's pickles, a run of `--images`) leave the test set and training data
not recorded (None).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from typing import Any

from nocs.dataset_kind import sources_text
from nocs.errors import DataError
from nocs.type_aliases import StrPath

INFER_CONFIG = "infer_config.json"
MIXED = "mixed"     # the test set or training data of result folders that disagree


def read_infer_config(folder: StrPath) -> dict[str, Any] | None:
    """`<folder>/infer_config.json` as a dict, None where there is none; DataError when unreadable."""
    path = os.path.join(os.fspath(folder), INFER_CONFIG)
    if not os.path.isfile(path):
        return None
    try:
        with open(path, encoding="utf-8") as f:
            config = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataError(path, f"unreadable ({err})") from None
    if not isinstance(config, dict):
        raise DataError(path, "expected a JSON object")
    return config


def _one(values: Sequence[str | None]) -> str | None:
    """The value every folder agrees on; None if any is not recorded; MIXED if they differ."""
    if not values or any(v is None for v in values):
        return None
    return values[0] if len(set(values)) == 1 else MIXED


def checkpoint_training(record: Any) -> str | None:
    """A checkpoint_record -> its training-data families ('CAMERA+REAL', 'own renders'...), None
    where fpc-train did not record them."""
    parts = record.get("training_data") if isinstance(record, dict) else None
    if not isinstance(parts, list) or not parts:
        return None
    return sources_text([str(p.get("kind", "other")) for p in parts if isinstance(p, dict)]) or None


def scored_record(files: Sequence[StrPath]) -> dict[str, Any]:
    """Result files -> {"result_folders", "datasets" [dataset_record], "test_set" (CAMERA25 |
    REAL275 | own renders | other | mixed | None), "checkpoints" [checkpoint_record],
    "training_data" ('CAMERA', 'CAMERA+REAL', ..., mixed, None)}."""
    folders = list(dict.fromkeys(os.path.dirname(os.path.abspath(os.fspath(f))) for f in files))
    configs = [read_infer_config(f) or {} for f in folders]
    datasets = [c.get("dataset_record") for c in configs]
    checkpoints = [c.get("checkpoint_record") for c in configs]
    return {
        "result_folders": folders,
        "datasets": [d for d in datasets if isinstance(d, dict)],
        "test_set": _one([d.get("test_set") if isinstance(d, dict) else None for d in datasets]),
        "checkpoints": [c for c in checkpoints if isinstance(c, dict)],
        "training_data": _one([checkpoint_training(c) for c in checkpoints]),
    }
