"""What fpc-infer processes: image files and folders, or every view of a NOCS-layout dataset."""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass

from nocs.dataset_io import find_views
from nocs.errors import DataError
from nocs.type_aliases import StrPath

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp")
_NOT_COLOR = ("_mask.png", "_coord.png", "_depth.png")


@dataclass(frozen=True)
class InputItem:
    """One image to process: its path, its view prefix (dataset input) or None, its id and the
    stem of its output files."""

    path: str
    prefix: str | None
    image_id: str
    name: str


def collect_inputs(images: Iterable[StrPath] | None = None, dataset: StrPath | None = None) -> list[InputItem]:
    """--images paths (files or folders, a folder's images sorted, `_color.png` files only when it
    holds any) or a --dataset root (every view's `_color.png`) -> list[InputItem]."""
    items = []
    if dataset is not None:
        root = os.fspath(dataset)
        for prefix in find_views(root):
            rel = os.path.relpath(prefix, root)
            items.append(InputItem(prefix + "_color.png", prefix, rel, "results_" + rel.replace(os.sep, "_")))
        if not items:
            raise DataError(root, "no *_color.png views found")
        return items
    for p in images or ():
        p = os.fspath(p)
        if os.path.isdir(p):
            names = sorted(f for f in os.listdir(p) if f.lower().endswith(IMAGE_EXTENSIONS)
                           and not f.endswith(_NOT_COLOR))
            if any(f.endswith("_color.png") for f in names):
                names = [f for f in names if f.endswith("_color.png")]
            if not names:
                raise DataError(p, "folder holds no images")
            files = [os.path.join(p, f) for f in names]
        elif os.path.isfile(p):
            files = [p]
        else:
            raise DataError(p, "no such file or folder")
        for f in files:
            stem = os.path.splitext(os.path.basename(f))[0]
            stem = stem[: -len("_color")] if stem.endswith("_color") else stem
            items.append(InputItem(f, None, stem, "results_" + stem))
    if not items:
        raise DataError("--images", "no input images given")
    names = [it.name for it in items]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise DataError(dup, "two inputs would write the same output name; pass them in separate runs")
    return items
