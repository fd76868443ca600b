"""`datagen preview`: a contact sheet of views with mask, NOCS map, depth and labelled 3D boxes."""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
import numpy as np  # noqa: E402

from datagen.limits import MAX_PREVIEW_VIEWS  # noqa: E402
from datagen.tools.verify import check_output_not_an_input  # noqa: E402
from nocs import categories  # noqa: E402
from nocs.atomic import atomic_path  # noqa: E402
from nocs.dataset_io import (BACKGROUND_MASK_VALUE, camera_folder, dataset_intrinsics,  # noqa: E402
                             dataset_table, find_views, image_size, read_color, read_coord, read_depth,
                             read_mask)
from nocs.draw import draw_pose  # noqa: E402
from nocs.errors import DataError  # noqa: E402
from nocs.label_io import load_label  # noqa: E402
from nocs.pose import make_RT  # noqa: E402
from nocs.type_aliases import Array, StrPath  # noqa: E402

def annotated_color(prefix: str, K: Array,
                    table: categories.CategoryTable = categories.NOCS) -> tuple[Array, dict[str, Any]]:
    """(H, W, 3) uint8: the view's colour image with each labelled instance's 3D box and axes, in
    its class colour (table.color_rgb)."""
    img = read_color(prefix + "_color.png")
    label = load_label(prefix + "_label.pkl", table)
    for i, cid in enumerate(label["class_ids"]):
        extents = label["sizes"][i] if "sizes" in label else np.full(3, 1 / np.sqrt(3))
        RT = make_RT(float(label["scales"][i]), label["rotations"][i], label["translations"][i])
        img = draw_pose(img, K, RT, extents, table.color_rgb(cid))
    return img, label


def class_legend(table: categories.CategoryTable,
                 class_ids: Iterable[int]) -> list[tuple[str, tuple[float, float, float]]]:
    """[(name, (r, g, b) 0..1)] of the distinct classes in `class_ids`, by id: the legend of the
    sheet (each class in the colour its boxes are drawn in, table.color_rgb)."""
    return [(table.by_id(c).name, cast("tuple[float, float, float]", tuple(v / 255 for v in table.color_rgb(c))))
            for c in sorted({int(c) for c in class_ids})]


def write_preview(root: StrPath, out: StrPath | None = None, n_views: int = 6, seed: int = 0) -> StrPath:
    """Write a PNG contact sheet of `n_views` (1..MAX_PREVIEW_VIEWS) random views of `root`
    (`seed` >= 0 picks them); returns its path. An `out` that is one of the folder's files
    (datagen.tools.verify.dataset_files) is refused before anything is read."""
    if not 1 <= int(n_views) <= MAX_PREVIEW_VIEWS or int(seed) < 0:
        raise ValueError(f"n_views {n_views}, seed {seed}: expected 1..{MAX_PREVIEW_VIEWS} views and "
                         "a seed >= 0")
    prefixes = find_views(root)
    if not prefixes:
        raise DataError(root, "no views (*_color.png) found")
    out = out or os.path.join(root, "preview.png")
    check_output_not_an_input(out, root, prefixes)
    rng = np.random.default_rng(seed)
    picked = sorted(rng.choice(len(prefixes), size=min(n_views, len(prefixes)), replace=False))
    table = dataset_table(root, prefixes)
    height_in = 3.1 * len(picked) + 0.4                     # + a strip for the class legend
    fig, axes = plt.subplots(len(picked), 4, figsize=(16, height_in), squeeze=False)
    shown = []
    for row, index in zip(axes, picked):
        prefix = prefixes[index]
        camera = dataset_intrinsics(camera_folder(prefix, root), None, image_size(prefix + "_color.png"))
        img, label = annotated_color(prefix, camera.K, table)   # its render's camera (a pool keeps each)
        shown += list(label["class_ids"])
        mask = read_mask(prefix + "_mask.png").astype(float)
        mask[mask == BACKGROUND_MASK_VALUE] = np.nan
        depth = read_depth(prefix + "_depth.png").astype(float) / 1000.0
        depth[depth == 0] = np.nan
        names = ", ".join(table.by_id(c).name + ("" if h else " (no handle)")
                          for c, h in zip(label["class_ids"], label["handle_visibility"]))
        row[0].imshow(img)
        row[0].set_title(f"{os.path.relpath(prefix, root)}: {names}", fontsize=7, loc="left")
        row[1].imshow(mask, cmap="tab20", interpolation="nearest")
        row[1].set_title("instance mask", fontsize=8)
        row[2].imshow(read_coord(prefix + "_coord.png"))
        row[2].set_title("NOCS map", fontsize=8)
        im = row[3].imshow(depth, cmap="viridis")
        row[3].set_title("depth (m)", fontsize=8)
        fig.colorbar(im, ax=row[3], fraction=0.035)
        for ax in row:
            ax.set_xticks([])
            ax.set_yticks([])
    legend = class_legend(table, shown)
    if legend:
        fig.legend([Patch(facecolor=rgb, edgecolor=rgb) for _, rgb in legend], [n for n, _ in legend],
                   loc="upper center", ncol=len(legend), frameon=False, fontsize=9,
                   handlelength=1.5, handleheight=1.5, title="classes (box colours)", title_fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.5 / height_in))
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
    return out
