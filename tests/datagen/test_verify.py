"""`datagen verify` on folders without a manifest (REAL275-like) and with sensor depth."""

import copy
import os
import shutil

import numpy as np
import pytest

from datagen.cli import main
from datagen.config import DEFAULTS
from datagen.run import render_dataset
from datagen.tools.verify import verify_dataset
from nocs.dataset_io import encode_depth, read_depth
from nocs.label_io import load_label, save_label


@pytest.fixture(scope="module")
def real_like(tmp_path_factory):
    """Two scenes rendered with REAL's intrinsics, laid out as REAL275 (scene_<n>), no manifest."""
    cfg = copy.deepcopy(DEFAULTS)
    cfg["image"]["width"], cfg["image"]["height"] = 160, 120
    cfg["scene"]["views"], cfg["seed"] = 2, 21
    cfg["camera"]["intrinsics"] = "real"
    made = tmp_path_factory.mktemp("made") / "train"
    render_dataset(cfg, str(made), 2, progress=False)
    real = tmp_path_factory.mktemp("real") / "test"
    for i, scene in enumerate(("00000", "00001")):
        shutil.copytree(made / scene, real / f"scene_{i + 1}")
    return made, real


def test_a_real_layout_without_manifest_is_checked_with_real_intrinsics(real_like, capsys):
    made, real = real_like
    assert verify_dataset(str(made), progress=False).ok                       # its manifest
    report = verify_dataset(str(real), progress=False)
    assert report.ok, report.to_text()
    assert "scene_<n>" in report.intrinsics
    flat = real.parent / "flat"
    shutil.copytree(real / "scene_1", flat / "00000")                          # no REAL layout:
    assert not verify_dataset(str(flat), progress=False).ok                    # CAMERA's rule fails
    assert main(["verify", str(flat), "--intrinsics", "real"]) == 0
    assert main(["verify", str(flat), "--intrinsics", "camera"]) == 1
    with pytest.raises(SystemExit) as err:
        main(["verify", str(flat), "--intrinsics", "fisheye"])
    assert err.value.code == 2 and "intrinsics 'fisheye'" in capsys.readouterr().err


def test_sensor_depth_tolerance(real_like, tmp_path):
    _, real = real_like
    noisy = tmp_path / "noisy"
    shutil.copytree(real, noisy)
    rng = np.random.default_rng(0)
    for scene in ("scene_1", "scene_2"):
        for v in range(2):
            path = str(noisy / scene / f"{v:04d}_depth.png")
            depth = read_depth(path).astype(float)
            depth[depth > 0] += rng.normal(0, 3.0, size=int((depth > 0).sum()))   # 3 mm sensor noise
            open(path, "wb").write(encode_depth(np.clip(np.rint(depth), 0, 65535).astype(np.uint16)))
    strict = verify_dataset(str(noisy), progress=False)
    assert not strict.ok and strict.failures["nocs_depth"] > 0
    assert verify_dataset(str(noisy), progress=False, sensor_depth=True).ok
    assert main(["verify", str(noisy), "--sensor-depth"]) == 0
    assert main(["verify", str(noisy), "--depth-tolerance-mm", "15"]) == 0
    # a 3 cm pose error is still caught with the sensor tolerance
    label_path = str(noisy / "scene_1" / "0000_label.pkl")
    label = load_label(label_path)
    label["translations"][0] += np.float32([0.03, 0, 0])
    save_label(label_path, label)
    report = verify_dataset(str(noisy), progress=False, sensor_depth=True)
    assert not report.ok and report.failures["nocs_depth"] == 1
    assert os.path.isfile(label_path)
