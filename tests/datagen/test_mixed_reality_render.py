"""`datagen render --backgrounds DIR` on RGB-D frames, end to end: the output verifies, depth is
composed, every view's meta lines hold the scene's instances, a scene's views share a capture.

Its own module: pyrender's EGL contexts share one display, so the CLI's renderer must not outlive
another module's (test_mixed_reality keeps one open).
"""

import json
import os
import shutil

import cv2
import numpy as np
import pytest

from clitools import tree_digest
from datagen.cli import main
from datagen.rgbd.frames import find_rgbd_frames
from datagen.testing.sensor_frames import write_sensor_frames
from nocs.cameras import CAMERA, REAL
from nocs.dataset_io import read_depth, read_mask, read_meta
from nocs.label_io import load_label

INTR = CAMERA.resized(320, 240)


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    root = tmp_path_factory.mktemp("rgbd_cli") / "frames"
    write_sensor_frames(str(root), 6, INTR, seed=12, captures=2, noise_mm=3.0, hole_fraction=0.05)
    return root, None


def test_render_on_rgbd_frames_writes_a_dataset_that_verifies(frames, tmp_path, capsys):
    root, _ = frames
    out = tmp_path / "mr" / "train"
    assert main(["render", "--scenes", "2", "--out", str(out), "--size", "320x240", "--views-per-scene",
                 "3", "--backgrounds", str(root), "--quiet", "scene.objects=[3,4]"]) == 0
    assert main(["verify", str(out)]) == 0
    capsys.readouterr()
    manifest = json.load(open(out / "manifest.json"))
    assert manifest["backgrounds"] == "rgbd" and manifest["intrinsics"]["fx"] == INTR.fx
    entries = {os.path.relpath(e.color_path, root): e for e in find_rgbd_frames(root)}
    for scene in ("00000", "00001"):
        record = json.load(open(out / scene / "scene.json"))
        assert len({os.path.dirname(f["color"]) for f in record["frames"]}) == 1
        ids = [o["inst_id"] for o in record["objects"]]
        for v, f in enumerate(record["frames"]):
            prefix = str(out / scene / f"{v:04d}")
            assert [m.inst_id for m in read_meta(prefix + "_meta.txt")] == ids
            mask = read_mask(prefix + "_mask.png")
            depth = read_depth(prefix + "_depth.png")
            real = read_depth(entries[f["color"]].depth_path)
            background = mask == 255
            np.testing.assert_array_equal(depth[background], real[background])
            label = load_label(prefix + "_label.pkl")
            assert set(label["instance_ids"]) <= {p["inst_id"] for p in f["placed"]}
    colour = cv2.imread(str(out / "00000" / "0000_color.png"))
    assert colour.shape == (240, 320, 3)


def test_same_bytes_whatever_the_workers_and_shards_on_resized_frames(frames, tmp_path):
    """Frames of 320x240 rendered at 160x120 (intrinsics resized with them), 1 vs 2 workers vs shards."""
    root, _ = frames
    args = ["--scenes", "3", "--size", "160x120", "--views-per-scene", "2", "--backgrounds", str(root),
            "--quiet", "--seed", "3"]
    one, two, shards = (tmp_path / k / "train" for k in ("one", "two", "shards"))
    assert main(["render", "--out", str(one), *args]) == 0
    assert main(["render", "--out", str(two), "--workers", "2", *args]) == 0
    assert main(["render", "--out", str(shards), "--shard", "2/2", *args]) == 0
    assert main(["render", "--out", str(shards), "--shard", "1/2", *args]) == 0
    reference = tree_digest(one)
    assert tree_digest(two) == reference and tree_digest(shards) == reference
    manifest = json.load(open(one / "manifest.json"))
    half = INTR.resized(160, 120)
    assert (manifest["intrinsics"]["fx"], manifest["intrinsics"]["cx"]) == (half.fx, half.cx)
    assert main(["verify", str(one)]) == 0


def test_background_intrinsics_and_depth_unit_options(frames, tmp_path, capsys):
    root, _ = frames
    out = tmp_path / "real" / "train"
    assert main(["render", "--scenes", "1", "--out", str(out), "--size", "320x240", "--views-per-scene", "1",
                 "--backgrounds", str(root), "--background-intrinsics", "real",
                 "--background-depth-unit-mm", "1", "--quiet"]) == 0
    manifest = json.load(open(out / "manifest.json"))
    assert manifest["intrinsics"]["fx"] == pytest.approx(REAL.resized(320, 240).fx)
    assert manifest["config"]["rgbd"]["intrinsics"] == "real"
    with pytest.raises(SystemExit) as err:
        main(["render", "--scenes", "1", "--out", str(tmp_path / "bad"), "--backgrounds", str(root),
              "--background-intrinsics", "pinhole", "--quiet"])
    assert err.value.code == 2 and "rgbd.intrinsics = 'pinhole'" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_broken_frames_are_one_line_errors_and_nothing_is_half_written(frames, tmp_path, capsys):
    root, _ = frames
    first = sorted(find_rgbd_frames(root), key=lambda e: e.color_path)[0]
    broken = tmp_path / "broken" / "capture"
    broken.mkdir(parents=True)
    shutil.copy(first.color_path, broken / "0000_color.png")
    (broken / "0000_depth.png").write_bytes(b"\x89PNG not really")
    shutil.copy(root / "intrinsics.txt", tmp_path / "broken" / "intrinsics.txt")
    out = tmp_path / "o" / "train"
    with pytest.raises(SystemExit) as err:
        main(["render", "--scenes", "1", "--out", str(out), "--size", "320x240", "--views-per-scene", "1",
              "--backgrounds", str(tmp_path / "broken"), "--quiet"])
    text = capsys.readouterr().err.strip()
    assert err.value.code == 2 and text.count("\n") == 0
    assert "0000_depth.png" in text and "unreadable image" in text
    assert not (out / "00000").exists() and not list(out.glob(".tmp-*"))
    wall = tmp_path / "wall" / "capture"          # frames without a table: named, then refused
    wall.mkdir(parents=True)
    shutil.copy(first.color_path, wall / "0000_color.png")
    cv2.imwrite(str(wall / "0000_depth.png"), np.full((240, 320), 800, np.uint16))
    with pytest.raises(SystemExit):
        main(["render", "--scenes", "1", "--out", str(tmp_path / "w" / "train"), "--size", "320x240",
              "--backgrounds", str(tmp_path / "wall"), "--quiet"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and "skipping RGB-D frame" in lines[0] and "0000_color.png" in lines[0]
    assert "no RGB-D frame with a usable support plane" in lines[1]
