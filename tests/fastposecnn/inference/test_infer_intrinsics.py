"""fpc-infer's intrinsics as the user meets them: numbers state the size they are for (@WxH) or
are refused for images of another size; a principal point outside the image is refused; presets
keep square pixels on photos of another aspect ratio; a --dataset pool reads each render with its
own camera; every image's intrinsics and their source are recorded and summarised."""

import json
import os

import cv2
import numpy as np
import pytest

from nocs.cameras import CAMERA, Intrinsics, preset_at_size
from fastposecnn.testing.toy_views import write_toy_dataset
from tests.clitools import assert_one_line_error, run_cli



@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    """a.png 320x240 (sorts first), b.png 160x120, square.png 96x96."""
    root = tmp_path_factory.mktemp("photos")
    rng = np.random.default_rng(0)
    for name, (w, h) in {"a.png": (320, 240), "b.png": (160, 120), "square.png": (96, 96)}.items():
        cv2.imwrite(str(root / name), rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    return root


def _infer(ckpt, out, *args):
    return run_cli("fpc-infer", "--checkpoint", ckpt, "--out", out, "--no-overlays", *args)


def _per_image(out):
    with open(os.path.join(out, "detections.json")) as f:
        report = json.load(f)
    return report, {os.path.basename(im["image_path"]): (im["intrinsics"], im["intrinsics_source"])
                    for im in report["images"]}


def test_numbers_at_a_stated_size_are_rescaled_for_each_image(ckpt, photos, tmp_path):
    out = tmp_path / "out"
    proc = _infer(ckpt, out, "--images", photos / "a.png", photos / "b.png",
                  "--intrinsics", "144,144,79.5,59.5@160x120")
    assert proc.returncode == 0, proc.stderr[-2000:]
    report, images = _per_image(out)
    source = "--intrinsics 144,144,79.5,59.5@160x120"
    assert images == {"a.png": ([288.0, 288.0, 159.5, 119.5], source), "b.png": ([144.0, 144.0, 79.5, 59.5], source)}
    with open(out / "infer_config.json") as f:
        sizes = {tuple(s["input_size_wh"]): s for s in json.load(f)["sizes"]}
    assert sizes[(160, 120)]["intrinsics"]["fx"] == 144.0 and sizes[(160, 120)]["intrinsics_source"] == source
    assert (f"fpc-infer: intrinsics 288,288,159.5,119.5 at 320x240 ({source}) for 1 image(s); "
            f"144,144,79.5,59.5 at 160x120 ({source}) for 1 image(s)") in proc.stdout.splitlines()


def test_numbers_without_a_size_refuse_images_of_another_size(ckpt, photos, tmp_path):
    out = tmp_path / "out"
    proc = _infer(ckpt, out, "--images", photos / "a.png", photos / "b.png", "--intrinsics", "144,144,79.5,59.5")
    assert_one_line_error(proc, f"{photos / 'b.png'}: image is 160x120", f"{photos / 'a.png'}, is 320x240",
                          "fx,fy,cx,cy@WxH")
    assert not out.exists()
    proc = _infer(ckpt, out, "--images", photos / "square.png", "--intrinsics", "144,144,79.5,59.5@160x120")
    assert_one_line_error(proc, "square.png", "are for 160x120 images, not 96x96")
    assert not out.exists()
    proc = _infer(ckpt, out, "--images", photos / "b.png", "--intrinsics", "144,144,79.5,59.5")
    assert proc.returncode == 0, proc.stderr[-2000:]                  # one size: those images' numbers
    assert _per_image(out)[1]["b.png"][0] == [144.0, 144.0, 79.5, 59.5]


@pytest.mark.parametrize("numbers", ["144,144,1000,60", "144,144,-5,60", "144,144,80,120"])
def test_a_principal_point_outside_the_image_is_refused(ckpt, photos, tmp_path, numbers):
    out = tmp_path / "out"
    proc = _infer(ckpt, out, "--images", photos / "b.png", f"--intrinsics={numbers}")
    assert_one_line_error(proc, "b.png", f"{numbers} at 160x120", "principal point lies outside the image",
                          "cx in -0.5..159.5, cy in -0.5..119.5")
    proc = _infer(ckpt, out, "--images", photos / "b.png", f"--intrinsics={numbers}@160x120")
    assert_one_line_error(proc, "argument --intrinsics", "principal point lies outside the image")
    assert not out.exists()


def test_a_preset_keeps_square_pixels_on_another_aspect_ratio(ckpt, photos, tmp_path):
    out = tmp_path / "out"
    proc = _infer(ckpt, out, "--images", photos, "--intrinsics", "camera")
    assert proc.returncode == 0, proc.stderr[-2000:]
    images = _per_image(out)[1]
    # 96x96 is the centred crop of CAMERA's 640x480 frame scaled by 96 / 480 = 0.2
    assert images["square.png"] == ([115.5, 115.5, 47.5, 47.5], "--intrinsics camera")
    assert images["b.png"][0] == [CAMERA.resized(160, 120).fx, CAMERA.resized(160, 120).fy, 79.5, 59.5]
    k = preset_at_size(CAMERA, 1280, 720)                             # 16:9: scaled by the width
    assert (k.fx, k.fy, k.cx, k.cy) == (1155.0, 1155.0, 639.5, 359.5)


def test_a_dataset_pool_reads_each_render_with_its_camera_and_an_override_is_announced(ckpt, tmp_path):
    pool = tmp_path / "pool"
    write_toy_dataset(pool / "f615", 1, np.random.default_rng(1), size=(64, 48),
                      intrinsics=Intrinsics(615.0, 615.0, 319.5, 239.5))
    write_toy_dataset(pool / "camera", 1, np.random.default_rng(2), size=(64, 48))
    out = tmp_path / "out"
    proc = _infer(ckpt, out, "--dataset", pool)
    assert proc.returncode == 0, proc.stderr[-2000:]
    by_folder = {path.split(os.sep)[-3]: k for path, k in
                 ((im["image_path"], im) for im in _per_image(out)[0]["images"])}
    assert by_folder["f615"]["intrinsics"] == [61.5, 61.5, 31.5, 23.5]
    assert by_folder["f615"]["intrinsics_source"] == str(pool / "f615" / "manifest.json")
    assert by_folder["camera"]["intrinsics"] == [57.75, 57.75, 31.5, 23.5]
    assert "warning:" not in proc.stderr
    proc = _infer(ckpt, tmp_path / "out2", "--dataset", pool, "--intrinsics", "camera")
    assert proc.returncode == 0, proc.stderr[-2000:]
    warnings = [l for l in proc.stderr.replace("\r", "\n").splitlines() if l.startswith("warning:")]
    assert warnings == [f"warning: --intrinsics camera overrides the camera that {pool / 'f615' / 'manifest.json'} "
                        "states (61.5,61.5,31.5,23.5 at 64x48): its views are read with 57.75,57.75,31.5,23.5"]
