"""nocs.png: standard PNG files that decode (OpenCV) to exactly the input, the same bytes every time."""

import subprocess
import sys
import zlib

import cv2
import numpy as np
import pytest

from nocs.png import LEVELS, encode_png


def _images():
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:37, 0:53]
    gradient = np.stack([xx * 4, yy * 6, (xx + yy) * 2], -1).astype(np.uint8)
    depth = rng.integers(0, 65536, (29, 31)).astype(np.uint16)
    depth[0, :6] = [0, 255, 256, 1000, 32001, 65535]
    mask = np.full((40, 30), 255, np.uint8)
    mask[5:20, 3:12], mask[22:30, 10:28] = 1, 2
    return {
        "rgb random": rng.integers(0, 256, (37, 53, 3)).astype(np.uint8),
        "rgb gradient": gradient,
        "rgba": rng.integers(0, 256, (9, 11, 4)).astype(np.uint8),
        "grey mask": mask,
        "grey 16-bit depth": depth,
        "rgb 16-bit": rng.integers(0, 65536, (7, 5, 3)).astype(np.uint16),
        "one pixel": np.array([[200]], np.uint8),
        "one row": rng.integers(0, 256, (1, 17, 3)).astype(np.uint8),
        "one column": rng.integers(0, 65536, (13, 1)).astype(np.uint16),
    }


@pytest.mark.parametrize("level", LEVELS)
@pytest.mark.parametrize("name", list(_images()))
def test_opencv_decodes_exactly_the_input(name, level):
    image = _images()[name]
    decoded = cv2.imdecode(np.frombuffer(encode_png(image, level), np.uint8), cv2.IMREAD_UNCHANGED)
    if image.ndim == 3:                  # OpenCV hands back BGR(A)
        decoded = decoded[:, :, [2, 1, 0, 3][:image.shape[2]]]
    assert decoded.dtype == image.dtype
    np.testing.assert_array_equal(decoded.reshape(image.shape), image)


def _chunks(data):
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, out = 8, []
    while pos < len(data):
        length = int.from_bytes(data[pos:pos + 4], "big")
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        crc = int.from_bytes(data[pos + 8 + length:pos + 12 + length], "big")
        assert crc == zlib.crc32(tag + body), tag
        out.append((tag, body))
        pos += 12 + length
    return out


def test_standard_chunks_and_sub_filtered_rows():
    depth = _images()["grey 16-bit depth"]
    chunks = _chunks(encode_png(depth))
    assert [tag for tag, _ in chunks] == [b"IHDR", b"IDAT", b"IEND"] and chunks[2][1] == b""
    header = chunks[0][1]
    assert int.from_bytes(header[:4], "big") == 31 and int.from_bytes(header[4:8], "big") == 29
    assert tuple(header[8:]) == (16, 0, 0, 0, 0)            # 16-bit grey, deflate, no interlace
    rows = np.frombuffer(zlib.decompress(chunks[1][1]), np.uint8).reshape(29, 1 + 31 * 2)
    assert np.all(rows[:, 0] == 1)                          # filter type Sub on every row
    raw = np.cumsum(rows[:, 1:].reshape(29, 31, 2), axis=1, dtype=np.uint8)  # undo Sub (2 bytes/px)
    np.testing.assert_array_equal(raw.reshape(29, 62).view(">u2"), depth)


def test_same_bytes_every_time_and_in_another_process():
    image = _images()["rgb gradient"]
    first = encode_png(image)
    assert encode_png(image.copy()) == first
    code = ("import sys, numpy as np; from nocs.png import encode_png; "
            "yy, xx = np.mgrid[0:37, 0:53]; "
            "g = np.stack([xx * 4, yy * 6, (xx + yy) * 2], -1).astype(np.uint8); "
            "sys.stdout.buffer.write(encode_png(g))")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True).stdout
    assert other == first


@pytest.mark.parametrize("image, level, message", [
    (np.zeros((4, 4), np.float32), 1, "uint8 or uint16"),
    (np.zeros((4, 4, 5), np.uint8), 1, "shape"),
    (np.zeros((0, 4), np.uint8), 1, "shape"),
    (np.zeros((4,), np.uint8), 1, "shape"),
    (np.zeros((4, 4), np.uint8), 4, "level"),
])
def test_what_png_cannot_hold_is_refused(image, level, message):
    with pytest.raises(ValueError, match=message):
        encode_png(image, level)
