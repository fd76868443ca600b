"""The pictures of a `--backgrounds` folder: listed and checked once per run (datagen.config's
render_setup), before anything is rendered."""

from __future__ import annotations

import glob
import os

from nocs.errors import DataError
from nocs.image_header import check_image_file
from nocs.type_aliases import StrPath

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".webp")


def background_images(directory: StrPath) -> tuple[str, ...]:
    """The sorted paths of the images (IMAGE_EXTENSIONS) under `directory`, each checked once
    before the run (nocs.image_header.check_image_file: a regular file, not a FIFO or a folder so
    named; a complete PNG, JPEG, BMP or WebP file of sides at most 16384 px). DataError naming
    the folder when it is missing or holds none, or the first file that cannot be used."""
    if not os.path.isdir(directory):
        raise DataError(directory, "background folder not found")
    paths = sorted(p for p in glob.glob(os.path.join(directory, "**", "*"), recursive=True)
                   if p.lower().endswith(IMAGE_EXTENSIONS))
    if not paths:
        raise DataError(directory, "no background images (png/jpg/bmp/webp) in this folder")
    for path in paths:
        check_image_file(path)
    return tuple(paths)
