"""A view's label (nocs.label_io): class ids are the table's 1..K (0 is the background, never an
instance), and an instance the mask shows lies in front of the camera (t_z > 0)."""

import os

import numpy as np
import pytest

from clitools import run_cli
from fastposecnn.testing.toy_views import write_toy_dataset
from nocs import categories
from nocs.dataset_io import MetaLine, format_meta
from nocs.errors import DataError
from nocs.label_io import load_label, load_view_label, save_label


def _label(class_ids, tz=(0.8, 1.0)):
    n = len(class_ids)
    return {"class_ids": list(class_ids), "instance_ids": [1, 2][:n],
            "bboxes": np.array([[0, 0, 4, 4], [4, 4, 8, 8]][:n]), "scales": np.full(n, 0.2),
            "rotations": np.stack([np.eye(3)] * n), "model_list": ["a", "b"][:n],
            "translations": np.array([[0.0, 0.0, z] for z in tz[:n]]), "sizes": np.full((n, 3), 0.5)}


def _mask(*visible):
    """(8, 8) uint8 mask showing instances 1 (top left) and 2 (bottom right) where named."""
    mask = np.full((8, 8), 255, np.uint8)
    for inst in visible:
        lo = 4 * (inst - 1)
        mask[lo:lo + 4, lo:lo + 4] = inst
    return mask


@pytest.mark.parametrize("table", [categories.NOCS, categories.table_from_entries(
    [{"name": "box", "symmetry": "none"}, {"name": "cup", "symmetry": "continuous"}], "t.yaml")])
def test_class_ids_are_the_tables_one_to_k_and_zero_is_refused(tmp_path, table):
    path = str(tmp_path / "0000_label.pkl")
    K = table.num_classes
    save_label(path, _label([1, K]))
    assert load_label(path, table)["class_ids"] == [1, K]
    for bad in (0, K + 1, -1):
        save_label(path, _label([1, bad]))
        with pytest.raises(DataError, match=f"0000_label.pkl: unknown class id {bad} "
                                            rf"\(the category table has 1..{K}\)"):
            load_label(path, table)


@pytest.mark.parametrize("tz", [0.0, -0.5, -1e-6])
def test_a_visible_instance_behind_or_at_the_camera_is_refused(tmp_path, tz):
    prefix = str(tmp_path / "0000")
    save_label(prefix + "_label.pkl", _label([1, 3], tz=(0.8, tz)))
    with pytest.raises(DataError, match="0000_label.pkl: an instance visible in the mask has t_z <= 0"):
        load_view_label(prefix, _mask(1, 2))
    # hidden in the mask (a label may list it; only visible instances are used), it is accepted
    label = load_view_label(prefix, _mask(1))
    assert label["translations"][:, 2].tolist() == pytest.approx([0.8, tz])


def test_instances_in_front_of_the_camera_are_accepted(tmp_path):
    prefix = str(tmp_path / "0000")
    save_label(prefix + "_label.pkl", _label([1, 3], tz=(1e-3, 2.0)))
    assert load_view_label(prefix, _mask(1, 2))["class_ids"] == [1, 3]


def test_datagen_verify_fails_a_view_whose_label_has_class_id_zero(tmp_path):
    prefixes = write_toy_dataset(str(tmp_path / "data"), 1, np.random.default_rng(0))
    label = load_label(prefixes[0] + "_label.pkl")
    with open(prefixes[0] + "_meta.txt", "w") as f:
        f.write(format_meta([MetaLine(i, c, m) for i, c, m in
                             zip(label["instance_ids"], label["class_ids"], label["model_list"])]))
    label["class_ids"][0] = 0
    save_label(prefixes[0] + "_label.pkl", label)
    os.remove(tmp_path / "data" / "manifest.json")      # the toy views' note is no render manifest
    proc = run_cli("datagen", "verify", tmp_path / "data")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "1 views, FAILED" in proc.stdout
    assert "00000/0000: files: " in proc.stdout and "0000_label.pkl: unknown class id 0 " in proc.stdout
