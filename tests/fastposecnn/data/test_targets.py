"""Dense targets against hand-made scenes: class, quaternion, vectors to the projected centre."""

import numpy as np

from nocs import pose
from nocs.cameras import CAMERA
from fastposecnn.data.targets import build_targets


def _scene():
    K = CAMERA.resized(80, 60).K
    mask = np.full((60, 80), 255, np.uint8)
    mask[10:30, 5:25] = 3       # instance 3: a camera
    mask[35:55, 40:70] = 7      # instance 7: a bottle
    mask[0:5, 70:80] = 9        # a distractor (not in the label)
    R3 = pose.rotation_x(0.4) @ pose.rotation_y(1.0)
    R7 = pose.rotation_z(-0.3)
    t3 = np.linalg.inv(K) @ np.array([14.0, 19.0, 1.0]) * 0.8
    t7 = np.linalg.inv(K) @ np.array([50.0, 44.0, 1.0]) * 1.1
    label = {"class_ids": [3, 1], "instance_ids": [3, 7], "scales": np.array([0.2, 0.3]),
             "rotations": np.stack([R3, R7]), "translations": np.stack([t3, t7]),
             "sizes": np.array([[0.6, 0.5, 0.62], [0.3, 0.9, 0.3]]),
             "handle_visibility": np.array([1, 1]), "symmetry_orders": np.array([1, 0])}
    return mask, label, K


def test_class_and_instance_maps():
    mask, label, K = _scene()
    t = build_targets(mask, label, K)
    assert set(np.unique(t["class_map"])) == {0, 1, 3}
    assert np.all(t["class_map"][mask == 3] == 3) and np.all(t["class_map"][mask == 7] == 1)
    assert np.all(t["class_map"][mask == 9] == 0)  # distractor -> background
    assert np.all(t["instance_map"][mask == 3] == 1) and np.all(t["instance_map"][mask == 7] == 2)
    inst = t["instances"]
    assert list(inst["class_ids"]) == [3, 1]
    assert inst["masks"].shape == (2, 60, 80) and inst["masks"][0].sum() == 400
    assert list(inst["bboxes"][0]) == list(pose.bbox_from_mask(mask == 3))
    assert list(inst["symmetry_orders"]) == [1, 0]


def test_vectors_point_at_projected_centre():
    mask, label, K = _scene()
    t = build_targets(mask, label, K)
    for i, inst_id in enumerate([3, 7]):
        centre = pose.project(K, label["translations"][i][None])[0]
        np.testing.assert_allclose(t["instances"]["centroids_px"][i], centre)
        vs, us = np.nonzero(mask == inst_id)
        d = t["xy"][:, vs, us]
        to = centre[:, None] - np.stack([us, vs])
        norm = np.linalg.norm(to, axis=0)
        far = norm > 1e-6
        np.testing.assert_allclose(np.linalg.norm(d[:, far], axis=0), 1.0, atol=1e-5)
        np.testing.assert_allclose(d[:, far], to[:, far] / norm[far], atol=1e-5)
    assert np.all(t["xy"][:, mask == 255] == 0)


def test_quaternion_depth_size_fields_equal_the_label():
    mask, label, K = _scene()
    t = build_targets(mask, label, K)
    for i, inst_id in enumerate([3, 7]):
        sel = mask == inst_id
        q = pose.quaternion_from_matrix(label["rotations"][i])
        np.testing.assert_allclose(t["quaternion"][:, sel], np.repeat(q[:, None], sel.sum(), 1), atol=1e-6)
        np.testing.assert_allclose(pose.matrix_from_quaternion(t["quaternion"][:, sel][:, 0]),
                                   label["rotations"][i], atol=1e-6)
        np.testing.assert_allclose(t["log_z"][0, sel], np.log(label["translations"][i][2]), rtol=1e-6)
        np.testing.assert_allclose(t["sizes_m"][:, sel][:, 0], label["scales"][i] * label["sizes"][i], rtol=1e-6)
    assert np.all(t["quaternion"][:, mask == 255] == 0) and np.all(t["log_z"][0, mask == 255] == 0)


def test_instance_without_pixels_is_left_out():
    mask, label, K = _scene()
    mask[mask == 7] = 255
    t = build_targets(mask, label, K)
    assert list(t["instances"]["class_ids"]) == [3]
    assert t["instances"]["rotations"].shape == (1, 3, 3)
