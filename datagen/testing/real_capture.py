"""A real RGB-D capture that ships inside an installed package, as a frame folder of the RGB-D mode.

Middlebury 2014 "Motorcycle" (Scharstein et al., GCPR 2014) as scikit-image's wheel ships it
(`skimage.data.stereo_motorcycle()`, read from the installed package, never downloaded): the
left view of a rectified stereo pair downsampled 4x to 741 x 500, its ground-truth disparity
(inf where unknown, 7 % of the pixels) and the calibration valid at that size. Depth is
f B / (disparity + doffs): 2.11-5.02 m, a motorcycle on its side stand on a garage floor, a
bench, shelves and walls behind; the camera about 1.08 m above the floor, pitched 15 deg down.
The floor in front of and around the motorcycle is the support plane.
"""

from __future__ import annotations

import os

import numpy as np

from nocs.atomic import atomic_write_bytes
from nocs.cameras import Intrinsics
from nocs.dataset_io import INTRINSICS_FILE_NAME, encode_color, encode_depth
from nocs.type_aliases import Array, StrPath

FOCAL_PX = 994.978          # at 741 x 500 (the benchmark's 3979.911 px / 4)
PRINCIPAL_POINT_PX = (311.193, 254.877)
DOFFS_PX = 31.086           # x-difference of the two principal points (124.343 px / 4)
BASELINE_MM = 193.001
CAPTURE_NAME = "motorcycle"

# Bare floor, picked by eye on the photo at 741 x 500 (row0, row1, col0, col1; the wheels, the
# stand and the bench's legs left out with a margin): in front of everything, left of the rear
# wheel, right of the front wheel, between the stand and the front wheel.
FLOOR_BOXES_PX = ((455, 500, 0, 741), (320, 455, 0, 110), (300, 440, 690, 741), (395, 455, 360, 500))


def motorcycle_intrinsics() -> Intrinsics:
    """Intrinsics of the capture at its own size (741 x 500)."""
    return Intrinsics(FOCAL_PX, FOCAL_PX, *PRINCIPAL_POINT_PX, 741, 500)


def motorcycle_rgbd() -> tuple[Array, Array, Intrinsics]:
    """(rgb (500, 741, 3) uint8, depth_m (500, 741) float64 with 0 where the disparity is unknown,
    Intrinsics) of the capture, from the package's files."""
    import skimage.data  # only here: the rest of datagen does not need scikit-image
    rgb, _, disparity_px = skimage.data.stereo_motorcycle()
    known = np.isfinite(disparity_px) & (disparity_px > 0)
    depth_m = np.zeros(disparity_px.shape, np.float64)
    depth_m[known] = FOCAL_PX * BASELINE_MM / (disparity_px[known].astype(np.float64) + DOFFS_PX) / 1000.0
    return rgb, depth_m, motorcycle_intrinsics()


def floor_mask() -> Array:
    """(500, 741) bool: FLOOR_BOXES_PX."""
    mask = np.zeros((500, 741), bool)
    for row0, row1, col0, col1 in FLOOR_BOXES_PX:
        mask[row0:row1, col0:col1] = True
    return mask


def write_motorcycle_frames(out: StrPath) -> str:
    """Write the capture as an RGB-D frame folder under `out`: `motorcycle/0000_color.png`,
    `motorcycle/0000_depth.png` (uint16 mm, 0 = unknown) and `intrinsics.txt` (fx fy cx cy).
    Returns the colour file's path."""
    rgb, depth_m, k = motorcycle_rgbd()
    prefix = os.path.join(os.fspath(out), CAPTURE_NAME, "0000")
    atomic_write_bytes(prefix + "_color.png", encode_color(rgb))
    atomic_write_bytes(prefix + "_depth.png", encode_depth(np.rint(depth_m * 1000.0).astype(np.uint16)))
    atomic_write_bytes(os.path.join(os.fspath(out), INTRINSICS_FILE_NAME),
                       f"{k.fx} {k.fy} {k.cx} {k.cy}\n".encode())
    return prefix + "_color.png"
