"""The support-plane prior (decode setting support_plane): the plane of a depth image, the snap of
up axes onto its normal (yaw kept, tilted-away instances untouched), the RGB mode's consensus up;
and through fpc-infer --depth, the setting recorded and its effect."""

import glob
import json
import os

import numpy as np
import pytest

from nocs.cameras import Intrinsics
from nocs.pose import rotation_x, rotation_y, rotation_z
from nocs.results_io import load_result
from fastposecnn.postprocess.support_plane import (SupportPlaneSettings, apply_support_plane, consensus_up,
                                                   depth_support_plane, snap, snap_rotation)
from tests.clitools import assert_one_line_error, rendered, run_cli

K = Intrinsics(577.5, 577.5, 319.5, 239.5, 640, 480).K


def _angle_deg(a, b):
    return float(np.rad2deg(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def _table_normal(elevation_deg, roll_deg):
    """The up direction (towards the camera) of a table seen from `elevation_deg` above it, the
    camera rolled by roll_deg."""
    e = np.deg2rad(elevation_deg)
    return rotation_z(np.deg2rad(roll_deg)) @ np.array([0.0, -np.cos(e), -np.sin(e)])


def _upright(normal, yaw):
    """R_obj2cam of an object standing on a plane of `normal` (its +y on the normal), turned by
    yaw (radians) about it."""
    x = np.cross(normal, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    frame = np.stack([x, normal, np.cross(x, normal)], axis=1)
    return frame @ rotation_y(yaw)


def _plane_depth(normal, offset_m):
    """(480, 640) depth (metres) of the plane n . p + offset = 0 seen through K."""
    v, u = np.mgrid[0:480, 0:640].astype(np.float64)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    return -offset_m / (rays @ normal)


def _detections(rotations, translations, sizes, scores=None):
    R = np.asarray(rotations, np.float64)
    t = np.asarray(translations, np.float64)
    sizes = np.asarray(sizes, np.float64)
    RTs = np.tile(np.eye(4), (len(R), 1, 1))
    RTs[:, :3, :3] = R * np.linalg.norm(sizes, axis=1)[:, None, None]
    RTs[:, :3, 3] = t
    return {"class_ids": np.ones(len(R), np.int64), "scores": np.ones(len(R)) if scores is None else np.asarray(scores),
            "rotations": R, "translations": t, "sizes_m": sizes, "RTs": RTs}


def test_a_tilted_plane_in_depth_with_objects_holes_and_noise_gives_its_normal():
    normal = _table_normal(50.0, 12.0)
    depth = _plane_depth(normal, 0.9)
    masks = np.zeros((2, 120, 160), bool)               # processed size: a quarter of the depth's
    masks[0, 40:80, 30:60], masks[1, 60:110, 100:150] = True, True
    for mask in masks:                                  # objects 15 cm in front of the table
        big = np.kron(mask, np.ones((4, 4), bool))
        depth[big] -= 0.15
    rng = np.random.default_rng(3)
    depth *= 1 + rng.normal(0, 0.002, depth.shape)
    depth[rng.random(depth.shape) < 0.3] = 0
    for exclude in (masks, None):                       # RANSAC finds it with the objects in view too
        plane = depth_support_plane(depth, K, exclude, np.random.default_rng(0))
        assert plane is not None
        assert _angle_deg(plane.normal, normal) < 0.5, (plane.normal, normal)
        assert abs(plane.offset_m - 0.9) < 0.01
    assert depth_support_plane(np.zeros((480, 640)), K, None, np.random.default_rng(0)) is None


def test_snapping_aligns_the_up_axis_and_keeps_the_yaw():
    normal = _table_normal(40.0, -8.0)
    truth = _upright(normal, 0.7)
    horizontal = np.cross(normal, truth[:, 0])
    tilt = np.cos(0.2) * np.eye(3) + np.sin(0.2) * np.array(
        [[0, -horizontal[2], horizontal[1]], [horizontal[2], 0, -horizontal[0]], [-horizontal[1], horizontal[0], 0]]
    ) + (1 - np.cos(0.2)) * np.outer(horizontal, horizontal)
    tilted = tilt @ truth                               # tipped 11.5 deg about a horizontal axis
    assert _angle_deg(tilted[:, 1], normal) > 10
    snapped = snap_rotation(tilted, normal)
    assert np.allclose(snapped, truth, atol=1e-9)
    # any small error: up on the normal, a rotation, the smallest turn that does it
    wrong = rotation_x(0.15) @ rotation_z(-0.1) @ truth
    snapped = snap_rotation(wrong, normal)
    assert np.allclose(snapped[:, 1], normal, atol=1e-12) and np.allclose(snapped.T @ snapped, np.eye(3))
    assert np.isclose(np.linalg.det(snapped), 1.0)
    turn = np.rad2deg(np.arccos(np.clip((np.trace(snapped @ wrong.T) - 1) / 2, -1, 1)))
    assert np.isclose(turn, _angle_deg(wrong[:, 1], normal), atol=1e-6)


def test_an_instance_beyond_max_snap_deg_keeps_its_rotation():
    normal = _table_normal(45.0, 0.0)
    upright = rotation_x(np.deg2rad(20)) @ _upright(normal, 0.3)     # 20 deg off: snapped
    lying = rotation_x(np.deg2rad(60)) @ _upright(normal, 1.1)       # 60 deg off: kept
    det = _detections([upright, lying], [[0, 0, 1.0], [0.1, 0, 1.2]], [[0.1, 0.2, 0.1], [0.1, 0.2, 0.1]])
    out = snap(det, normal, SupportPlaneSettings("snap", max_snap_deg=30.0))
    assert list(out["support"]) == [1, 0]
    assert _angle_deg(out["rotations"][0][:, 1], normal) < 1e-6
    assert np.array_equal(out["rotations"][1], lying) and np.array_equal(out["RTs"][1], det["RTs"][1])
    assert np.allclose(out["RTs"][0, :3, :3], out["rotations"][0] * np.linalg.norm([0.1, 0.2, 0.1]))
    assert np.array_equal(out["RTs"][:, :3, 3], det["translations"])
    wider = snap(det, normal, SupportPlaneSettings("snap", max_snap_deg=70.0))
    assert list(wider["support"]) == [1, 1]


def test_the_rgb_consensus_up_ignores_an_outlier():
    normal = _table_normal(35.0, 5.0)
    rng = np.random.default_rng(0)
    ups = [rotation_x(a) @ rotation_z(b) @ normal for a, b in rng.normal(0, np.deg2rad(4), (4, 2))]
    outlier = rotation_x(np.deg2rad(75)) @ normal                    # a lying object, the best score
    ups = np.array(ups + [outlier])
    scores = np.array([0.6, 0.7, 0.5, 0.8, 0.95])
    plain = (scores[:, None] * ups).sum(0)
    assert _angle_deg(plain, normal) > 12                           # the outlier drags the plain mean
    up = consensus_up(ups, scores, max_deg=30.0)
    assert up is not None and _angle_deg(up, normal) < 3
    assert consensus_up(ups[:1], scores[:1], 30.0) is None          # one detection: no consensus
    assert consensus_up(ups[[0, 4]], scores[[0, 4]], 30.0) is None  # two that disagree: none
    # through the decoding step: the four upright ones snapped onto the consensus, the outlier kept
    Rs = [_upright(u, 0.2 * i) for i, u in enumerate(ups)]
    det = _detections(Rs, [[0, 0, 1.0]] * 5, [[0.1, 0.2, 0.1]] * 5, scores)
    out = apply_support_plane(det, SupportPlaneSettings("snap"), K)
    assert str(out["support_source"]) == "consensus" and list(out["support"]) == [1, 1, 1, 1, 0]
    assert all(_angle_deg(R[:, 1], up) < 1e-6 for R in out["rotations"][:4])


@pytest.fixture(scope="module")
def render(tmp_path_factory):
    return rendered(tmp_path_factory.mktemp("plane") / "render", 2, 4321)


def test_fpc_infer_depth_snaps_onto_the_fitted_table_and_records_it(render, tmp_path):
    """The oracle's true rotations, snapped onto the plane fitted to the render's depth: every up
    axis on the recorded normal, which is the objects' true up (they stand on the table)."""
    runs = {}
    for name in ("none", "snap"):
        runs[name] = tmp_path / name
        proc = run_cli("fpc-infer", "--oracle", "--dataset", render, "--out", runs[name], "--no-overlays",
                       "--depth", "--set", f"support_plane={name}")
        assert proc.returncode == 0, proc.stderr[-2000:]
    for name, out in runs.items():
        config = json.loads((out / "infer_config.json").read_text())
        assert config["decode"]["support_plane"] == name and config["decode"]["max_snap_deg"] == 30.0
        assert json.loads((out / "detections.json").read_text())["run"]["decode"] == config["decode"]
    report = json.loads((runs["snap"] / "detections.json").read_text())
    changed = 0
    for image in report["images"]:
        assert image["support_plane"]["source"] == "depth"
        normal = np.array(image["support_plane"]["normal"])
        name = os.path.basename(image["image_path"])
        pkl = "results_" + os.path.basename(os.path.dirname(image["image_path"])) + "_" + name[:4] + ".pkl"
        plain, snapped = (load_result(str(runs[k] / pkl)) for k in ("none", "snap"))
        for det, RT0, RT1 in zip(image["detections"], plain["pred_RTs"], snapped["pred_RTs"]):
            assert det["support"] == "snapped"
            R0, R1 = (RT[:3, :3] / np.cbrt(np.linalg.det(RT[:3, :3])) for RT in (RT0, RT1))
            assert _angle_deg(R1[:, 1], normal) < 0.01
            assert _angle_deg(R0[:, 1], normal) < 2.0                # the true up: the table's normal
            assert np.allclose(RT0[:3, 3], RT1[:3, 3])               # snap alone moves nothing
            changed += not np.allclose(R0, R1, atol=1e-6)
    assert changed >= 4
    none_report = json.loads((runs["none"] / "detections.json").read_text())
    assert all("support_plane" not in im and all("support" not in d for d in im["detections"])
               for im in none_report["images"])


def test_bad_support_plane_settings_are_one_line_errors(render, tmp_path):
    for setting, needle in (("support_plane=contact", "none, snap"), ("support_plane=off", "none, snap"),
                            ("max_snap_deg=120", "<= 90"), ("max_snap_deg=-1", ">= 0")):
        proc = run_cli("fpc-infer", "--oracle", "--dataset", render, "--out", tmp_path / "o", "--depth",
                       "--set", setting)
        assert_one_line_error(proc, setting.split("=")[0], needle)
    assert not glob.glob(str(tmp_path / "o*"))
