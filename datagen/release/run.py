"""`datagen labels` as a library call: the views of a release, shards, workers, resume, the record.

Every `<view>_color.png` below the folder is a view (CAMERA's `<scene>/<view>`, REAL's
`scene_<n>/<view>`). Its intrinsics: `--intrinsics`, else a manifest.json / intrinsics.txt at or
above its folder, else REAL's for a `scene_<n>` folder and CAMERA's otherwise (nocs.dataset_io),
at the view's image size. Labels carry `labelled_by` = LABELLED_BY: a rerun skips views this
command labelled (resume), and keeps a label it did not write unless force. Each label is written
atomically (nocs.atomic), so a killed run leaves whole labels only. The run record
`datagen_labels.json` (`datagen_labels.<i>of<n>.json` for a shard) holds the settings, the counts
and the lines of what was left out.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import time
from dataclasses import dataclass
from functools import lru_cache
from collections.abc import Callable, Iterator
from typing import Any

from tqdm import tqdm

import nocs
from datagen.release.gt_results import index_results, read_gt, result_of_view
from datagen.release.view_label import LABELLED_BY, label_view
from datagen.shards import shard_indices
from nocs import categories
from nocs.atomic import atomic_write_bytes
from nocs.dataset_io import camera_folder, dataset_intrinsics, dataset_table, find_views, image_size
from nocs.errors import DataError
from nocs.label_io import save_label
from nocs.safe_pickle import read_pickle
from nocs.cameras import Intrinsics

RECORD_NAME = "datagen_labels"


@dataclass(frozen=True)
class Settings:
    """What every worker needs: the release folder, obj_models, --intrinsics text, the
    ground-truth index (or None), force, the category table."""

    root: str
    models: str
    intrinsics: str | None
    gt_index: dict[tuple[str, str], list[str]] | None
    force: bool
    table: categories.CategoryTable


def record_path(root: str, shard: int, n_shards: int) -> str:
    name = RECORD_NAME if n_shards == 1 else f"{RECORD_NAME}.{shard + 1}of{n_shards}"
    return os.path.join(root, name + ".json")


@lru_cache(maxsize=256)
def _intrinsics(root: str, scene_dir: str, text: str | None, size: tuple[int, int]) -> Intrinsics:
    return dataset_intrinsics(camera_folder(os.path.join(scene_dir, "view"), root), text, size)


def existing_label(prefix: str) -> str | None:
    """'ours' when `<prefix>_label.pkl` is one this command wrote, 'other' when another label is
    there (or an unreadable file), None when there is none."""
    path = prefix + "_label.pkl"
    if not os.path.lexists(path):
        return None
    try:
        label = read_pickle(path)
    except DataError:
        return "other"
    return "ours" if isinstance(label, dict) and label.get("labelled_by") == LABELLED_BY else "other"


def process_view(settings: Settings, prefix: str) -> dict[str, Any]:
    """Label one view unless its label is already there -> {'status': 'labelled' | 'done' | 'kept'
    | 'failed', 'lines': [...], 'notes': [...], 'instances', 'from_gt', 'aligned', 'left_out'}."""
    out: dict[str, Any] = {"status": "labelled", "lines": [], "notes": [], "instances": 0, "from_gt": 0,
                           "aligned": 0, "left_out": 0}
    found = existing_label(prefix)
    if found == "ours" and not settings.force:
        return out | {"status": "done"}
    if found == "other" and not settings.force:
        return out | {"status": "kept"}
    try:
        size = image_size(prefix + "_color.png", strict=True)
        K = _intrinsics(settings.root, os.path.dirname(prefix), settings.intrinsics, size).K
        gt = None
        if settings.gt_index is not None:
            path = result_of_view(settings.gt_index, prefix)
            if path is None:
                out["notes"].append(f"{prefix}: no result pickle in --gt-results, aligned instead")
            else:
                gt = read_gt(path)
        result = label_view(prefix, settings.models, K, gt, settings.table)
        assert result.label is not None   # label_view labels the view or raises DataError
        save_label(prefix + "_label.pkl", result.label)
    except DataError as err:
        return out | {"status": "failed", "lines": [f"{prefix}: not labelled: {err}"]}
    return out | {"lines": result.left_out, "notes": out["notes"] + result.notes,
                  "instances": len(result.label["class_ids"]), "from_gt": result.from_gt,
                  "aligned": result.aligned, "left_out": len(result.left_out)}


_SETTINGS: Settings | None = None


def _init_worker(settings: Settings) -> None:
    global _SETTINGS
    _SETTINGS = settings


def _process(prefix: str) -> dict[str, Any]:
    assert _SETTINGS is not None
    return process_view(_SETTINGS, prefix)


def _results(settings: Settings, prefixes: list[str], workers: int) -> Iterator[dict[str, Any]]:
    """process_view of every prefix, in order, in this process or a spawn pool whose workers
    ignore SIGINT (Ctrl-C reaches the main process, which stops them)."""
    if workers <= 1 or len(prefixes) <= 1:
        for prefix in prefixes:
            yield process_view(settings, prefix)
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        pool = mp.get_context("spawn").Pool(min(workers, len(prefixes)), _init_worker, (settings,))
    finally:
        signal.signal(signal.SIGINT, old)
    try:
        yield from pool.imap(_process, prefixes, chunksize=4)
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def label_release(root: str, models: str, gt_results: str | None = None, intrinsics: str | None = None,
                  workers: int = 1, shard: int = 0, n_shards: int = 1, force: bool = False,
                  progress: bool = True, log: Callable[[str], object] = print) -> dict[str, Any]:
    """Write `_label.pkl` beside every view under `root` (those of shard `shard` of `n_shards`, a
    contiguous block of the sorted views) -> the run record (also written to record_path).
    log: called with each line (instance left out, view not labelled, ground truth missing)."""
    for folder, what in ((root, "release folder"), (models, "--models folder")) + \
            (((gt_results, "--gt-results folder"),) if gt_results else ()):
        if not os.path.isdir(folder):
            raise DataError(folder, f"not a folder (the {what})")
    views = find_views(root)
    if not views:
        raise DataError(root, "no views (<view>_color.png) below it")
    mine = [views[i] for i in shard_indices(len(views), shard, n_shards)]
    gt_index = index_results(gt_results) if gt_results else None
    settings = Settings(os.path.abspath(root), os.path.abspath(models), intrinsics, gt_index, force,
                        dataset_table(root))
    counts = {k: 0 for k in ("labelled", "done", "kept", "failed", "instances", "from_gt", "aligned",
                             "left_out")}
    lines: list[str] = []
    started = time.monotonic()
    bar = tqdm(total=len(mine), unit="view", desc=f"labels {root}", disable=not progress, smoothing=0.1)
    with bar:
        for prefix, result in zip(mine, _results(settings, [os.path.abspath(p) for p in mine], workers)):
            counts[result["status"]] += 1
            for key in ("instances", "from_gt", "aligned", "left_out"):
                counts[key] += result[key]
            for line in result["lines"] + result["notes"]:
                lines.append(line)
                if progress:
                    bar.write(f"datagen: {line}")   # above the bar
                else:
                    log(f"datagen: {line}")
            bar.update(1)
    elapsed = time.monotonic() - started
    record = {"command": "datagen labels", "version": nocs.__version__, "root": os.path.abspath(root),
              "models": os.path.abspath(models), "gt_results": gt_results and os.path.abspath(gt_results),
              "intrinsics": intrinsics, "shard": f"{shard + 1}/{n_shards}", "views": len(mine),
              "force": force, "counts": counts, "seconds": round(elapsed, 3),
              "views_per_second": round(counts["labelled"] / elapsed, 3) if elapsed > 0 else None,
              "lines": lines}
    atomic_write_bytes(record_path(root, shard, n_shards), (json.dumps(record, indent=1) + "\n").encode())
    return record
