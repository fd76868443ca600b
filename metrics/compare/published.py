"""The published numbers of the field (metrics/data/published.yaml): loading, validation, filters.

Each entry is one method (one variant of it) on one dataset, AP in percent, with what the number
means: test-time input (`rgb` / `rgbd`), training data (as the source words it, and as
`training_sets`: CAMERA, CAMERA+REAL or unknown), the 3D IoU variant and pose mode of its
evaluation where known, whether it is score-ranked AP or a plain fraction, its source and how
that source was checked (`verified`: `primary` = the authors' own paper / README / page was
opened and the numbers match; `compilation` = they match another party's compilation that was
opened, the original was not; `unverified` = no source opened here).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from nocs import categories
from nocs.config import load_yaml_file
from nocs.errors import ConfigError, DataError
from nocs.metric_names import HEADLINES
from nocs.type_aliases import StrPath

PUBLISHED_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "published.yaml")
DATASETS = ("CAMERA25", "REAL275")
MODALITIES = ("rgb", "rgbd")
MODALITY_TEXT = {"rgb": "RGB", "rgbd": "RGB-D"}
IOU_VARIANTS = ("reference", "per-axis", "unknown")
POSE_MODES = ("pose-only", "with-detection", "unknown")
METRIC_KINDS = ("ap", "fraction")
VERIFIED = ("primary", "compilation", "unverified")
TRAINING_SETS = ("CAMERA", "CAMERA+REAL", "unknown")
REQUIRED = ("method", "dataset", "modality", "training_data", "training_sets", "iou_variant", "pose_mode",
            "metric_kind", "source", "verified", "verification", "mean")
OPTIONAL = ("variant", "classes", "note")


@dataclass(frozen=True)
class Published:
    """One method (variant) on one dataset: AP in percent, mean and class-wise, and its meaning."""
    method: str
    variant: str
    dataset: str
    modality: str
    training_data: str
    iou_variant: str
    pose_mode: str
    metric_kind: str
    source: str
    verified: str
    verification: str
    mean: dict
    classes: dict = field(default_factory=dict)
    note: str = ""
    training_sets: str = "unknown"     # CAMERA | CAMERA+REAL | unknown (TRAINING_SETS)

    @property
    def label(self) -> str:
        """Unique display name, e.g. 'AG-Pose (DINOv2)'."""
        return f"{self.method} ({self.variant})" if self.variant else self.method

    def value(self, metric: str, class_name: str = "mean") -> float | None:
        """AP in percent, or None where the source gives none."""
        table = self.mean if class_name == "mean" else self.classes.get(class_name, {})
        return table.get(metric)


@dataclass(frozen=True)
class PublishedTable:
    """All entries, and the sources that were asked for but could not be recorded."""
    entries: list
    not_recorded: list


def _text(value: Any) -> str:
    return " ".join(str(value).split())


def _choice(e: dict[str, Any], key: Any, allowed: Any, where: Any) -> Any:
    value = str(e[key])
    if value not in allowed:
        raise ValueError(f"{where}: {key} {value!r} is not one of {', '.join(allowed)}")
    return value


def _metrics(table: Any, where: Any) -> Any:
    """{metric: number} -> {metric: float}; unknown metric names and values outside 0..100 fail."""
    if not isinstance(table, dict) or not table:
        raise ValueError(f"{where}: expected a non-empty mapping of metric: value")
    out = {}
    for name, value in table.items():
        if str(name) not in HEADLINES:
            raise ValueError(f"{where}: unknown metric {name!r} (known: {', '.join(HEADLINES)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 100:
            raise ValueError(f"{where}: {name} = {value!r} is not a percentage")
        out[str(name)] = float(value)
    return out


def _entry(e: dict[str, Any], i: Any) -> Any:
    """One YAML mapping -> Published; ValueError naming the entry and the problem."""
    if not isinstance(e, dict):
        raise ValueError(f"entry {i}: expected a mapping")
    where = f"entry {i} ({e.get('method', '?')}, {e.get('dataset', '?')})"
    missing = [k for k in REQUIRED if k not in e]
    if missing:
        raise ValueError(f"{where}: missing {', '.join(missing)}")
    unknown = [k for k in e if k not in REQUIRED + OPTIONAL]
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}")
    classes = {}
    for cls, table in (e.get("classes") or {}).items():
        if cls not in categories.CLASS_NAMES[1:]:
            raise ValueError(f"{where}: unknown class {cls!r}")
        classes[cls] = _metrics(table, f"{where} class {cls}")
    return Published(
        method=_text(e["method"]), variant=_text(e.get("variant", "")),
        dataset=_choice(e, "dataset", DATASETS, where), modality=_choice(e, "modality", MODALITIES, where),
        training_data=_text(e["training_data"]),
        iou_variant=_choice(e, "iou_variant", IOU_VARIANTS, where),
        pose_mode=_choice(e, "pose_mode", POSE_MODES, where),
        metric_kind=_choice(e, "metric_kind", METRIC_KINDS, where),
        source=_text(e["source"]), verified=_choice(e, "verified", VERIFIED, where),
        verification=_text(e["verification"]), mean=_metrics(e["mean"], f"{where} mean"),
        classes=classes, note=_text(e.get("note", "")),
        training_sets=_choice(e, "training_sets", TRAINING_SETS, where))


def load_published(path: StrPath = PUBLISHED_PATH) -> Any:
    """-> PublishedTable. DataError(path, problem) on an unreadable or malformed file."""
    try:
        data = load_yaml_file(path)
    except ConfigError as err:
        raise DataError(path, f"cannot read published numbers ({str(err).removeprefix(f'{path}: ')})") from None
    if not isinstance(data, dict) or not isinstance(data.get("entries"), list):
        raise DataError(path, "expected a mapping with a list 'entries'")
    entries, seen = [], set()
    for i, e in enumerate(data["entries"]):
        try:
            entry = _entry(e, i)
        except (ValueError, TypeError, AttributeError) as err:
            raise DataError(path, str(err)) from None
        if (entry.label, entry.dataset) in seen:
            raise DataError(path, f"entry {i}: {entry.label} on {entry.dataset} appears twice")
        seen.add((entry.label, entry.dataset))
        entries.append(entry)
    not_recorded = data.get("not_recorded") or []
    if not isinstance(not_recorded, list) or not all(
            isinstance(n, dict) and {"source", "reason"} <= set(n) for n in not_recorded):
        raise DataError(path, "'not_recorded' must be a list of mappings with source and reason")
    return PublishedTable(entries, [{k: _text(v) for k, v in n.items()} for n in not_recorded])


def select(table: Any, dataset: str = "all", modality: str | None = None, methods: Any | None = None,
           path: StrPath = PUBLISHED_PATH) -> Any:
    """Entries of one dataset ('all': every one), one modality (None or 'all': both) and the named methods
    (None: all; matched case-insensitively on the method name). DataError for unknown values."""
    if dataset != "all" and dataset not in DATASETS:
        raise DataError("--dataset", f"unknown dataset {dataset!r} (known: {', '.join(DATASETS)}, all)")
    if modality is not None and modality != "all" and modality not in MODALITIES:
        raise DataError("--modality", f"unknown modality {modality!r} (known: {', '.join(MODALITIES)}, all)")
    entries = table.entries
    if methods:
        known = {e.method.lower(): e.method for e in entries}
        wanted = [m.strip().lower() for m in methods if m.strip()]
        missing = [m for m in wanted if m not in known]
        if missing:
            raise DataError(path, f"no published entry for method {missing[0]!r} "
                                  f"(known: {', '.join(sorted(set(known.values()), key=str.lower))})")
        entries = [e for e in entries if e.method.lower() in wanted]
    return [e for e in entries if (dataset == "all" or e.dataset == dataset)
            and (modality in (None, "all") or e.modality == modality)]
