import numpy as np
from scipy.spatial.transform import Rotation

from nocs import pose
from nocs.cameras import CAMERA


def test_quaternion_round_trip_matches_scipy():
    rng = np.random.default_rng(0)
    R = Rotation.random(200, random_state=1).as_matrix()
    q = pose.quaternion_from_matrix(R)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1, atol=1e-12)
    np.testing.assert_allclose(pose.matrix_from_quaternion(q), R, atol=1e-9)
    xyzw = Rotation.from_matrix(R).as_quat()
    ref = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], 1)
    ref = np.where(ref[:, :1] < 0, -ref, ref)
    np.testing.assert_allclose(q, ref, atol=1e-9)
    assert rng is not None


def test_nocs_camera_round_trip_and_RT():
    rng = np.random.default_rng(1)
    R = Rotation.random(random_state=2).as_matrix()
    t = np.array([0.1, -0.05, 0.9])
    s = 0.23
    nocs = rng.random((50, 3))
    p = pose.nocs_to_camera(nocs, s, R, t)
    np.testing.assert_allclose(pose.camera_to_nocs(p, s, R, t), nocs, atol=1e-12)
    RT = pose.make_RT(s, R, t)
    ph = np.c_[nocs - 0.5, np.ones(50)] @ RT.T
    np.testing.assert_allclose(ph[:, :3], p, atol=1e-12)
    s2, R2, t2 = pose.split_RT(RT)
    np.testing.assert_allclose([s2], [s]); np.testing.assert_allclose(R2, R, atol=1e-12)


def test_project_backproject_pixel_centres_at_integers():
    K = CAMERA.K
    depth = np.full((480, 640), 2.0)
    pts = pose.backproject(K, depth)
    np.testing.assert_allclose(pts[239, 319], [-1 / 577.5, -1 / 577.5, 2.0], atol=1e-12)  # half a px
    uv = pose.project(K, pts[[10, 200], [30, 600]])
    np.testing.assert_allclose(uv, [[30, 10], [600, 200]], atol=1e-9)


def test_box_corners_and_bbox_from_mask():
    c = pose.box_corners([1.0, 2.0, 3.0])
    np.testing.assert_allclose(c.max(0), [0.5, 1.0, 1.5]); assert len(np.unique(c, axis=0)) == 8
    m = np.zeros((10, 12), bool); m[2:5, 3:9] = True
    assert pose.bbox_from_mask(m).tolist() == [2, 3, 5, 9]
    assert pose.bbox_from_mask(np.zeros((4, 4), bool)).tolist() == [0, 0, 0, 0]


def test_resized_intrinsics_keep_integer_centres():
    half = CAMERA.resized(320, 240)
    assert (half.fx, half.cx, half.cy) == (288.75, 159.5, 119.5)


def test_umeyama_recovers_a_similarity_exactly():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(50, 3))
    R, T = pose.rotation_y(0.7) @ pose.rotation_x(-0.9), np.array([0.05, -0.02, 0.8])
    s, R_fit, t = pose.umeyama_similarity(src, 0.3 * src @ R.T + T)
    assert np.isclose(s, 0.3) and np.allclose(R_fit, R) and np.allclose(t, T)
    assert np.isclose(np.linalg.det(R_fit), 1)
