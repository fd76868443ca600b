"""Every command reads images through the one reader (nocs.dataset_io.read_image): a 69-byte PNG
whose header claims 100000 x 100000 pixels, a cut-off JPEG and a FIFO among the backgrounds end
in one line naming the file (a warning where the command skips bad inputs), never in OpenCV's
traceback, a half-grey picture or a hang."""

import os
import shutil

import cv2
import numpy as np
import pytest
import torch

from clitools import assert_one_line_error, make_fifo, png_claiming, run_cli
from fastposecnn.checkpoint import save_checkpoint
from fastposecnn.model import FastPoseCNN
from fastposecnn.testing.toy_views import write_toy_dataset

SIZE_PROBLEM = "image size 100000x100000: each side must be 1 to 16384 px"
TINY_TRAIN = ["data.size=[64,48]", "data.workers=0", "data.augment=null", "model.pyramid_channels=8",
              "model.segmentation_channels=8", "optim.batch_size=2", "schedule.stage1_steps=0",
              "schedule.stage2_steps=1", "val.num_hypotheses=16", "threads=1"]
TINY_RENDER = ["--scenes", "1", "--size", "64x48", "--quiet", "scene.views=1"]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp("inputs")
    write_toy_dataset(root / "data", 2, np.random.default_rng(3), size=(160, 120))
    torch.manual_seed(0)
    save_checkpoint(root / "tiny.pt", FastPoseCNN(pyramid_channels=8, segmentation_channels=8))
    return root


def _bombed_dataset(world, tmp_path, views=("0000",)):
    """A copy of the toy dataset whose `views`' colour images are bombs -> (folder, first bomb)."""
    data = tmp_path / "data"
    shutil.copytree(world / "data", data)
    for view in views:
        (data / "00000" / f"{view}_color.png").write_bytes(png_claiming(100000, 100000))
    return data, data / "00000" / f"{views[0]}_color.png"


def _image_folder(tmp_path, bad_name, bad_bytes):
    """A folder with one good 160x120 photo and `bad_name` holding `bad_bytes` -> its path."""
    folder = tmp_path / "images"
    folder.mkdir()
    cv2.imwrite(str(folder / "good.png"), np.random.default_rng(1).integers(0, 255, (120, 160, 3), np.uint8))
    (folder / bad_name).write_bytes(bad_bytes)
    return folder


def _infer_images(world, tmp_path):
    images = _image_folder(tmp_path, "bomb.png", png_claiming(100000, 100000))
    return ["fpc-infer", "--checkpoint", world / "tiny.pt", "--images", images, "--out", tmp_path / "o",
            "--no-overlays"], images / "bomb.png"


def _infer_dataset(world, tmp_path):
    data, bomb = _bombed_dataset(world, tmp_path)
    return ["fpc-infer", "--checkpoint", world / "tiny.pt", "--dataset", data, "--out", tmp_path / "o",
            "--no-overlays"], bomb


def _preview(world, tmp_path):
    data, bomb = _bombed_dataset(world, tmp_path, views=("0000", "0001"))
    return ["datagen", "preview", data, "--out", tmp_path / "sheet.png", "--views", "2"], bomb


def _train(world, tmp_path):
    data, bomb = _bombed_dataset(world, tmp_path)
    return ["fpc-train", *TINY_TRAIN, f"data.train={data}", f"output_dir={tmp_path / 'run'}"], bomb


def _render(world, tmp_path):
    images = _image_folder(tmp_path, "bomb.png", png_claiming(100000, 100000))
    return ["datagen", "render", "--out", tmp_path / "o", "--backgrounds", images, *TINY_RENDER], \
        images / "bomb.png"


@pytest.mark.parametrize("command", [_infer_images, _infer_dataset, _preview, _train, _render],
                         ids=["fpc-infer-images", "fpc-infer-dataset", "datagen-preview", "fpc-train",
                              "datagen-render-background"])
def test_a_bomb_png_is_one_line_naming_it(world, tmp_path, command):
    argv, bomb = command(world, tmp_path)
    proc = run_cli(*argv, timeout=240)
    assert_one_line_error(proc, f"{bomb}: {SIZE_PROBLEM}")
    assert not (tmp_path / "o").exists() and not (tmp_path / "sheet.png").exists()


def test_verify_reports_a_bomb_png_as_the_views_failure(tmp_path):
    data = tmp_path / "render"
    proc = run_cli("datagen", "render", "--out", data, *TINY_RENDER)
    assert proc.returncode == 0, proc.stderr[-2000:]
    bomb = data / "00000" / "0000_color.png"
    bomb.write_bytes(png_claiming(100000, 100000))
    proc = run_cli("datagen", "verify", data)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert f"{bomb}: {SIZE_PROBLEM}" in proc.stdout


def test_train_with_skip_bad_leaves_a_bomb_out_and_names_it(world, tmp_path):
    argv, bomb = _train(world, tmp_path)
    proc = run_cli(*argv, "--skip-bad")
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    lines = [l for l in proc.stderr.splitlines() if str(bomb) in l]
    assert len(lines) == 1 and lines[0].endswith(f"{bomb}: {SIZE_PROBLEM}"), proc.stderr[-2000:]


def test_a_truncated_jpeg_background_is_refused_not_used_half_grey(tmp_path):
    photo = np.random.default_rng(2).integers(0, 255, (120, 160, 3), np.uint8)
    jpeg = cv2.imencode(".jpg", photo)[1].tobytes()
    images = _image_folder(tmp_path, "cut.jpg", jpeg[: len(jpeg) // 2])
    proc = run_cli("datagen", "render", "--out", tmp_path / "o", "--backgrounds", images, *TINY_RENDER,
                   "--seed", "0", timeout=240)
    assert_one_line_error(proc, f"{images / 'cut.jpg'}: unreadable image (a truncated JPEG file")
    assert "Premature end of JPEG file" not in proc.stderr


def test_a_fifo_among_the_backgrounds_is_refused_not_waited_on(tmp_path):
    images = _image_folder(tmp_path, "x.txt", b"")
    fifo = make_fifo(str(images / "pipe.png"))
    proc = run_cli("datagen", "render", "--out", tmp_path / "o", "--backgrounds", images, *TINY_RENDER,
                   timeout=120)
    assert_one_line_error(proc, fifo, "is a FIFO (named pipe), not a regular file")
    assert not (tmp_path / "o").exists()
