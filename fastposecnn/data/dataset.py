"""One reader for every NOCS-layout folder (this project's renders, CAMERA, REAL275).

A sample is the (resized) image, ImageNet-normalised, the intrinsics scaled to the new size and
the dense targets of fastposecnn.data.targets. Bad views never raise inside a loader worker:
the sample is {"bad": (path, problem)} and the caller decides (raise, or skip and count).
"""

import os

import cv2
import numpy as np
import torch

from nocs import dataset_io, label_io
from nocs.cameras import parse_intrinsics
from nocs.errors import DataError
from fastposecnn.data import augment
from fastposecnn.data.targets import build_targets
from fastposecnn.model.input import IMAGENET_MEAN, IMAGENET_STD

LABEL_HINT = ("per-view label pickles are needed: <view>_label.pkl beside <view>_color.png and "
              "<view>_mask.png, with class_ids, instance_ids, bboxes, scales, rotations, "
              "translations, model_list (and sizes, or a <view>_coord.png to estimate them); "
              "real CAMERA/REAL275 releases ship only _meta.txt, so make the labels first")


def normalize_image(rgb):
    """(H, W, 3) uint8 RGB -> (3, H, W) float32 tensor, ImageNet mean/std normalised."""
    mean, std = np.array(IMAGENET_MEAN, np.float32), np.array(IMAGENET_STD, np.float32)
    x = (rgb.astype(np.float32) / 255.0 - mean) / std
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))


def sizes_from_coord(coord, mask, instance_ids):
    """Estimate NOCS extents (N, 3) from a NOCS map (H, W, 3) in [0, 1] and a mask (H, W).

    Twice the largest |coordinate - 0.5| over each instance's pixels, per axis, rescaled to unit
    diagonal (a lower bound of the true box when parts are hidden, exact when all faces show).
    """
    out = []
    for inst in instance_ids:
        pts = coord[mask == inst]
        pts = pts[np.any(pts > 0, axis=1)]
        if len(pts) == 0:
            out.append(np.full(3, 1 / np.sqrt(3)))
            continue
        ext = 2 * np.abs(pts - 0.5).max(axis=0) + 1e-6
        out.append(ext / np.linalg.norm(ext))
    return np.array(out, dtype=np.float64).reshape(-1, 3)


def load_view_label(prefix, mask):
    """The validated label of a view, with `sizes`; DataError naming the file if it cannot be."""
    path = prefix + "_label.pkl"
    if not os.path.isfile(path):
        raise DataError(path, "file not found; " + LABEL_HINT)
    label = label_io.load_label(path)
    if "sizes" not in label:
        coord_path = prefix + "_coord.png"
        if not os.path.isfile(coord_path):
            raise DataError(path, f"no 'sizes' and no {os.path.basename(coord_path)} to estimate them")
        label["sizes"] = sizes_from_coord(dataset_io.read_coord(coord_path, (mask.shape[1], mask.shape[0])),
                                          mask, label["instance_ids"])
    visible = [i for i, inst in enumerate(label["instance_ids"]) if np.any(mask == inst)]
    if np.any(np.asarray(label["translations"])[visible, 2] <= 0):
        raise DataError(path, "an instance visible in the mask has t_z <= 0")
    return label


def resize_view(rgb, mask, size):
    """Resize an image (area/linear) and its mask (nearest) to size = (W, H)."""
    h, w = mask.shape
    if size is None or tuple(size) == (w, h):
        return rgb, mask
    interp = cv2.INTER_AREA if size[0] < w else cv2.INTER_LINEAR
    return (cv2.resize(rgb, tuple(size), interpolation=interp),
            cv2.resize(mask, tuple(size), interpolation=cv2.INTER_NEAREST))


class NocsViews(torch.utils.data.Dataset):
    """Views of a NOCS-layout folder as training samples.

    root: folder searched recursively for `*_color.png`; size: (W, H) to resize to (None = as
    stored); intrinsics: 'camera' | 'real' | 'fx,fy,cx,cy' of the stored images (named ones are
    scaled to the stored size); augment: photometric parameters (dict, see data.augment.DEFAULTS)
    or None; seed: the run seed (augmentation of view i in epoch e draws from
    Generator([seed, e, i]), so any worker count gives the same samples); skip_bad: views with a
    missing file are left out at construction and listed in `self.skipped` (else DataError).
    """

    def __init__(self, root, size=None, intrinsics="camera", augment=None, seed=0, skip_bad=False):
        self.root = os.fspath(root)
        self.size = tuple(size) if size else None
        self.intrinsics = intrinsics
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
        if not self.prefixes:
            raise DataError(self.root, "no usable views (*_color.png with _mask.png and _label.pkl)"
                            + (f"; {len(self.skipped)} skipped, first: {self.skipped[0][0]}: "
                               f"{self.skipped[0][1]}" if self.skipped else ""))

    @staticmethod
    def _missing_file(prefix):
        for kind in ("_mask.png", "_label.pkl"):
            if not os.path.isfile(prefix + kind):
                hint = "; " + LABEL_HINT if kind == "_label.pkl" else ""
                return prefix + kind, "file not found" + hint
        return None

    def set_epoch(self, epoch):
        """Select the augmentation draws of `epoch`."""
        self.epoch = int(epoch)

    def __len__(self):
        return len(self.prefixes)

    def read(self, index):
        """-> (rgb (H, W, 3) uint8, mask (H, W) uint8, label, Intrinsics), resized, no augmentation."""
        prefix = self.prefixes[index]
        rgb = dataset_io.read_color(prefix + "_color.png")
        mask = dataset_io.read_mask(prefix + "_mask.png", (rgb.shape[1], rgb.shape[0]))
        label = load_view_label(prefix, mask)
        intr = parse_intrinsics(self.intrinsics, rgb.shape[1], rgb.shape[0])
        rgb, mask = resize_view(rgb, mask, self.size)
        if self.size:
            intr = intr.resized(*self.size)
        return rgb, mask, label, intr

    def __getitem__(self, index):
        prefix = self.prefixes[index]
        try:
            rgb, mask, label, intr = self.read(index)
        except DataError as err:
            return {"bad": (err.path, err.problem), "path": prefix}
        if self.augment is not None:
            rng = np.random.default_rng([self.seed, self.epoch, index])
            rgb = augment.photometric(rgb, rng, self.augment)
        targets = build_targets(mask, label, intr.K)
        sample = {k: torch.from_numpy(v) for k, v in targets.items() if k != "instances"}
        sample["instances"] = {k: torch.from_numpy(np.asarray(v)) for k, v in targets["instances"].items()}
        sample["image"] = normalize_image(rgb)
        sample["K"] = torch.from_numpy(intr.K.astype(np.float32))
        sample["path"] = prefix
        return sample
