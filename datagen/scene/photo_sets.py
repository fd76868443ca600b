"""The public-domain photos that installed packages ship, and their one fixed split: TRAINING_PHOTOS
(backgrounds and textures a training pool may use: `backgrounds.photos: training`) and
HELDOUT_PHOTOS (only benchmarks see them; no training pool may).

Read from the installed wheels (scikit-image's `skimage.data`, matplotlib's sample data), never
downloaded. Left out: skimage's `camera` and `coffee` (they show a camera and a mug, two of the
NOCS categories), its microscopy, astronomy-chart, scan and logo images whose files state no
licence or are not photos. The held-out half holds `stereo_motorcycle`, the left view of the one
real capture (datagen.testing.real_capture), which no training may see.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from typing import cast

import numpy as np

from nocs.type_aliases import Array, ArrayLike, StrPath

# name -> (package, where, licence as the package's documentation states it)
PHOTOS = {
    "astronaut": ("scikit-image", "skimage.data.astronaut", "public domain (NASA)"),
    "brick": ("scikit-image", "skimage.data.brick", "CC0 (CC0Textures)"),
    "chelsea": ("scikit-image", "skimage.data.chelsea", "CC0 (Stefan van der Walt)"),
    "clock": ("scikit-image", "skimage.data.clock", "public domain (Stefan van der Walt)"),
    "coins": ("scikit-image", "skimage.data.coins", "no known copyright restrictions (Brooklyn Museum)"),
    "grass": ("scikit-image", "skimage.data.grass", "CC0 (DeviantArt, linolafett)"),
    "gravel": ("scikit-image", "skimage.data.gravel", "CC0 (CC0Textures)"),
    "horse": ("scikit-image", "skimage.data.horse", "CC0 (openclipart, Andreas Preuss)"),
    "hubble_deep_field": ("scikit-image", "skimage.data.hubble_deep_field", "public domain (NASA)"),
    "retina": ("scikit-image", "skimage.data.retina", "CC0 (Wikimedia Commons, Häggström)"),
    "rocket": ("scikit-image", "skimage.data.rocket", "public domain (SpaceX)"),
    "text": ("scikit-image", "skimage.data.text", "public domain (Wikipedia)"),
    "stereo_motorcycle": ("scikit-image", "skimage.data.stereo_motorcycle (left view)",
                          "Middlebury 2014 stereo data (Scharstein et al.), as scikit-image ships it"),
    "grace_hopper": ("matplotlib", "matplotlib sample_data grace_hopper.jpg", "public domain (US Navy)"),
}

HELDOUT_PHOTOS = ("astronaut", "coins", "gravel", "horse", "rocket", "stereo_motorcycle")
TRAINING_PHOTOS = tuple(name for name in PHOTOS if name not in HELDOUT_PHOTOS)
PHOTO_SETS = {"training": TRAINING_PHOTOS, "heldout": HELDOUT_PHOTOS}


def _as_rgb_uint8(image: ArrayLike) -> Array:
    image = np.asarray(image)
    if image.dtype != np.uint8:
        image = (np.clip(image.astype(np.float64), 0, 1) * 255).round().astype(np.uint8)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, 2)
    return np.ascontiguousarray(image[:, :, :3])


@functools.lru_cache(maxsize=None)
def load_photo(name: str) -> Array:
    """(H, W, 3) uint8 RGB of photo `name` (a PHOTOS key), read from its package (cached; do not
    write into it)."""
    if name not in PHOTOS:
        raise KeyError(f"unknown photo {name!r}: expected one of {', '.join(PHOTOS)}")
    if name == "grace_hopper":
        import cv2
        import matplotlib.cbook
        path = matplotlib.cbook.get_sample_data("grace_hopper.jpg", asfileobj=False)
        image = cv2.cvtColor(cast(Array, cv2.imread(str(path), cv2.IMREAD_COLOR)), cv2.COLOR_BGR2RGB)
    else:
        import skimage.data  # only here: the rest of datagen needs no scikit-image
        image = getattr(skimage.data, name)()
        if name == "stereo_motorcycle":
            image = image[0]
    out = _as_rgb_uint8(image)
    out.setflags(write=False)
    return out


def photo_set(which: str) -> tuple[str, ...]:
    """The names of one split: 'training' or 'heldout'."""
    if which not in PHOTO_SETS:
        raise KeyError(f"unknown photo set {which!r}: expected one of {', '.join(PHOTO_SETS)}")
    return PHOTO_SETS[which]


def write_photo_folder(folder: StrPath, names: Iterable[str]) -> list[str]:
    """Write photos `names` as `<name>.png` into `folder` (made if missing) -> sorted names."""
    import os

    import cv2
    os.makedirs(folder, exist_ok=True)
    for name in names:
        cv2.imwrite(os.path.join(folder, f"{name}.png"), cv2.cvtColor(load_photo(name), cv2.COLOR_RGB2BGR))
    return sorted(names)


def cover_crop(rng: np.random.Generator, image: Array, width: int, height: int) -> Array:
    """(height, width, C) crop of `image` (H, W, C) scaled so that it covers the crop 1.0-1.3 times
    over (area shrinking), at a random place."""
    import cv2
    f = max(width / image.shape[1], height / image.shape[0]) * float(rng.uniform(1.0, 1.3))
    image = cv2.resize(image, (max(width, round(image.shape[1] * f)), max(height, round(image.shape[0] * f))),
                       interpolation=cv2.INTER_AREA)
    y = int(rng.integers(image.shape[0] - height + 1))
    x = int(rng.integers(image.shape[1] - width + 1))
    return image[y:y + height, x:x + width]


def photo_crop(rng: np.random.Generator, names: Sequence[str], width: int, height: int) -> Array:
    """(height, width, 3) uint8 RGB: a cover_crop of a random photo of `names`."""
    image = load_photo(names[int(rng.integers(len(names)))])
    return np.ascontiguousarray(cover_crop(rng, image, width, height))
