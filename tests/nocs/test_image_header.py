"""nocs.image_header and the one image reader (nocs.dataset_io.read_image) on hostile files: a
header claiming more pixels than any side may have is refused before decoding, a cut-off file is
refused (never decoded half grey), decoder failures are one DataError naming the file; real
files of every format read as before."""

import cv2
import numpy as np
import pytest

from clitools import png_claiming
from nocs import dataset_io
from nocs.errors import DataError
from nocs.image_header import check_image_bytes, image_header
from nocs.limits import MAX_IMAGE_SIDE_PX

IMAGE = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)


@pytest.mark.parametrize("ext", [".png", ".jpg", ".bmp", ".webp"])
def test_each_format_states_its_size_and_a_cut_off_file_is_refused(tmp_path, ext):
    data = cv2.imencode(ext, IMAGE)[1].tobytes()
    header = image_header(data)
    assert (header.width_px, header.height_px, header.complete) == (64, 48, True)
    path = tmp_path / ("x" + ext)
    path.write_bytes(data)
    assert dataset_io.read_color(path).shape == (48, 64, 3)
    path.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(DataError) as err:
        dataset_io.read_color(path)
    assert err.value.path == str(path) and "truncated" in err.value.problem


@pytest.mark.parametrize("side", [MAX_IMAGE_SIDE_PX + 1, 20000, 100000])
def test_a_png_claiming_too_many_pixels_is_refused_before_decoding(tmp_path, side, monkeypatch):
    path = tmp_path / "bomb.png"
    path.write_bytes(png_claiming(side, side))
    monkeypatch.setattr(dataset_io.cv2, "imdecode", None)             # never reached
    with pytest.raises(DataError) as err:
        dataset_io.read_image(path)
    assert err.value.path == str(path)
    assert err.value.problem == f"image size {side}x{side}: each side must be 1 to {MAX_IMAGE_SIDE_PX} px"
    assert image_header(png_claiming(MAX_IMAGE_SIDE_PX, 1)).width_px == MAX_IMAGE_SIDE_PX
    check_image_bytes(path, png_claiming(MAX_IMAGE_SIDE_PX, MAX_IMAGE_SIDE_PX))   # the limit: accepted


def test_a_jpeg_cut_in_its_scan_is_refused_though_its_header_holds_an_end_marker(tmp_path):
    data = cv2.imencode(".jpg", IMAGE)[1].tobytes()
    thumbnail = b"\xff\xd8 a thumbnail \xff\xd9"                       # an APP1 holding FF D9
    app1 = b"\xff\xe1" + (len(thumbnail) + 2).to_bytes(2, "big") + thumbnail
    with_thumbnail = data[:2] + app1 + data[2:]
    assert image_header(with_thumbnail).complete
    assert not image_header(with_thumbnail[:-200]).complete
    assert image_header(with_thumbnail + b"trailer").complete          # data after the end: fine


@pytest.mark.parametrize("content,problem", [
    (b"", "unreadable image (an empty file)"),
    (b"GIF89a....", "unreadable image (not a PNG, JPEG, BMP or WebP file)"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDX", "unreadable image (a damaged PNG header)"),
    (b"\xff\xd8\xff\xe0\x00\x10JFIF", "unreadable image (a damaged JPEG header)"),
])
def test_other_or_damaged_files_are_one_named_error(tmp_path, content, problem):
    path = tmp_path / "x.png"
    path.write_bytes(content)
    with pytest.raises(DataError) as err:
        dataset_io.read_image(path)
    assert str(err.value) == f"{path}: {problem}"


@pytest.mark.parametrize("failure,problem", [
    (MemoryError(), "unreadable image (not enough memory to decode it)"),
    (cv2.error("Insufficient memory"), "unreadable image (Insufficient memory)"),
])
def test_a_decoder_failure_is_one_named_error(tmp_path, monkeypatch, failure, problem):
    path = tmp_path / "x.png"
    path.write_bytes(cv2.imencode(".png", IMAGE)[1].tobytes())

    def fail(*args):
        raise failure

    monkeypatch.setattr(dataset_io.cv2, "imdecode", fail)
    with pytest.raises(DataError) as err:
        dataset_io.read_color(path)
    assert str(err.value) == f"{path}: {problem}"
