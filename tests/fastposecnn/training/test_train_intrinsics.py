"""fpc-train reads each dataset with the camera it states (a recipe never overrides it), says
which intrinsics each data folder was read with and where they came from, records them in
run.json and the checkpoints, and announces an explicit override of a stated camera."""

import glob
import json
import os

import numpy as np
import pytest
import yaml

from nocs.cameras import Intrinsics
from fastposecnn.checkpoint import read_checkpoint
from fastposecnn.testing.toy_views import write_toy_dataset
from tests.clitools import assert_one_line_error, run_cli

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
CPU_SMALL = os.path.join(ROOT, "configs", "train", "cpu_small.yaml")
# cpu_small.yaml (ImageNet MobileNetV2, canonical depth, zoom) at a tiny size for one step
TINY = ["data.size=[64,48]", "data.workers=0", "optim.batch_size=2", "schedule.stage2_steps=1",
        "optim.warmup_steps=0", "model.pyramid_channels=8", "model.segmentation_channels=8",
        "val.num_hypotheses=16", "data.max_val_views=2"]
F615 = Intrinsics(615.0, 615.0, 319.5, 239.5, 640, 480)   # a user's camera, not CAMERA's 577.5


@pytest.fixture(scope="module")
def own_camera(tmp_path_factory):
    """A 128x96 render of fx = fy = 615 at 640x480 (61.5 * 2 = 123 px at 128x96), train and val."""
    root = tmp_path_factory.mktemp("f615")
    for name, seed in (("train", 1), ("val", 2)):
        write_toy_dataset(root / name, 4, np.random.default_rng(seed), size=(128, 96), intrinsics=F615)
    return root


def _read_with(record):
    k = record["intrinsics"]
    return k["fx"], k["fy"], k["cx"], k["cy"], k["width"], k["height"]


def test_shipped_recipes_never_override_a_datasets_camera():
    for path in sorted(glob.glob(os.path.join(ROOT, "configs", "train", "*.yaml"))):
        with open(path) as f:
            data = yaml.safe_load(f).get("data") or {}
        assert data.get("intrinsics") is None, path


def test_cpu_small_trains_a_615_px_render_with_615_and_records_it(own_camera, tmp_path):
    out = tmp_path / "run"
    proc = run_cli("fpc-train", "--config", CPU_SMALL, f"data.train={own_camera / 'train'}",
                   f"data.val={own_camera / 'val'}", f"output_dir={out}", *TINY)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "warning:" not in proc.stderr
    used = (123.0, 123.0, 63.5, 47.5, 128, 96)               # F615 at the stored 128x96
    assert F615.resized(128, 96).as_dict() == dict(zip(("fx", "fy", "cx", "cy", "width", "height"), used))
    for role, views in (("train", 4), ("val", 2)):            # data.max_val_views=2
        line = f"fpc-train: {role} views of {own_camera / role} ({views}): intrinsics 123,123,63.5,47.5 at 128x96 (manifest.json)"
        assert line in proc.stdout.splitlines(), proc.stdout
    with open(out / "run.json") as f:
        recorded = json.load(f)["intrinsics"]
    ckpt = read_checkpoint(str(out / "checkpoints" / "last.pt"))
    assert ckpt["extra"]["intrinsics"] == recorded
    for role, views in (("train", 4), ("val", 2)):
        (folder,) = recorded[role]
        assert folder["folder"] == str(own_camera / role) and folder["views"] == views
        assert folder["source"] == "manifest.json" and "stated" not in folder
        assert _read_with(folder) == used


def test_an_explicit_override_is_announced_and_recorded(own_camera, tmp_path):
    out = tmp_path / "run"
    proc = run_cli("fpc-train", "--config", CPU_SMALL, f"data.train={own_camera / 'train'}",
                   f"output_dir={out}", "data.intrinsics=camera", *TINY)
    assert proc.returncode == 0, proc.stderr[-3000:]
    warnings = [l for l in proc.stderr.replace("\r", "\n").splitlines() if l.startswith("warning:")]
    assert warnings == [f"warning: data.intrinsics=camera overrides the camera that "
                        f"{own_camera / 'train' / 'manifest.json'} states (123,123,63.5,47.5 at 128x96): "
                        "the train views there are read with 115.5,115.5,63.5,47.5 at 128x96"]
    with open(out / "run.json") as f:
        (folder,) = json.load(f)["intrinsics"]["train"]
    assert folder["source"] == "data.intrinsics=camera"
    assert _read_with(folder) == (115.5, 115.5, 63.5, 47.5, 128, 96)
    assert folder["stated"]["by"] == "manifest.json" and folder["stated"]["intrinsics"]["fx"] == 123.0


def test_a_pool_reads_each_render_with_its_own_camera(own_camera, tmp_path):
    pool = tmp_path / "pool"
    pool.mkdir()
    os.symlink(own_camera / "train", pool / "f615")
    write_toy_dataset(pool / "camera", 2, np.random.default_rng(3), size=(128, 96))
    out = tmp_path / "run"
    proc = run_cli("fpc-train", "--config", CPU_SMALL, f"data.train={pool}", f"output_dir={out}", *TINY)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out / "run.json") as f:
        folders = {os.path.basename(r["folder"]): r for r in json.load(f)["intrinsics"]["train"]}
    assert _read_with(folders["f615"])[0] == 123.0 and folders["f615"]["views"] == 4
    assert _read_with(folders["camera"])[0] == 115.5 and folders["camera"]["views"] == 2


def test_a_principal_point_outside_the_image_is_refused(own_camera, tmp_path):
    proc = run_cli("fpc-train", "--config", CPU_SMALL, f"data.train={own_camera / 'train'}",
                   f"output_dir={tmp_path / 'run'}", "data.intrinsics=144,144,1000,60", *TINY)
    assert_one_line_error(proc, str(own_camera / "train"), "144,144,1000,60 at 128x96",
                          "principal point lies outside the image")
    assert not os.path.exists(tmp_path / "run") or not os.listdir(tmp_path / "run")
