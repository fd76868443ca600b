"""One reader for every NOCS-layout folder (this project's renders, CAMERA, REAL275).

A sample is the view resized (nocs.resize) and, when training asks for it, randomly
cropped and photometrically augmented, as uint8 RGB; the intrinsics at that size and crop; and
the dense targets of fastposecnn.data.targets. Bad views never raise inside a loader worker:
the sample is {"bad": (path, problem)} and the caller decides (raise, or skip and count).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from nocs import dataset_io
from nocs.cameras import Intrinsics
from nocs.errors import DataError
from nocs.label_io import LABEL_HINT, load_label, load_view_label
from nocs.resize import resize_image, resize_nearest
from fastposecnn.data import augment
from fastposecnn.data.targets import build_targets
from fastposecnn.data.view_cameras import view_cameras
from nocs.type_aliases import Array, StrPath


def crop_view(rgb: Array, mask: Array, intr: Intrinsics, crop_wh: Sequence[int],
              rng: np.random.Generator, *maps: Array) -> tuple[Any, ...]:
    """A random crop of crop_wh = (W, H) pixels -> (rgb, mask, intrinsics with the principal
    point moved by the crop's offset, *maps cropped alike, e.g. the (H, W, 3) NOCS map); the
    whole view when it is not larger than the crop."""
    h, w = mask.shape
    cw, ch = min(crop_wh[0], w), min(crop_wh[1], h)
    x0, y0 = int(rng.integers(0, w - cw + 1)), int(rng.integers(0, h - ch + 1))
    out = Intrinsics(intr.fx, intr.fy, intr.cx - x0, intr.cy - y0, cw, ch)
    return (rgb[y0:y0 + ch, x0:x0 + cw], mask[y0:y0 + ch, x0:x0 + cw], out,
            *(m[y0:y0 + ch, x0:x0 + cw] for m in maps))


class NocsViews(torch.utils.data.Dataset):
    """Views of a NOCS-layout folder as training samples.

    root: folder searched recursively for `*_color.png`; size: (W, H) to resize to (None = as
    stored); intrinsics: 'camera' | 'real' | 'fx,fy,cx,cy' of the stored images (named ones are
    scaled to the stored size; None: each view's from the manifest of the nearest render folder
    at or above it, so linked renders of several cameras are one pool; else camera; `cameras`
    lists them: fastposecnn.data.view_cameras); augment: photometric
    parameters (fastposecnn.config.AUGMENT) or None; crop: (W, H) random crop after resizing, or
    None; zoom: (lo, hi), lo >= 1, or None: the view is enlarged by a factor drawn log-uniformly
    in [lo, hi] (from the stored image, in one resize) and a random window of the training size
    (the crop's, else `size`) is cut, the intrinsics following: the pictures a camera of a
    longer focal length takes, for depth that does not learn one camera; seed: the run seed (crop and augmentation of view i in epoch e draw from
    Generator([seed, e, i]), so any worker count gives the same samples); skip_bad: views with a
    missing file are left out at construction and listed in `self.skipped` (else DataError);
    max_views: keep the first n views only; nocs: each view's NOCS map `<prefix>_coord.png` is
    read too (the "nocs" target of a model with a NOCS head; a view without one is a bad view).
    """

    def __init__(self, root: StrPath, size: tuple[int, int] | None = None, intrinsics: str | None = None,
                 augment: dict[str, Any] | None = None, seed: int = 0, skip_bad: bool = False,
                 crop: tuple[int, int] | None = None, max_views: int | None = None,
                 zoom: tuple[float, float] | None = None, nocs: bool = False) -> None:
        self.root = os.fspath(root)
        self.nocs = bool(nocs)
        self.zoom = tuple(float(z) for z in zoom) if zoom else None
        self.size = tuple(size) if size else None
        self.crop = tuple(crop) if crop else None
        self.intrinsics_text = intrinsics
        self.augment = augment
        self.seed = int(seed)
        self.epoch = 0
        self.skipped = []
        self.prefixes = []
        for prefix in dataset_io.find_views(self.root):
            problem = self._missing_file(prefix)
            if problem is None:
                self.prefixes.append(prefix)
            elif skip_bad:
                self.skipped.append(problem)
            else:
                raise DataError(*problem)
        if max_views:
            self.prefixes = self.prefixes[: int(max_views)]
        if not self.prefixes:
            raise DataError(self.root, "no usable views (*_color.png with _mask.png and _label.pkl)"
                            + (f"; {len(self.skipped)} skipped, first: {self.skipped[0][0]}: "
                               f"{self.skipped[0][1]}" if self.skipped else ""))
        size = self._stored_size()
        self.intrinsics = dataset_io.dataset_intrinsics(self.root, intrinsics, size)
        self.cameras, self._camera_of = view_cameras(self.root, self.prefixes, size, intrinsics)
        self.table = dataset_io.dataset_table(self.root, self.prefixes)   # each view's render's, one for all

    def has_instances(self) -> bool:
        """True when a readable label of the views holds an object instance (read until the first
        one; views without objects are negatives, but a set of nothing else teaches no pose)."""
        for prefix in self.prefixes:
            try:
                if load_label(prefix + "_label.pkl", self.table)["class_ids"]:
                    return True
            except DataError:       # reported (or skipped) where the view is read
                continue
        return False

    def _stored_size(self) -> tuple[int, int]:
        """(W, H) of the first readable colour image (unreadable ones are reported per view)."""
        for prefix in self.prefixes:
            size = dataset_io.image_size(prefix + "_color.png")
            if size is not None:
                return size
        raise DataError(self.root, "no readable *_color.png")

    def _missing_file(self, prefix: str) -> tuple[str, str] | None:
        for kind in ("_mask.png", "_label.pkl") + (("_coord.png",) if self.nocs else ()):
            if not os.path.isfile(prefix + kind):
                hint = {"_label.pkl": "; " + LABEL_HINT,
                        "_coord.png": ": the NOCS head (model.nocs_head) trains on each view's NOCS map"}
                return prefix + kind, "file not found" + hint.get(kind, "")
        return None

    def view_intrinsics(self, prefix: str) -> Intrinsics:
        """The stored Intrinsics of view `prefix`: the given `intrinsics` for all views, else those
        of the nearest render folder above it (fastposecnn.data.view_cameras, resolved once at
        construction)."""
        return self._camera_of[prefix].used

    def set_epoch(self, epoch: int) -> None:
        """Select the crop and augmentation draws of `epoch`."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.prefixes)

    def read(self, index: int, scale: float = 1.0) -> tuple[Array, Array, dict[str, Any], Intrinsics]:
        """-> (rgb (H, W, 3) uint8, mask (H, W) uint8, label, Intrinsics), resized (to `size`
        times `scale`), no crop or augmentation (the NOCS map: read_coord)."""
        prefix = self.prefixes[index]
        rgb = dataset_io.read_color(prefix + "_color.png")
        mask = dataset_io.read_mask(prefix + "_mask.png", (rgb.shape[1], rgb.shape[0]))
        label = load_view_label(prefix, mask, self.table)
        intr = self.view_intrinsics(prefix)
        if (rgb.shape[1], rgb.shape[0]) != (intr.width, intr.height):
            raise DataError(prefix + "_color.png", f"image is {rgb.shape[1]}x{rgb.shape[0]}, the dataset's "
                                                   f"intrinsics are for {intr.width}x{intr.height}")
        size = self.size or (intr.width, intr.height)
        if scale != 1.0:
            size = (int(round(size[0] * scale)), int(round(size[1] * scale)))
        rgb, mask, intr = resize_image(rgb, size), resize_nearest(mask, size), intr.at_size(*size)
        return rgb, mask, label, intr

    def read_coord(self, index: int, size_wh: tuple[int, int]) -> Array:
        """(H, W, 3) float32 NOCS map of view `index` at size_wh (nearest, as the mask)."""
        prefix = self.prefixes[index]
        stored = self.view_intrinsics(prefix)
        coord = dataset_io.read_coord(prefix + "_coord.png", (stored.width, stored.height))
        return resize_nearest(coord, size_wh)

    def zoom_scale(self, rng: np.random.Generator) -> float:
        """The enlargement of one sample (1.0 without zoom; draws from rng only with zoom)."""
        if self.zoom is None:
            return 1.0
        lo, hi = np.log(self.zoom[0]), np.log(self.zoom[1])
        return float(np.exp(rng.uniform(lo, hi)))

    def __getitem__(self, index: int) -> dict[str, Any]:
        prefix = self.prefixes[index]
        rng = np.random.default_rng([self.seed, self.epoch, index])
        scale = self.zoom_scale(rng)
        try:
            rgb, mask, label, intr = self.read(index, scale)
            maps = (self.read_coord(index, (mask.shape[1], mask.shape[0])),) if self.nocs else ()
        except DataError as err:
            return {"bad": (err.path, err.problem), "path": prefix}
        window = self.crop or (self.size if scale != 1.0 else None)
        if window is not None:
            rgb, mask, intr, *maps = crop_view(rgb, mask, intr, window, rng, *maps)
        if self.augment is not None:
            rgb = augment.photometric(rgb, rng, self.augment)
        targets = build_targets(mask, label, intr.K, *maps)
        sample = {k: torch.from_numpy(v) for k, v in targets.items() if k != "instances"}
        sample["instances"] = {k: torch.from_numpy(np.asarray(v)) for k, v in targets["instances"].items()}
        sample["image"] = torch.from_numpy(np.ascontiguousarray(rgb))
        sample["K"] = torch.from_numpy(intr.K.astype(np.float32))
        sample["view"] = prefix
        return sample
