"""The one resize rule of the project (training, inference and RGB-D backgrounds alike).

Colour images: INTER_AREA when shrinking (the width decides), INTER_LINEAR when enlarging;
per-pixel ids and measurements (masks, depth): nearest neighbour (cv2.INTER_NEAREST, the source
pixel floor(u / s); with `centred=True` cv2.INTER_NEAREST_EXACT, the source pixel whose centre is
nearest, as Intrinsics.at_size has the pixel centres: RGB-D depth frames). An image already at the size
is returned as it is (no copy). The intrinsics that go with a resized image:
nocs.cameras.Intrinsics.at_size.
"""

from __future__ import annotations

from collections.abc import Sequence
import cv2
from nocs.type_aliases import Array


def resize_image(rgb: Array, size_wh: Sequence[int] | None) -> Array:
    """(H, W, C) uint8 -> (H', W', C) at size_wh = (W', H') (the same array when already there
    or size_wh is None)."""
    h, w = rgb.shape[:2]
    if size_wh is None or tuple(size_wh) == (w, h):
        return rgb
    interp = cv2.INTER_AREA if size_wh[0] < w else cv2.INTER_LINEAR
    return cv2.resize(rgb, tuple(int(v) for v in size_wh), interpolation=interp)


def resize_nearest(values: Array, size_wh: Sequence[int] | None, centred: bool = False) -> Array:
    """(H, W) array (instance ids, depth) -> (H', W') by nearest neighbour (the same array when
    already there or size_wh is None); centred: pixel centres aligned (INTER_NEAREST_EXACT)
    instead of INTER_NEAREST (half an output pixel up-left; what training masks get)."""
    h, w = values.shape[:2]
    if size_wh is None or tuple(size_wh) == (w, h):
        return values
    interp = cv2.INTER_NEAREST_EXACT if centred else cv2.INTER_NEAREST
    return cv2.resize(values, tuple(int(v) for v in size_wh), interpolation=interp)
