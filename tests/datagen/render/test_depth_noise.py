"""output.depth_noise: the sensor model's statistics, grazing-angle holes, and a render with it."""

import numpy as np

from nocs.cameras import CAMERA
from datagen.render.depth_noise import KINECT, sensor_depth
from tests.clitools import run_cli, snapshot


def _plane(z_m, tilt_deg=0.0, size=(160, 120), with_angles=False):
    """Depth of a plane through z_m on the optical axis, its normal turned tilt_deg about the
    camera's y axis (0 where the plane is behind the camera), and the true viewing angles (deg)."""
    K = CAMERA.at_size(*size).K
    v, u = np.mgrid[0:size[1], 0:size[0]].astype(np.float64)
    x, y = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    t = np.deg2rad(tilt_deg)
    denom = 1 + np.tan(t) * x
    depth = np.where(denom > 0.05, z_m / np.maximum(denom, 0.05), 0).astype(np.float32)
    cos = np.abs(np.sin(t) * x + np.cos(t)) / np.sqrt(x ** 2 + y ** 2 + 1)
    return (depth, K, np.rad2deg(np.arccos(cos))) if with_angles else (depth, K)


def test_axial_noise_grows_with_distance_as_nguyen_2012_states():
    rgb = np.full((120, 160, 3), 200, np.uint8)
    for z in (0.8, 2.0):
        depth, _ = _plane(z)
        K = CAMERA.K                                          # 640x480 focal: fine quantisation
        noisy = sensor_depth(depth, rgb, K, np.random.default_rng(0))
        ok = noisy > 0
        sigma = KINECT["sigma_base_m"] + KINECT["sigma_quad_m"] * (z - 0.4) ** 2
        step = z ** 2 / (K[0, 0] * KINECT["baseline_m"]) * KINECT["disparity_step_px"]
        measured = np.std(noisy[ok] - depth[ok])
        assert abs(measured - np.sqrt(sigma ** 2 + step ** 2 / 12)) < 0.25 * sigma, (z, measured, sigma)
        assert 0.005 < 1 - ok.mean() < 0.03                  # random dropout 1 %, no grazing holes


def test_grazing_angles_dark_surfaces_and_edges_make_holes_only_where_asked():
    rng = np.random.default_rng(1)
    rgb = np.full((120, 160, 3), 200, np.uint8)
    steep, K, angle = _plane(1.0, tilt_deg=80, with_angles=True)
    holes = sensor_depth(steep, rgb, K, rng) == 0
    inner = np.zeros_like(holes)
    inner[2:-2, 2:-2] = (steep[2:-2, 2:-2] > 0) & (steep[2:-2, 2:-2] < 2.0)   # away from the horizon
    assert holes[inner & (angle > 81.5)].mean() > 0.9 and holes[inner & (angle < 75)].mean() < 0.1
    flat, K = _plane(1.0)
    dark = rgb.copy()
    dark[:, :80] = 5
    noisy = sensor_depth(flat, dark, K, rng)
    assert (noisy[:, :80] == 0).mean() > 0.6 > 0.05 > (noisy[:, 82:] == 0).mean()
    step = flat.copy()
    step[:, 80:] = 2.0
    where = np.zeros(flat.shape, bool)
    where[:, 80:] = True
    noisy = sensor_depth(step, rgb, K, rng, where=where)
    assert np.array_equal(noisy[:, :80], step[:, :80])      # the real frame's pixels stay as they are
    edge = noisy[1:-1, 80]
    assert 0.3 < (edge == 0).mean() < 0.7 and np.any((edge > 1.1) & (edge < 1.9))


def test_a_render_with_depth_noise_changes_only_its_depth_reproducibly(tmp_path):
    args = ["datagen", "render", "--scenes", 1, "--views-per-scene", 1, "--size", "160x120", "--seed", 3,
            "--workers", 1, "--quiet"]
    for name, extra in (("exact", []), ("noisy", ["output.depth_noise=kinect"]),
                        ("again", ["output.depth_noise=kinect"]), ("off", ["output.depth_noise=null"])):
        proc = run_cli(*args, "--out", tmp_path / name, *extra)
        assert proc.returncode == 0, proc.stderr[-2000:]
    exact, noisy, again = (snapshot(tmp_path / n / "00000") for n in ("exact", "noisy", "again"))
    depth = "0000_depth.png"
    drop = lambda files: {k: v for k, v in files.items() if "json" not in k}   # noqa: E731 (paths named by --out)
    assert exact[depth] != noisy[depth] and drop(noisy) == drop(again)
    assert {k: v for k, v in exact.items() if k != depth and "json" not in k} == \
        {k: v for k, v in noisy.items() if k != depth and "json" not in k}
    assert snapshot(tmp_path / "off" / "00000")[depth] == exact[depth]
