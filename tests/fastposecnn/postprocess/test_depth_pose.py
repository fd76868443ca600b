"""RGB-D decoding maths: robust surface depth, surface-to-centre offsets, the refined pose."""

import numpy as np
import pytest

from nocs.pose import rotation_y
from fastposecnn.postprocess.depth_pose import (DepthSettings, depth_pose, mask_depths, refine_with_depth,
                                                robust_surface_depth, surface_to_centre, upsampled_mask)


def test_the_surface_depth_ignores_holes_occluders_edges_and_noise():
    rng = np.random.default_rng(0)
    depth = np.full((60, 80), 2.0, np.float32)               # background 2 m
    mask = np.zeros((60, 80), bool)
    mask[10:50, 20:60] = True
    depth[mask] = 1.0 + rng.normal(0, 0.004, mask.sum())     # the object at 1 m, 4 mm noise
    depth[10:50, 20:30] = 0.6                                # a real thing in front of a quarter
    depth[::3, ::2] = 0                                      # holes
    depth[10, 20:60] = 2.0                                   # a mixed edge row (background)
    values = mask_depths(depth, mask, erode_px=1, min_pixels=12)
    assert values.min() > 0 and values.size < mask.sum()
    z, n = robust_surface_depth(values)
    assert z == pytest.approx(1.0, abs=0.002) and n < values.size
    assert np.isnan(robust_surface_depth(np.zeros(0))[0])


def test_a_face_on_box_surface_lies_half_its_depth_in_front_of_the_centre():
    size = np.array([0.2, 0.1, 0.3])
    ray = np.array([0.0, 0.0, 1.0])
    assert surface_to_centre(np.eye(3), size, ray, "visible-box") == pytest.approx(0.15, abs=1e-9)
    assert surface_to_centre(np.eye(3), size, ray, "half-extent") == pytest.approx(0.15)
    assert surface_to_centre(np.eye(3), size, ray, "none") == 0
    # turned 45 deg about y: a corner faces the camera; the visible faces' median lies between
    # the nearest corner (half-extent) and the centre
    R = rotation_y(np.pi / 4)
    near = surface_to_centre(R, size, ray, "half-extent")
    assert near == pytest.approx(0.5 * (0.2 + 0.3) / np.sqrt(2))
    assert 0 < surface_to_centre(R, size, ray, "visible-box") < near


def test_depth_pose_keeps_the_ray_and_moves_the_centre_behind_the_surface():
    t = np.array([0.1, -0.05, 0.8])
    settings = DepthSettings(offset="visible-box")
    size = np.array([0.1, 0.1, 0.1])
    t_new, s_new = depth_pose(t, np.eye(3), size, 1.0, settings)
    ray = t / np.linalg.norm(t)
    np.testing.assert_allclose(t_new / np.linalg.norm(t_new), ray)
    assert 1.04 < t_new[2] < 1.06 and np.array_equal(s_new, size)
    scaled, s_scaled = depth_pose(t, np.eye(3), size, 1.0, DepthSettings(offset="visible-box", size="scaled"))
    assert s_scaled[0] == pytest.approx(size[0] * scaled[2] / 0.8)
    assert scaled[2] - 1.0 == pytest.approx(surface_to_centre(np.eye(3), s_scaled, ray, "visible-box"), rel=1e-6)
    # the category factor scales the offset (a bowl's inside lies behind its centre: negative)
    bowl = DepthSettings(factors=DepthSettings.factors_of(["BG", "bottle", "bowl"]))
    assert bowl.factor(2) < 0 < bowl.factor(1) and DepthSettings(offset="none", factors=bowl.factors).factor(2) == 1


def test_a_processed_mask_is_upsampled_with_aligned_pixel_centres():
    mask = np.zeros((12, 16), bool)
    mask[3:5, 4:8] = True
    (y1, x1, y2, x2), up = upsampled_mask(mask, (64, 48), pad_px=2)
    assert (y1, x1, y2, x2) == (10, 14, 22, 34)
    rows, cols = np.nonzero(up)
    assert (rows.min() + y1, rows.max() + y1, cols.min() + x1, cols.max() + x1) == (12, 19, 16, 31)
    assert upsampled_mask(np.zeros((12, 16), bool), (64, 48), 2) is None


def test_refine_replaces_translations_where_there_is_depth_and_keeps_the_rest():
    masks = np.zeros((2, 12, 16), bool)
    masks[0, 2:8, 2:8] = True
    masks[1, 2:8, 9:15] = True
    depth = np.zeros((48, 64), np.float32)
    depth[8:32, 8:32] = 1.5                                  # only the first has depth
    R = np.stack([np.eye(3)] * 2)
    t = np.array([[0.0, 0.0, 1.0], [0.2, 0.0, 1.0]])
    RTs = np.tile(np.eye(4), (2, 1, 1))
    RTs[:, :3, 3] = t
    det = {"class_ids": np.array([1, 1]), "translations": t, "rotations": R, "RTs": RTs,
           "sizes_m": np.full((2, 3), 0.1), "masks": masks}
    out = refine_with_depth(det, masks, depth, DepthSettings(offset="none"))
    assert "masks" not in out and out["depth_pixels"][0] > 0 and out["depth_pixels"][1] == 0
    np.testing.assert_allclose(out["translations"][0], [0, 0, 1.5])
    np.testing.assert_allclose(out["RTs"][0, :3, 3], [0, 0, 1.5])
    np.testing.assert_array_equal(out["RTs"][1], RTs[1])
