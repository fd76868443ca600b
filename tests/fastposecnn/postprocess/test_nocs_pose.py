"""Poses from a NOCS map (decode.pose_from: nocs): Umeyama + RANSAC against the depth recovers a
known similarity through a 4x-smaller NOCS map and an occluder in front, PnP with the size head's
size recovers a known pose, and a detection whose map explains nothing keeps the heads' pose."""

import numpy as np

from fastposecnn.postprocess.nocs_pose import poses_from_nocs
from nocs.cameras import CAMERA
from nocs.pose import rotation_x, rotation_y

K_IN = CAMERA.K                                   # 640 x 480
R_TRUE = rotation_y(0.6) @ rotation_x(-0.4)
T_TRUE = np.array([0.04, -0.03, 0.7])
S_TRUE = 0.2                                      # box diagonal, metres
RADIUS = 0.07                                     # the object: a sphere about the box centre


def rays_at(uv):
    return np.column_stack([uv, np.ones(len(uv))]) @ np.linalg.inv(K_IN).T


def sphere_depth(uv):
    """z of each pixel ray's first hit of the sphere (0: a miss)."""
    d = rays_at(uv)
    a = (d ** 2).sum(1)
    b = -2 * d @ T_TRUE
    c = T_TRUE @ T_TRUE - RADIUS ** 2
    disc = b ** 2 - 4 * a * c
    lam = np.where(disc > 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 0.0)
    return lam                                    # ray z component is 1: lam is the depth


def scene(w=160, h=120):
    """(mask (1, h, w), nocs_map (3, h, w)) at the processed size, depth (480, 640) at the input's."""
    v, u = np.mgrid[0:h, 0:w]
    uv = np.column_stack([(u.ravel() + 0.5) * 640 / w - 0.5, (v.ravel() + 0.5) * 480 / h - 0.5])
    z = sphere_depth(uv)
    p = rays_at(uv) * z[:, None]
    nocs = (p - T_TRUE) @ R_TRUE / S_TRUE + 0.5
    mask = (z > 0).reshape(h, w)
    nocs_map = np.where(mask[None], nocs.T.reshape(3, h, w), 0.0)
    V, U = np.mgrid[0:480, 0:640]
    depth = sphere_depth(np.column_stack([U.ravel(), V.ravel()]).astype(float)).reshape(480, 640)
    return mask[None], nocs_map, depth


def heads_detection(size_m):
    """One detection with a wrong pose from the heads (what the fit must replace)."""
    R, t = np.eye(3), np.array([0.0, 0.0, 1.0])
    RT = np.eye(4)
    RT[:3, :3], RT[:3, 3] = R * np.linalg.norm(size_m), t
    return {"class_ids": np.array([3]), "scores": np.array([0.9]), "rotations": R[None], "translations": t[None],
            "sizes_m": np.asarray(size_m, float)[None], "extents": (np.asarray(size_m) / np.linalg.norm(size_m))[None],
            "RTs": RT[None]}


def angle_deg(R1, R2):
    return np.degrees(np.arccos(np.clip((np.trace(R1 @ R2.T) - 1) / 2, -1, 1)))


def test_rgbd_similarity_through_an_occluder():
    mask, nocs_map, depth = scene()
    assert mask.sum() > 200
    occluded = depth.copy()
    rows, cols = np.nonzero(depth > 0)
    cut = cols < np.percentile(cols, 25)           # a quarter of the object behind a thing in front
    occluded[rows[cut], cols[cut]] = 0.45
    size_head = np.array([0.1, 0.1, 0.1])          # wrong by 40 %; the fit's scale replaces it
    out = poses_from_nocs(heads_detection(size_head), mask, nocs_map, K_IN, (640, 480), occluded,
                          np.random.default_rng(0))
    assert out["nocs_pose"].tolist() == [True] and "masks" not in out and "nocs_map" not in out
    assert angle_deg(out["rotations"][0], R_TRUE) < 2.0       # the identity of the heads: 41 degrees off
    assert np.linalg.norm(out["translations"][0] - T_TRUE) < 0.003
    scale = np.linalg.norm(out["RTs"][0, :3, :3], axis=0)
    assert np.allclose(scale, S_TRUE, rtol=0.02)
    assert np.allclose(np.linalg.norm(out["sizes_m"][0]), S_TRUE, rtol=0.02)
    assert np.isclose(np.linalg.norm(out["extents"][0]), 1.0)
    assert np.allclose(out["RTs"][0, :3, 3], out["translations"][0])


def test_rgb_pnp_with_the_size_heads_size():
    mask, nocs_map, _ = scene()
    size_head = S_TRUE * np.array([0.6, 0.6, 0.529])   # the true diagonal, the head's extents
    det = heads_detection(size_head)
    out = poses_from_nocs(det, mask, nocs_map, K_IN, (640, 480), None, np.random.default_rng(0))
    assert out["nocs_pose"].tolist() == [True]
    assert angle_deg(out["rotations"][0], R_TRUE) < 1.0
    assert np.linalg.norm(out["translations"][0] - T_TRUE) < 0.005
    assert np.array_equal(out["sizes_m"], det["sizes_m"]) and np.array_equal(out["extents"], det["extents"])
    assert np.allclose(out["RTs"][0, :3, :3], out["rotations"][0] * np.linalg.norm(size_head))


def test_a_map_that_explains_nothing_keeps_the_heads_pose():
    mask, nocs_map, depth = scene()
    noise = np.random.default_rng(3).random(nocs_map.shape) * mask
    det = heads_detection([0.1, 0.1, 0.1])
    for d in (depth, None):
        out = poses_from_nocs(det, mask, noise, K_IN, (640, 480), d, np.random.default_rng(0))
        assert out["nocs_pose"].tolist() == [False]
        for key in ("rotations", "translations", "sizes_m", "extents", "RTs"):
            assert np.array_equal(out[key], det[key]), key
    few = np.zeros_like(mask)
    few[0, 60, 80:85] = True                       # fewer pixels than a fit needs
    out = poses_from_nocs(det, few, nocs_map, K_IN, (640, 480), depth, np.random.default_rng(0))
    assert out["nocs_pose"].tolist() == [False]
