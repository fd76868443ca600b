"""A fast lossless PNG encoder: numpy row filter + ISA-L deflate (the `isal` package).

Every PNG this project writes goes through `encode_png` (via nocs.dataset_io's encode_*): one
fixed row filter, Sub (each byte minus the byte one pixel to its left), which on rendered views
(colour, NOCS maps, masks, uint16 depth) compresses within a few per cent of libpng's per-row
choice at a fraction of its cost, then one IDAT chunk deflated by ISA-L (levels 0-3, 2-4x faster
than zlib's level 1 here). The output is standard PNG (signature, IHDR, IDAT, IEND, CRCs);
decoders (OpenCV, libpng, PIL) read back exactly the input array. The bytes depend only on the
array and the level (ISA-L is deterministic; its output is the same on every x86-64 CPU with
SSE4.2 or newer).
"""

from __future__ import annotations

import numpy as np
from isal import isal_zlib
from nocs.type_aliases import Array

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_COLOUR_TYPE = {1: 0, 2: 4, 3: 2, 4: 6}  # channels -> PNG colour type (grey, grey+alpha, RGB, RGBA)
_FILTER_SUB = 1
LEVELS = (0, 1, 2, 3)                    # ISA-L's compression levels


def _chunk(tag: bytes, data: bytes) -> bytes:
    crc = isal_zlib.crc32(data, isal_zlib.crc32(tag))
    return len(data).to_bytes(4, "big") + tag + data + crc.to_bytes(4, "big")


def _sub_filtered_rows(raw: Array, bytes_per_pixel: int) -> Array:
    """(H, N) uint8 scanlines -> (H, 1 + N) uint8: filter byte Sub, then x[i] - x[i - bpp]."""
    rows = np.empty((raw.shape[0], raw.shape[1] + 1), np.uint8)
    rows[:, 0] = _FILTER_SUB
    rows[:, 1:1 + bytes_per_pixel] = raw[:, :bytes_per_pixel]
    np.subtract(raw[:, bytes_per_pixel:], raw[:, :-bytes_per_pixel], out=rows[:, 1 + bytes_per_pixel:])
    return rows


def encode_png(image: Array, level: int = 1) -> bytes:
    """(H, W) or (H, W, C) uint8 / uint16 array, C in 1-4, channels in PNG order (grey, grey +
    alpha, RGB, RGBA) -> PNG bytes. level: ISA-L deflate level, 0 (fastest) to 3."""
    image = np.asarray(image)
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"PNG needs uint8 or uint16 pixels, got {image.dtype}")
    channels = 1 if image.ndim == 2 else image.shape[2] if image.ndim == 3 else 0
    if channels not in _COLOUR_TYPE or min(image.shape[:2]) < 1:
        raise ValueError(f"PNG needs an (H, W) or (H, W, 1-4) image, got shape {image.shape}")
    if level not in LEVELS:
        raise ValueError(f"PNG deflate level must be one of {LEVELS}, got {level}")
    height, width = image.shape[:2]
    bit_depth = 8 * image.itemsize
    if image.itemsize == 2:
        image = image.astype(">u2", copy=False)  # PNG samples are big-endian
    raw = np.ascontiguousarray(image).view(np.uint8).reshape(height, -1)
    rows = _sub_filtered_rows(raw, channels * image.itemsize)
    header = (width.to_bytes(4, "big") + height.to_bytes(4, "big")
              + bytes((bit_depth, _COLOUR_TYPE[channels], 0, 0, 0)))
    return b"".join((_SIGNATURE, _chunk(b"IHDR", header),
                     _chunk(b"IDAT", isal_zlib.compress(rows, level)), _chunk(b"IEND", b"")))
