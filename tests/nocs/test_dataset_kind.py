"""The one rule of what a dataset folder is: own renders, a split of the NOCS release, or other."""

import os

import numpy as np

from nocs.dataset_kind import dataset_kind, dataset_parts, dataset_record, kind_test_set, sources_text
from fastposecnn.testing.toy_views import write_toy_dataset


def _views(folder, names=("0000", "0001")):
    os.makedirs(folder, exist_ok=True)
    for n in names:
        open(os.path.join(folder, f"{n}_color.png"), "wb").close()


def test_the_release_folders_are_named_by_layout_path_and_intrinsics(tmp_path):
    for split in ("train", "test"):
        _views(tmp_path / "Real" / split / "scene_1")
    _views(tmp_path / "CAMERA" / "val" / "00000")
    _views(tmp_path / "camera_train" / "00001")
    assert dataset_kind(tmp_path / "Real" / "test") == "REAL test"
    assert dataset_kind(tmp_path / "Real" / "test" / "scene_1") == "REAL test"
    assert dataset_kind(tmp_path / "Real" / "train") == "REAL train"
    assert dataset_kind(tmp_path / "CAMERA" / "val") == "CAMERA val"
    assert dataset_kind(tmp_path / "camera_train") == "CAMERA train"
    assert kind_test_set("REAL test") == "REAL275" and kind_test_set("CAMERA val") == "CAMERA25"
    assert kind_test_set("REAL train") == "other"
    # REAL's layout with another camera's intrinsics is not REAL275
    (tmp_path / "Real" / "test" / "intrinsics.txt").write_text("577.5 577.5 319.5 239.5")
    assert dataset_kind(tmp_path / "Real" / "test") == "other"
    # a folder of pictures is other
    _views(tmp_path / "photos")
    assert dataset_kind(tmp_path / "photos") == "other"


def test_renders_are_known_by_their_manifest_and_a_pool_by_its_parts(tmp_path):
    write_toy_dataset(tmp_path / "render", 2, np.random.default_rng(0))
    assert dataset_kind(tmp_path / "render") == "renders"
    assert kind_test_set("renders") == "own renders"
    record = dataset_record(tmp_path / "render", 2)
    assert record == {"path": str(tmp_path / "render"), "kind": "renders", "test_set": "own renders",
                      "views": 2}
    _views(tmp_path / "CAMERA" / "train" / "00000")
    _views(tmp_path / "Real" / "train" / "scene_2")
    pool = tmp_path / "pool"
    pool.mkdir()
    os.symlink(tmp_path / "CAMERA" / "train", pool / "camera_train")
    os.symlink(tmp_path / "Real" / "train", pool / "real_train")
    parts = dataset_parts(pool)
    assert [p["kind"] for p in parts] == ["CAMERA train", "REAL train"]
    assert sources_text([p["kind"] for p in parts]) == "CAMERA+REAL"
    assert dataset_parts(tmp_path / "render") == [{"path": str(tmp_path / "render"), "kind": "renders"}]
    assert sources_text(["renders"]) == "own renders"
