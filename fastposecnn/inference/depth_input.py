"""fpc-infer --depth (RGB-D mode): each input's depth image, read beside its colour image, and the
step that gives its detections translations from it (fastposecnn.postprocess.depth_pose).

Depth files: a --dataset view's `<prefix>_depth.png`; an --images file's by the RGB-D naming
(nocs.dataset_io.paired_depth_path: `<stem>_color.png` + `<stem>_depth.png`, or `color/` +
`depth/` folders). uint16 (or CAMERA's 3-channel form) in units of `unit_mm` millimetres, 0 = hole,
at the colour image's size.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

from nocs.dataset_io import paired_depth_path, read_depth_m
from nocs.errors import DataError
from nocs.input_files import check_regular_file
from fastposecnn.postprocess.depth_pose import DepthSettings, refine_with_depth
from nocs.type_aliases import Array

if TYPE_CHECKING:
    from fastposecnn.inference.inputs import InputItem

MODALITY_RGB, MODALITY_RGBD = "rgb", "rgbd"


def depth_path(item: InputItem) -> str:
    """The depth file of an InputItem; DataError naming its colour image when the naming pairs
    none."""
    if item.prefix is not None:
        return item.prefix + "_depth.png"
    path = paired_depth_path(item.path)
    if path is None:
        raise DataError(item.path, "--depth: no depth image pairs with it by name (<stem>_color.png "
                                   "+ <stem>_depth.png, or color/<stem> + depth/<stem>.png)")
    return path


@dataclass(frozen=True)
class DepthInput:
    """The RGB-D mode of one run: where each input's depth is, how to read and use it."""

    unit_mm: float = 1.0
    settings: DepthSettings = field(default_factory=DepthSettings)

    def check_files(self, items: Iterable[InputItem]) -> None:
        """DataError naming the first depth file that is missing (or not a regular file), before
        any work is done."""
        for item in items:
            check_regular_file(depth_path(item))

    def read(self, item: InputItem, size_wh: tuple[int, int]) -> Array:
        """(H, W) float32 metres of the item's depth; DataError naming the file when it is
        unreadable, of another type or not size_wh = (W, H) (its colour image's size)."""
        path = depth_path(item)
        try:
            return read_depth_m(path, cast("tuple[int, int]", tuple(size_wh)), self.unit_mm)
        except DataError as err:
            if err.path != path:
                raise
            raise DataError(path, f"depth image of {item.path}: {err.problem}") from None

    def refine(self, det: dict[str, Array], depth_m: Array) -> dict[str, Array]:
        """Detections (numpy, input pixels, with processed-size masks) -> with depth translations."""
        return refine_with_depth(det, det["masks"], depth_m, self.settings)

    def run_info(self) -> dict[str, Any]:
        return {"depth_unit_mm": self.unit_mm, **self.settings.as_dict()}
