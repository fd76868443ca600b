"""What an image file's bytes say before it is decoded: its format (by its signature), its size
(the PNG IHDR, the JPEG SOF, the BMP info header, the WebP VP8X/VP8/VP8L header) and whether it
is complete (a PNG's IEND chunk, a JPEG's EOI marker after its scan). The one image reader
(nocs.dataset_io.read_image) checks these first, so a 1 kB file claiming 100000 x 100000 pixels
or a cut-off download is refused in one line naming it, never decoded (no decoder allocation,
no half-grey picture, no libpng/libjpeg message without a file name).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from nocs.errors import DataError
from nocs.input_files import read_bytes
from nocs.limits import check_image_size
from nocs.type_aliases import StrPath

FORMATS = ("PNG", "JPEG", "BMP", "WebP")
"""The formats the project decodes (each size-checked from its header)."""

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_IEND = b"\x00\x00\x00\x00IEND\xaeB`\x82"          # the empty IEND chunk with its CRC
_JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}   # SOF0-15, less DHT, JPG, DAC
_JPEG_STANDALONE = frozenset(range(0xD0, 0xD8)) | {0x01, 0xD8}  # RSTn, TEM, SOI: no length


@dataclass(frozen=True)
class ImageHeader:
    """An image file's format (one of FORMATS), size in pixels (0: not stated in the header) and
    whether its end is there (complete)."""

    format: str
    width_px: int
    height_px: int
    complete: bool


def _format_of(data: bytes) -> str | None:
    if data.startswith(_PNG_SIGNATURE):
        return "PNG"
    if data.startswith(b"\xff\xd8\xff"):
        return "JPEG"
    if data.startswith(b"BM"):
        return "BMP"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "WebP"
    return None


def _png(data: bytes) -> ImageHeader | None:
    if data[12:16] != b"IHDR" or len(data) < 24:
        return None
    width, height = struct.unpack(">II", data[16:24])
    return ImageHeader("PNG", width, height, data.rfind(_PNG_IEND) > 0)


def _jpeg(data: bytes) -> ImageHeader | None:
    """Walk the segments from SOI to the first SOS: the size is the SOF's; the file is complete
    when an EOI follows the scan (the entropy-coded data holds no FF D9: FF is stuffed as FF 00)."""
    pos, width, height = 2, None, None
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            return None
        marker = data[pos + 1]
        if marker == 0xFF:                       # fill byte
            pos += 1
            continue
        if marker in _JPEG_STANDALONE:
            pos += 2
            continue
        length = struct.unpack(">H", data[pos + 2:pos + 4])[0]
        if marker in _JPEG_SOF and pos + 9 <= len(data):
            height, width = struct.unpack(">HH", data[pos + 5:pos + 9])
        if marker == 0xDA:                       # SOS: the scan starts
            if width is None or height is None:
                return None
            return ImageHeader("JPEG", width, height, data.rfind(b"\xff\xd9") >= pos + 2 + length)
        pos += 2 + length
    return None if width is None or height is None else ImageHeader("JPEG", width, height, False)


def _bmp(data: bytes) -> ImageHeader | None:
    if len(data) < 26:
        return None
    info_size = struct.unpack("<I", data[14:18])[0]
    if info_size == 12:                          # OS/2 BITMAPCOREHEADER: 16-bit sides
        width, height = struct.unpack("<HH", data[18:22])
    else:
        width, height = struct.unpack("<ii", data[18:26])
    stated_size = struct.unpack("<I", data[2:6])[0]
    return ImageHeader("BMP", abs(width), abs(height), len(data) >= stated_size)


def _webp(data: bytes) -> ImageHeader | None:
    chunk, riff_size = data[12:16], struct.unpack("<I", data[4:8])[0]
    complete = len(data) >= 8 + riff_size
    if chunk == b"VP8X" and len(data) >= 30:     # canvas size - 1, 24 bits each
        return ImageHeader("WebP", 1 + int.from_bytes(data[24:27], "little"),
                           1 + int.from_bytes(data[27:30], "little"), complete)
    if chunk == b"VP8L" and len(data) >= 25:     # 14 bits each, size - 1
        bits = int.from_bytes(data[21:25], "little")
        return ImageHeader("WebP", 1 + (bits & 0x3FFF), 1 + ((bits >> 14) & 0x3FFF), complete)
    if chunk == b"VP8 " and len(data) >= 30:     # key frame: 14 bits each
        width, height = struct.unpack("<HH", data[26:30])
        return ImageHeader("WebP", width & 0x3FFF, height & 0x3FFF, complete)
    return None


_READERS = {"PNG": _png, "JPEG": _jpeg, "BMP": _bmp, "WebP": _webp}


def image_header(data: bytes) -> ImageHeader | None:
    """The header facts of an image file's bytes; None when they are not a PNG, JPEG, BMP or
    WebP image or their header cannot be parsed."""
    fmt = _format_of(data)
    return None if fmt is None else _READERS[fmt](data)


def check_image_bytes(path: StrPath, data: bytes) -> ImageHeader:
    """The header of the image file `path` whose bytes are `data`, checked before decoding ->
    ImageHeader. DataError naming the file when it is empty, of another format, has a header
    that cannot be parsed, is cut off, or states a side outside 1..nocs.limits.MAX_IMAGE_SIDE_PX."""
    if not data:
        raise DataError(path, "unreadable image (an empty file)")
    fmt = _format_of(data)
    if fmt is None:
        raise DataError(path, f"unreadable image (not a {', '.join(FORMATS[:-1])} or {FORMATS[-1]} file)")
    header = _READERS[fmt](data)
    if header is None:
        raise DataError(path, f"unreadable image (a damaged {fmt} header)")
    check_image_size(str(path), header.width_px, header.height_px)
    if not header.complete:
        raise DataError(path, f"unreadable image (a truncated {fmt} file: its end is missing)")
    return header


def check_image_file(path: StrPath) -> ImageHeader:
    """check_image_bytes of the regular file `path` (nocs.input_files.read_bytes), without
    decoding it: for inputs checked once, before a run uses them."""
    return check_image_bytes(path, read_bytes(path))
