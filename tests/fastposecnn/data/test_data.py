"""The dataset reader: resize with intrinsics, augmentation, collate, bad views, real-data labels."""

import os
import pickle

import numpy as np
import pytest
import torch

from nocs import dataset_io, pose
from nocs.cameras import CAMERA
from nocs.errors import DataError
from fastposecnn.data import NocsViews, collate
from fastposecnn.data.augment import photometric
from nocs.label_io import sizes_from_coord
from fastposecnn.testing.toy_views import write_toy_dataset


@pytest.fixture(scope="module")
def toy_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy")
    write_toy_dataset(root, 6, np.random.default_rng(0), size=(160, 120))
    return str(root)


def test_resize_scales_intrinsics_and_targets(toy_root):
    full = NocsViews(toy_root)
    half = NocsViews(toy_root, size=(80, 60))
    a, b = full[0], half[0]
    assert a["image"].shape == (120, 160, 3) and b["image"].shape == (60, 80, 3)
    assert a["image"].dtype == torch.uint8
    np.testing.assert_allclose(b["K"].numpy(), CAMERA.resized(80, 60).K, rtol=1e-6)
    centre = pose.project(b["K"].numpy().astype(float), b["instances"]["translations_m"].numpy())
    np.testing.assert_allclose(b["instances"]["centroids_px"].numpy(), centre, atol=1e-6)
    assert np.allclose(centre, (a["instances"]["centroids_px"].numpy() + 0.5) / 2 - 0.5, atol=1e-6)
    assert b["class_map"].shape == (60, 80)


def test_augmentation_changes_pixels_only_and_is_seeded(toy_root):
    plain = NocsViews(toy_root, size=(80, 60))
    aug = NocsViews(toy_root, size=(80, 60), augment={}, seed=3)
    a, b = plain[1], aug[1]
    assert not torch.equal(a["image"], b["image"])
    for key in ("class_map", "quaternion", "xy", "log_z", "sizes_m", "K"):
        assert torch.equal(a[key], b[key])
    assert torch.equal(aug[1]["image"], b["image"])  # same seed, epoch, index -> same draw
    aug.set_epoch(1)
    assert not torch.equal(aug[1]["image"], b["image"])


def test_random_crop_moves_the_principal_point_and_keeps_targets_consistent(toy_root):
    whole = NocsViews(toy_root, size=(160, 120))
    crop = NocsViews(toy_root, size=(160, 120), crop=(96, 72), seed=5)
    a, c = whole[2], crop[2]
    assert c["image"].shape == (72, 96, 3) and c["class_map"].shape == (72, 96)
    dx = float(a["K"][0, 2] - c["K"][0, 2])
    dy = float(a["K"][1, 2] - c["K"][1, 2])
    x0, y0 = int(round(dx)), int(round(dy))
    assert dx == x0 and dy == y0 and 0 <= x0 <= 64 and 0 <= y0 <= 48
    assert torch.equal(c["image"], a["image"][y0:y0 + 72, x0:x0 + 96])
    assert torch.equal(c["class_map"], a["class_map"][y0:y0 + 72, x0:x0 + 96])
    # the projected centres follow the crop (targets built with the cropped intrinsics)
    kept = [i for i, t in enumerate(a["instances"]["translations_m"].tolist())
            if t in c["instances"]["translations_m"].tolist()]
    assert kept
    for i in kept:
        j = c["instances"]["translations_m"].tolist().index(a["instances"]["translations_m"][i].tolist())
        np.testing.assert_allclose(c["instances"]["centroids_px"][j].numpy(),
                                   a["instances"]["centroids_px"][i].numpy() - [x0, y0], atol=1e-4)
    crop.set_epoch(1)
    assert not torch.equal(crop[2]["K"], c["K"]) or not torch.equal(crop[2]["image"], c["image"])


def test_photometric_keeps_shape_and_dtype():
    rgb = np.random.default_rng(0).integers(0, 255, (20, 30, 3)).astype(np.uint8)
    out = photometric(rgb, np.random.default_rng(1), {"blur_prob": 1.0, "noise_prob": 1.0})
    assert out.shape == rgb.shape and out.dtype == np.uint8 and not np.array_equal(out, rgb)


def test_collate_variable_instances_and_bad_views(toy_root):
    ds = NocsViews(toy_root, size=(80, 60))
    batch = collate([ds[0], ds[1], {"bad": ("x_color.png", "unreadable image"), "path": "x"}])
    assert batch["image"].shape == (2, 60, 80, 3) and batch["K"].shape == (2, 3, 3)
    assert len(batch["instances"]) == 2 and batch["bad"] == [("x_color.png", "unreadable image")]
    empty = collate([{"bad": ("y", "z"), "path": "y"}])
    assert empty["image"] is None and empty["views"] == []


def test_corrupt_file_is_reported_by_path(tmp_path):
    prefixes = write_toy_dataset(tmp_path, 2, np.random.default_rng(1), size=(64, 48))
    with open(prefixes[1] + "_color.png", "wb") as f:
        f.write(b"not a png")
    sample = NocsViews(tmp_path)[1]
    assert sample["bad"] == (prefixes[1] + "_color.png", "unreadable image (not a PNG, JPEG, BMP or WebP file)")


def test_missing_label_names_the_needed_files(tmp_path):
    prefixes = write_toy_dataset(tmp_path, 3, np.random.default_rng(2), size=(64, 48))
    os.remove(prefixes[0] + "_label.pkl")
    with open(prefixes[0] + "_meta.txt", "w") as f:
        f.write("1 1 02876657 abc\n")
    with pytest.raises(DataError) as err:
        NocsViews(tmp_path)
    assert err.value.path == prefixes[0] + "_label.pkl"
    assert "_label.pkl" in err.value.problem and "_meta.txt" in err.value.problem
    ds = NocsViews(tmp_path, skip_bad=True)
    assert len(ds) == 2 and [p for p, _ in ds.skipped] == [prefixes[0] + "_label.pkl"]
    for p in prefixes[1:]:
        os.remove(p + "_label.pkl")
    with pytest.raises(DataError, match="no usable views"):
        NocsViews(tmp_path, skip_bad=True)


def test_real_style_view_three_channel_mask_and_label_without_sizes(tmp_path):
    """REAL275-like view: 3-channel mask, REAL meta line, label without `sizes` (estimated
    from the NOCS map)."""
    prefixes = write_toy_dataset(tmp_path, 1, np.random.default_rng(3), size=(64, 48), n_objects=(1, 1))
    p = prefixes[0]
    mask = dataset_io.read_mask(p + "_mask.png")
    import cv2
    cv2.imwrite(p + "_mask.png", np.stack([np.zeros_like(mask), np.zeros_like(mask), mask], -1))
    with open(p + "_label.pkl", "rb") as f:
        label = pickle.load(f)
    true_sizes = label.pop("sizes")
    with open(p + "_label.pkl", "wb") as f:
        pickle.dump(label, f)
    with open(p + "_meta.txt", "w") as f:
        f.write("1 %d bottle_red\n" % label["class_ids"][0])
    bad = NocsViews(tmp_path)[0]["bad"]
    assert bad[0] == p + "_label.pkl" and "sizes" in bad[1] and "_coord.png" in bad[1]
    coord = np.zeros(mask.shape + (3,), np.float32)
    sel = mask == label["instance_ids"][0]
    vs, us = np.nonzero(sel)
    # a NOCS map spanning the box: corners of the extents reached at the mask's extremes
    ext = true_sizes[0]
    coord[sel] = 0.5 + np.stack([(us - us.mean()) / np.ptp(us), (vs - vs.mean()) / np.ptp(vs),
                                 np.zeros(len(us))], 1) * ext * 0.999 + np.array([0, 0, ext[2] / 2])
    with open(p + "_coord.png", "wb") as f:
        f.write(dataset_io.encode_coord(coord))
    sample = NocsViews(tmp_path)[0]
    assert "bad" not in sample and int(sample["class_map"].max()) == label["class_ids"][0]
    est = sample["instances"]["extents"].numpy()[0]
    assert abs(np.linalg.norm(est) - 1) < 1e-6


def test_sizes_from_coord_unit_diagonal():
    coord = np.zeros((4, 4, 3), np.float32)
    mask = np.full((4, 4), 255, np.uint8)
    mask[1:3, 1:3] = 1
    coord[1, 1] = [0.2, 0.1, 0.45]
    coord[2, 2] = [0.8, 0.9, 0.55]
    est = sizes_from_coord(coord, mask, [1])[0]
    np.testing.assert_allclose(est, np.array([0.6, 0.8, 0.1]) / np.linalg.norm([0.6, 0.8, 0.1]), rtol=1e-4)


def test_zoom_is_a_longer_focal_length_and_a_window_of_the_training_size(toy_root):
    plain = NocsViews(toy_root, size=(80, 60))
    zoom = NocsViews(toy_root, size=(80, 60), zoom=(1.3, 1.6), seed=7)
    scales = []
    for i in range(len(zoom)):
        a, z = plain[i], zoom[i]
        assert z["image"].shape == (60, 80, 3) and z["class_map"].shape == (60, 80)
        scale = float(z["K"][0, 0] / a["K"][0, 0])
        assert 1.29 < scale < 1.61 and abs(float(z["K"][1, 1] / a["K"][1, 1]) - scale) < 0.02
        scales.append(scale)
        K = z["K"].numpy().astype(float)       # labels follow: centres project with the new K
        centre = pose.project(K, z["instances"]["translations_m"].numpy())
        np.testing.assert_allclose(z["instances"]["centroids_px"].numpy(), centre, atol=1e-4)
        inside = (centre[:, 0] >= 0) & (centre[:, 0] < 80) & (centre[:, 1] >= 0) & (centre[:, 1] < 60)
        for u, v in centre[inside]:                                  # on an object (its own or an occluder)
            assert int(z["class_map"][int(round(v)), int(round(u))]) != 0
    assert len(set(round(s, 3) for s in scales)) > 1                                # a draw per view
    assert torch.equal(zoom[0]["K"], zoom[0]["K"])                                  # seeded


def test_a_pool_of_linked_renders_keeps_each_render_s_camera(tmp_path):
    """data.train may be a folder linking renders of several cameras: each view is read with the
    intrinsics of its own render's manifest (K, targets), not with one for the whole pool."""
    from nocs.cameras import Intrinsics
    wide = Intrinsics(430.0, 430.0, 319.5, 239.5, 640, 480)
    write_toy_dataset(tmp_path / "renders" / "camera", 2, np.random.default_rng(1), size=(160, 120))
    write_toy_dataset(tmp_path / "renders" / "wide", 2, np.random.default_rng(2), size=(160, 120),
                      intrinsics=wide)
    pool = tmp_path / "pool"
    pool.mkdir()
    for name in ("camera", "wide"):
        os.symlink(tmp_path / "renders" / name, pool / name)
    views = NocsViews(pool, size=(160, 120))
    fx = {os.path.basename(os.path.dirname(os.path.dirname(p))): float(views[i]["K"][0, 0])
          for i, p in enumerate(views.prefixes)}
    assert fx == pytest.approx({"camera": CAMERA.resized(160, 120).fx, "wide": 430.0 / 4})
    sample = views[views.prefixes.index(next(p for p in views.prefixes if "/wide/" in p))]
    centre = pose.project(sample["K"].numpy().astype(float), sample["instances"]["translations_m"].numpy())
    np.testing.assert_allclose(sample["instances"]["centroids_px"].numpy(), centre, atol=1e-6)
    forced = NocsViews(pool, size=(160, 120), intrinsics="camera")  # a given rule applies to all
    assert [float(forced[i]["K"][0, 0]) for i in range(len(forced))] == pytest.approx([CAMERA.resized(160, 120).fx] * 4)
