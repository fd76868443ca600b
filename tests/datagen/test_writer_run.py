"""The writer and the run driver: layout, determinism across workers and shards, atomicity, resume."""

import copy
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from scipy.spatial import cKDTree

from clitools import tree_digest
from datagen.output import writer
from datagen.config import DEFAULTS
from datagen.run import render_dataset, shard_indices
from datagen.tools.verify import verify_dataset
from nocs.dataset_io import read_coord, read_depth, read_mask, read_meta
from nocs.errors import DataError
from nocs.label_io import load_label, save_label
from nocs.output_folder import RUN_MARKER, run_command_of
from nocs.pose import make_RT

KINDS = ("color.png", "mask.png", "coord.png", "depth.png", "meta.txt", "label.pkl")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """3 scenes x 3 views at 160x120 rendered by one worker (the reference tree)."""
    cfg = copy.deepcopy(DEFAULTS)
    cfg["image"]["width"], cfg["image"]["height"] = 160, 120
    cfg["scene"]["views"], cfg["seed"] = 3, 7
    out = tmp_path_factory.mktemp("ref") / "train"
    render_dataset(cfg, str(out), 3, workers=1, progress=False)
    return cfg, out


def test_layout_labels_and_manifest(reference):
    cfg, out = reference
    assert sorted(os.listdir(out)) == [RUN_MARKER, "00000", "00001", "00002", "manifest.json", "obj_models"]
    assert run_command_of(out) == "datagen render"
    for scene in ("00000", "00001", "00002"):
        names = sorted(os.listdir(out / scene))
        assert names == sorted([f"{v:04d}_{k}" for v in range(3) for k in KINDS] + ["files.json", "scene.json"])
    prefix = str(out / "00001" / "0002")
    label, meta, mask = load_label(prefix + "_label.pkl"), read_meta(prefix + "_meta.txt"), read_mask(prefix + "_mask.png")
    assert mask.shape == (120, 160) and read_depth(prefix + "_depth.png").dtype == np.uint16
    for key in ("class_ids", "instance_ids", "bboxes", "scales", "rotations", "translations",
                "model_list", "sizes", "handle_visibility", "symmetry_axes", "symmetry_orders"):
        assert key in label
    assert label["rotations"].dtype == np.float32 and label["bboxes"].shape == (len(label["class_ids"]), 4)
    np.testing.assert_allclose(np.linalg.norm(label["sizes"], axis=1), 1, atol=1e-5)
    assert {m.inst_id for m in meta if m.class_id > 0} == set(label["instance_ids"])
    np.testing.assert_array_equal(label["size"], label["sizes"])           # SPD's keys
    for i in range(len(label["class_ids"])):
        np.testing.assert_allclose(label["poses"][i], make_RT(label["scales"][i], label["rotations"][i],
                                                              label["translations"][i]), atol=1e-6)
    manifest = json.load(open(out / "manifest.json"))
    assert manifest["seed"] == 7 and manifest["intrinsics"]["width"] == 160
    assert manifest["obj_models"] == "obj_models/train" and manifest["backgrounds"] == "images"
    assert [c["name"] for c in manifest["categories"]] == ["bottle", "bowl", "camera", "can", "laptop", "mug"]
    assert manifest["config"]["scene"]["views"] == 3


def test_labels_agree_with_pixels_and_the_check_catches_a_wrong_pose(reference, tmp_path):
    cfg, out = reference
    report = verify_dataset(str(out), progress=False)
    assert report.ok, report.to_text()
    assert report.views == 9
    # Move one object's translation by 1 cm: the back-projection check must fail on that view.
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    label_path = bad / "00000" / "0001_label.pkl"
    label = load_label(str(label_path))
    label["translations"][0] += np.float32([0.01, 0, 0])
    save_label(str(label_path), label)
    report = verify_dataset(str(bad), progress=False)
    assert not report.ok and report.failures["nocs_depth"] == 1


def test_same_bytes_whatever_the_workers_and_shards(reference, tmp_path):
    cfg, out = reference
    two = tmp_path / "two" / "train"       # the split's name names obj_models/<subset>
    render_dataset(cfg, str(two), 3, workers=2, progress=False)
    sharded = tmp_path / "sharded" / "train"
    render_dataset(cfg, str(sharded), 3, shard=1, n_shards=2, progress=False)
    render_dataset(cfg, str(sharded), 3, shard=0, n_shards=2, progress=False)
    ref = tree_digest(out)
    assert tree_digest(two) == ref
    assert tree_digest(sharded) == ref


def test_shard_indices_split_the_range():
    blocks = [shard_indices(10, i, 3) for i in range(3)]
    assert blocks == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    with pytest.raises(ValueError):
        shard_indices(10, 3, 3)


def test_a_failing_scene_leaves_nothing_half_written(reference, tmp_path, monkeypatch):
    cfg, _ = reference
    calls = {"n": 0}
    real = writer.view_files

    def failing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("disk full")
        return real(*args, **kwargs)

    monkeypatch.setattr("datagen.worker.view_files", failing)
    out = tmp_path / "x"
    with pytest.raises(RuntimeError):
        render_dataset(cfg, str(out), 1, progress=False)
    # no scene folder, no temporary; the models (written first, each file atomically) are whole
    assert sorted(os.listdir(out)) == [RUN_MARKER, "manifest.json", "obj_models"]
    for bbox in (out / "obj_models").rglob("bbox.txt"):
        assert np.loadtxt(bbox).shape == (2, 3) and (bbox.parent / "model.obj").is_file()
    assert not [p for p in out.rglob(".tmp-*")]


def test_other_settings_in_the_same_folder_are_refused(reference, tmp_path):
    cfg, out = reference
    other = copy.deepcopy(cfg)
    other["seed"] = 8
    with pytest.raises(DataError, match="manifest.json.*seed"):
        render_dataset(other, str(out), 3, progress=False)


def test_killed_run_resumes_to_identical_output(reference, tmp_path):
    cfg, out = reference
    dest = tmp_path / "killed" / "train"
    cmd = [sys.executable, "-m", "datagen.cli", "render", "--scenes", "3", "--out", str(dest),
           "--size", "160x120", "--views-per-scene", "3", "--seed", "7", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "PYOPENGL_PLATFORM": "egl"})
    deadline = time.time() + 120
    while time.time() < deadline and not (dest / "00000").is_dir():
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = [d for d in os.listdir(dest) if d.isdigit()] if dest.exists() else []
    assert len(done) < 3, "the run finished before it could be killed"
    subprocess.run(cmd, check=True, env={**os.environ, "PYOPENGL_PLATFORM": "egl"})
    assert not [d for d in os.listdir(dest) if d.startswith(".tmp-")]
    assert tree_digest(dest) == tree_digest(out)


def test_stale_temporaries_of_other_shards_are_kept(tmp_path):
    (tmp_path / ".tmp-00001-abc").mkdir()
    (tmp_path / ".tmp-00005-def").mkdir()
    writer.remove_stale_temporaries(str(tmp_path), [0, 1, 2])
    assert os.listdir(tmp_path) == [".tmp-00005-def"]


def test_meta_lines_hold_every_instance_in_every_view(reference, tmp_path):
    """NOCS's loader reads sizes by inst_id - 1 in meta-line order: ids 1..N, every view, hidden or not."""
    cfg, _ = reference
    close = copy.deepcopy(cfg)                # cameras close to crowded tables: some objects leave the view
    close["camera"]["distance_m"], close["scene"]["objects"] = [0.3, 0.4], [6, 6]
    out = tmp_path / "close" / "train"
    render_dataset(close, str(out), 3, progress=False)
    hidden_seen = 0
    for scene in ("00000", "00001", "00002"):
        record = json.load(open(out / scene / "scene.json"))
        ids = [o["inst_id"] for o in record["objects"]]
        assert ids == list(range(1, len(ids) + 1))
        for v in range(3):
            prefix = str(out / scene / f"{v:04d}")
            meta = read_meta(prefix + "_meta.txt")
            assert [m.inst_id for m in meta] == ids
            assert [m.class_id for m in meta] == [o["class_id"] for o in record["objects"]]
            shown = set(np.unique(read_mask(prefix + "_mask.png")).tolist()) - {255}
            label = load_label(prefix + "_label.pkl")
            assert set(label["instance_ids"]) == {i for i in shown if meta[i - 1].class_id > 0}
            hidden_seen += len(ids) - len(shown)
    assert hidden_seen > 0, "no view hides an instance: the test shows nothing"


def test_models_are_written_where_nocs_and_spd_read_them(reference):
    """For every meta line, OBJ_MODEL_DIR/<subset>/<synset>/<model_id>/bbox.txt holds [max; min]
    whose difference is the label's size, and model.obj is the NOCS-frame model with z negated."""
    _, out = reference
    models = out / "obj_models" / "train"
    prefix = str(out / "00001" / "0000")
    meta = open(prefix + "_meta.txt").read().splitlines()
    label = load_label(prefix + "_label.pkl")
    coord, mask = read_coord(prefix + "_coord.png"), read_mask(prefix + "_mask.png")
    scale_factor = []
    for line in meta:                      # NOCS's process_data, written from its description
        words = line.split(" ")
        assert len(words) == 4
        bbox = np.loadtxt(models / words[2] / words[3] / "bbox.txt")
        assert bbox.shape == (2, 3) and np.all(bbox[0] > bbox[1])
        scale_factor.append(bbox[0] - bbox[1])
    for i, inst in enumerate(label["instance_ids"]):
        np.testing.assert_allclose(scale_factor[inst - 1], label["sizes"][i], atol=1e-7)
        words = meta[inst - 1].split(" ")
        vertices = np.array([[float(x) for x in l.split(" ")[1:4]] for l in
                             open(models / words[2] / words[3] / "model.obj") if l.startswith("v ")])
        vertices[:, 2] = -vertices[:, 2]   # NOCS's load_mesh(flip=True) / SPD's * [1, 1, -1]
        np.testing.assert_allclose(vertices.max(0) - vertices.min(0), label["sizes"][i], atol=2e-6)
        points = coord[mask == inst] - 0.5  # the NOCS map lies on the (flipped back) model
        near = cKDTree(vertices).query(points)[0]
        assert np.median(near) < 0.03
    files = sorted(p.relative_to(models).as_posix() for p in models.rglob("*") if p.is_file())
    assert len(files) == 2 * len({tuple(l.split(" ")[2:4]) for s in ("00000", "00001", "00002")
                                  for v in range(3) for l in open(out / s / f"{v:04d}_meta.txt")})
