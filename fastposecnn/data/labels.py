"""Per-view labels for training and inference: the validated `_label.pkl`, with NOCS extents
(`sizes`) estimated from the view's NOCS map where the label has none."""

import os

import numpy as np

from nocs import categories, dataset_io, label_io
from nocs.errors import DataError

LABEL_HINT = ("per-view label pickles are needed: <view>_label.pkl beside <view>_color.png and "
              "<view>_mask.png, with class_ids, instance_ids, bboxes, scales, rotations, "
              "translations, model_list (and sizes, or a <view>_coord.png to estimate them); "
              "real CAMERA/REAL275 releases ship only _meta.txt, so make the labels first")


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


def load_view_label(prefix, mask, table=categories.NOCS):
    """The validated label of a view of a dataset with category table `table`, with `sizes`;
    DataError naming the file if it cannot be."""
    path = prefix + "_label.pkl"
    if not os.path.isfile(path):
        raise DataError(path, "file not found; " + LABEL_HINT)
    label = label_io.load_label(path, table)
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
