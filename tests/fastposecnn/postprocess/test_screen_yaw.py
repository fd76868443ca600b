"""A laptop's yaw from its screen's depth points (decode setting laptop_yaw): the hinge from the
table's and the screen's normals, the screen's side from where its points lie; what is left
alone; and through fpc-infer --depth, the setting's default, its record and its effect."""

import json
import os

import numpy as np
import pytest

from nocs.categories import NOCS
from nocs.pose import rotation_y
from nocs.results_io import load_result
from fastposecnn.postprocess.screen_yaw import apply_screen_yaw, screen_rotation
from tests.clitools import rendered, run_cli

NORMAL = np.array([0.0, -np.cos(np.deg2rad(50)), -np.sin(np.deg2rad(50))])   # a table seen from 50° up
OFFSET = 0.8                                                                  # the camera's distance to it (m)
LAPTOP = NOCS.class_names.index("laptop")


def _yaw_deg(R_a, R_b):
    """Angle (degrees) about the up axis between two rotations sharing it."""
    return float(np.rad2deg(np.arccos(np.clip((np.trace(R_a.T @ R_b) - 1) / 2, -1, 1))))


def _upright(yaw):
    """R_obj2cam of an object on the table (+y on NORMAL), turned by yaw (radians)."""
    x = np.cross(NORMAL, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.stack([x, NORMAL, np.cross(x, NORMAL)], axis=1) @ rotation_y(yaw)


def _laptop_points(R, t, opening_deg=110.0, n=1500, seed=0):
    """(N, 3) camera points on a laptop (width 0.33, depth 0.23, screen 0.21 m) of rotation R
    with its box centre at t: the keyboard's top and the screen rising from the back (-z) edge."""
    rng = np.random.default_rng(seed)
    w, d, h_screen, base = 0.33, 0.23, 0.21, 0.02
    a = np.deg2rad(opening_deg - 90.0)                 # the screen's tilt back from vertical
    height = base + h_screen * np.cos(a)
    keys = np.c_[rng.uniform(-w / 2, w / 2, n), np.full(n, base), rng.uniform(-d / 2, d / 2, n)]
    s = rng.uniform(0, h_screen, n)
    screen = np.c_[rng.uniform(-w / 2, w / 2, n), base + s * np.cos(a), -d / 2 - s * np.sin(a)]
    local = np.r_[keys, screen] - [0.0, height / 2, 0.0]          # the box centre at the origin
    return local @ R.T + t, height


def _placed(yaw):
    """A laptop standing on the table, turned by yaw -> (R, box centre t, points, box height)."""
    R = _upright(yaw)
    foot = np.array([0.05, 0.0, OFFSET / np.sin(np.deg2rad(50))])     # the table on the optical axis
    height = _laptop_points(R, foot)[1]
    t = foot + NORMAL * height / 2
    return R, t, _laptop_points(R, t)[0], height


@pytest.mark.parametrize("start_off_deg", [35.0, -40.0, 170.0])
def test_the_yaw_comes_from_the_screen_whatever_the_network_said(start_off_deg):
    R_true, t, points, height = _placed(0.7)
    start = R_true @ rotation_y(np.deg2rad(start_off_deg))
    got = screen_rotation(start, t, height, points, NORMAL, OFFSET, np.random.default_rng(0))
    assert got is not None
    assert np.allclose(got[:, 1], NORMAL)                             # the up axis stays the table's
    assert np.allclose(got.T @ got, np.eye(3), atol=1e-9) and np.linalg.det(got) > 0
    assert _yaw_deg(got, R_true) < 1.0, (start_off_deg, _yaw_deg(got, R_true))


def test_too_few_screen_points_or_a_closed_laptop_keep_the_networks_yaw():
    R_true, t, points, height = _placed(0.7)
    low = points[points @ NORMAL + OFFSET < 0.3 * height]              # the keyboard only
    assert screen_rotation(R_true, t, height, low, NORMAL, OFFSET, np.random.default_rng(0)) is None
    flat, flat_h = _laptop_points(R_true, t, opening_deg=178.0)       # the screen nearly on the table
    assert screen_rotation(R_true, t, flat_h, flat, NORMAL, OFFSET, np.random.default_rng(0)) is None


def _one_image(class_ids, support, R, t, height):
    """Detections of one image, after the support-plane prior, of instances at the same pose."""
    M = len(class_ids)
    sizes = np.tile([0.33, height, 0.3], (M, 1))
    RTs = np.tile(np.eye(4), (M, 1, 1))
    RTs[:, :3, :3] = R * np.linalg.norm(sizes[0])
    RTs[:, :3, 3] = t
    return {"class_ids": np.array(class_ids), "rotations": np.tile(R, (M, 1, 1)), "translations": np.tile(t, (M, 1)),
            "sizes_m": sizes, "RTs": RTs, "support": np.array(support, np.int8), "support_normal": NORMAL,
            "support_offset": np.asarray(OFFSET), "support_source": np.asarray("depth")}


def test_only_snapped_laptops_with_a_plane_from_the_depth_are_turned():
    R_true, t, points, height = _placed(0.7)
    K = np.array([[577.5, 0, 319.5], [0, 577.5, 239.5], [0, 0, 1.0]])
    uvz = points @ K.T
    u, v = (uvz[:, 0] / uvz[:, 2]).round().astype(int), (uvz[:, 1] / uvz[:, 2]).round().astype(int)
    depth = np.zeros((480, 640))
    depth[v, u] = points[:, 2]                          # nearest point per pixel is close enough
    mask = np.zeros((120, 160), bool)
    mask[v.min() // 4 - 2:v.max() // 4 + 3, u.min() // 4 - 2:u.max() // 4 + 3] = True
    start = R_true @ rotation_y(np.deg2rad(30))
    det = _one_image([LAPTOP, LAPTOP, NOCS.class_names.index("camera")], [1, 0, 1], start, t, height)
    det["rotations"] = np.stack([start] * 3)
    out = apply_screen_yaw(det, np.stack([mask] * 3), depth, K, [LAPTOP], np.random.default_rng(0))
    assert out["screen_yaw"].tolist() == [True, False, False]
    assert _yaw_deg(out["rotations"][0], R_true) < 2.0
    assert np.allclose(out["RTs"][0, :3, :3], out["rotations"][0] * np.linalg.norm(det["RTs"][0, :3, 0]))
    for i in (1, 2):                                     # unsnapped laptop, snapped camera: untouched
        assert np.array_equal(out["rotations"][i], start) and np.array_equal(out["RTs"][i], det["RTs"][i])
    consensus = dict(det, support_source=np.asarray("consensus"))
    assert not apply_screen_yaw(consensus, np.stack([mask] * 3), depth, K, [LAPTOP],
                                np.random.default_rng(0))["screen_yaw"].any()


@pytest.fixture(scope="module")
def render(tmp_path_factory):
    """Two views full of laptops (and cameras, which the fit leaves alone)."""
    return rendered(tmp_path_factory.mktemp("screen") / "render", 2, 77,
                    f"scene.classes=[{LAPTOP},{NOCS.class_names.index('camera')}]", views=2)


def test_fpc_infer_depth_turns_laptops_by_default_and_records_it(render, tmp_path):
    """The oracle's true poses through fpc-infer --depth: by default (laptop_yaw=screen in RGB-D)
    each laptop's yaw is re-found from its screen and stays near the truth; cameras and the
    none setting keep the oracle's rotations; the setting and each detection's source are recorded."""
    runs = {}
    for name, flags in (("default", []), ("none", ["--set", "laptop_yaw=none"])):
        runs[name] = tmp_path / name
        proc = run_cli("fpc-infer", "--oracle", "--dataset", render, "--out", runs[name], "--no-overlays",
                       "--depth", *flags)
        assert proc.returncode == 0, proc.stderr[-2000:]
    configs = {k: json.loads((v / "infer_config.json").read_text())["decode"] for k, v in runs.items()}
    assert configs["default"]["laptop_yaw"] == "screen" and configs["none"]["laptop_yaw"] == "none"
    report = json.loads((runs["default"] / "detections.json").read_text())
    turned = 0
    for image in report["images"]:
        name = os.path.basename(image["image_path"])
        pkl = "results_" + os.path.basename(os.path.dirname(image["image_path"])) + "_" + name[:4] + ".pkl"
        fitted, plain = (load_result(str(runs[k] / pkl)) for k in ("default", "none"))
        for det, RT1, RT0 in zip(image["detections"], fitted["pred_RTs"], plain["pred_RTs"]):
            R1, R0 = (RT[:3, :3] / np.cbrt(np.linalg.det(RT[:3, :3])) for RT in (RT1, RT0))
            if det["yaw_from"] == "screen":
                assert det["class_name"] == "laptop"
                assert _yaw_deg(R1, R0) < 8.0            # the oracle's rotation is the truth
                turned += 1
            else:
                assert np.allclose(R1, R0)
    assert turned >= 3
    plain_report = json.loads((runs["none"] / "detections.json").read_text())
    assert all("yaw_from" not in d for im in plain_report["images"] for d in im["detections"])


def test_the_rgb_mode_does_not_fit(render, tmp_path):
    proc = run_cli("fpc-infer", "--oracle", "--dataset", render, "--out", tmp_path / "rgb", "--no-overlays")
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads((tmp_path / "rgb" / "detections.json").read_text())
    assert report["run"]["decode"]["laptop_yaw"] == "none"
    assert all("yaw_from" not in d for im in report["images"] for d in im["detections"])
