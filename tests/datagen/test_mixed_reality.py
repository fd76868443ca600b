"""Objects on real RGB-D table tops: plane fit, placement, composite, occlusion, lighting, end to end.

The "real" frames are made here: pyrender draws a textured table with boxes (the known geometry)
from tilted, rolled cameras, and the depth gets sensor noise, holes and mm rounding.
"""

import copy
import os
import shutil
import warnings

import numpy as np
import pytest
import trimesh

from datagen.render.composite import compose_over_frame
from datagen.config import DEFAULTS
from datagen.render.labels import view_labels
from datagen.meshes import ProceduralMeshSource, sample_metric_scale_m
from datagen.rgbd.mixed_reality import sample_mixed_reality_scene
from datagen.rgbd.frames import RGBDFrameSource, find_frame_folder, find_rgbd_frames
from datagen.scene.description import Material, Scene, SceneObject
from datagen.testing.sensor_frames import write_sensor_frames
from nocs.cameras import CAMERA
from nocs.dataset_io import encode_depth, read_depth
from nocs.errors import SkippedInput

INTR = CAMERA.resized(320, 240)


@pytest.fixture(scope="module")
def renderer():
    from datagen.render.renderer import SceneRenderer
    r = SceneRenderer(320, 240, INTR)
    yield r
    r.close()


@pytest.fixture(scope="module")
def frames(tmp_path_factory, renderer):
    """8 noisy, holey frames of tilted tables with clutter in two captures, and their truth."""
    root = tmp_path_factory.mktemp("rgbd") / "frames"
    truths = write_sensor_frames(str(root), 8, INTR, seed=11, captures=2, renderer=renderer,
                                 noise_mm=3.0, hole_fraction=0.05, roll_deg=(-25, 25))
    return root, truths


@pytest.fixture
def cfg():
    c = copy.deepcopy(DEFAULTS)
    c["image"]["width"], c["image"]["height"] = 320, 240
    c["scene"]["views"], c["seed"] = 3, 5
    return c


def _source(root, cfg):
    return RGBDFrameSource(find_frame_folder(str(root), 320, 240, cfg["rgbd"]["intrinsics"]), cfg["rgbd"])


def _index(source, truth):
    return [e.color_path for e in source.entries].index(truth.color_path)


def test_layouts_are_found_and_the_intrinsics_file_is_read(frames, cfg, tmp_path):
    root, truths = frames
    assert len(find_rgbd_frames(root)) == 8
    source = _source(root, cfg)
    assert source.intrinsics == INTR and [len(c) for c in source.captures] == [4, 4]
    plain = tmp_path / "plain" / "kitchen"
    (plain / "color").mkdir(parents=True)
    (plain / "depth").mkdir()
    shutil.copy(truths[0].color_path, plain / "color" / "f1.png")
    depth_mm = read_depth(truths[0].color_path.replace("_color", "_depth"))
    (plain / "depth" / "f1.png").write_bytes(encode_depth((depth_mm * 4).astype(np.uint16)))
    found = find_rgbd_frames(tmp_path / "plain")
    assert [(os.path.basename(e.color_path), e.capture) for e in found] == [("f1.png", "kitchen")]
    quarter = copy.deepcopy(cfg["rgbd"])
    quarter.update(depth_unit_mm=0.25, intrinsics=f"{INTR.fx},{INTR.fy},{INTR.cx},{INTR.cy}")
    other = RGBDFrameSource(find_frame_folder(str(tmp_path / "plain"), 320, 240, quarter["intrinsics"]), quarter)
    np.testing.assert_allclose(other.read(0)[1], source.read(0)[1], atol=1e-6)
    assert other.intrinsics == INTR


def test_plane_fit_recovers_tilted_noisy_planes_with_holes(frames, cfg):
    root, truths = frames
    source = _source(root, cfg)
    for truth in truths:
        a = source.analyse(_index(source, truth))
        angle = np.degrees(np.arccos(np.clip(a.plane.normal @ truth.plane_normal, -1, 1)))
        assert angle < 0.5, truth.color_path
        assert abs(a.plane.offset_m - truth.plane_offset_m) < 0.003
        assert a.region.mean() > 0.3
        # the plane frame: +y is the normal, the camera sits above it at the plane's distance
        assert abs(a.cam2world[1, 3] - truth.plane_offset_m) < 0.003


def test_a_frame_without_a_support_plane_is_skipped_with_one_line(frames, cfg, tmp_path, capsys):
    root, truths = frames
    folder = tmp_path / "mixed" / "capture"
    folder.mkdir(parents=True)
    shutil.copy(truths[0].color_path, folder / "0000_color.png")
    shutil.copy(truths[0].color_path.replace("_color", "_depth"), folder / "0000_depth.png")
    shutil.copy(truths[1].color_path, folder / "0001_color.png")
    wall = np.full((240, 320), 900, np.uint16)            # a wall facing the camera: no table
    (folder / "0001_depth.png").write_bytes(encode_depth(wall))
    (tmp_path / "mixed" / "intrinsics.txt").write_text(f"{INTR.fx} {INTR.fy} {INTR.cx} {INTR.cy}\n")
    source = _source(tmp_path / "mixed", cfg)
    with warnings.catch_warnings(record=True) as caught:  # one SkippedInput (a 'warning:' line in a command)
        warnings.simplefilter("always")                   # "once" is the source's memo, not the filter's
        picked = source.pick_views(np.random.default_rng(0), 3)
        assert [os.path.basename(p.entry.color_path) for p in picked] == ["0000_color.png"] * 3
        skipped = [str(w.message) for w in caught if issubclass(w.category, SkippedInput)]
        assert len(skipped) == 1 and "0001_color.png" in skipped[0] and "no plane" in skipped[0]
        source.pick_views(np.random.default_rng(1), 3)
        assert len([w for w in caught if issubclass(w.category, SkippedInput)]) == 1   # reported once
    assert capsys.readouterr().err == ""


def test_objects_rest_on_the_true_plane_inside_its_visible_region(frames, cfg):
    root, truths = frames
    source = _source(root, cfg)
    by_path = {t.color_path: t for t in truths}
    placed = 0
    for index in range(4):
        scene = sample_mixed_reality_scene(index, cfg, ProceduralMeshSource(), sample_metric_scale_m, source)
        assert [o.inst_id for o in scene.objects] == list(range(1, len(scene.objects) + 1))
        assert len({v.frame.entry.capture for v in scene.views}) == 1   # one capture per scene
        for view in scene.views:
            truth = by_path[view.frame.entry.color_path]
            world2cam = np.linalg.inv(view.scene.cam2world[0])
            for o in view.scene.objects:
                v = np.concatenate([m.vertices for _, m in o.parts]) * o.scale_m @ o.R_obj2world.T
                cam = (v + o.t_obj2world_m) @ world2cam[:3, :3].T + world2cam[:3, 3]
                height = cam @ truth.plane_normal + truth.plane_offset_m
                assert abs(height.min()) < 0.004                      # resting on the real plane
                up = world2cam[:3, :3] @ o.R_obj2world[:, 1]
                assert up @ truth.plane_normal > np.cos(np.deg2rad(0.5))  # upright on it
                centre = world2cam[:3, :3] @ (o.t_obj2world_m * [1, 0, 1]) + world2cam[:3, 3]
                u, w = (INTR.K @ centre)[:2] / centre[2]
                assert view.frame.region[int(round(w)), int(round(u))]
                placed += 1
            xz = [o.t_obj2world_m[[0, 2]] for o in view.scene.objects]
            radii = [0.5 * o.scale_m * np.hypot(o.extents[0], o.extents[2]) for o in view.scene.objects]
            for i in range(len(xz)):
                for j in range(i + 1, len(xz)):
                    assert np.linalg.norm(xz[i] - xz[j]) >= radii[i] + radii[j]
    assert placed > 20


def _behind_clutter(frame, truth):
    """A tall synthetic box on the real table just behind a real box, as the camera sees it."""
    box = max(truth.clutter, key=lambda o: o.scale_m * o.extents[1])
    eye = truth.cam2world[:3, 3]
    base = box.t_obj2world_m * [1, 0, 1]
    away = (base - eye * [1, 0, 1]) / np.linalg.norm((base - eye)[[0, 2]])
    spot_truth = base + away * (0.5 * box.scale_m * np.hypot(box.extents[0], box.extents[2]) + 0.06)
    # the truth's world (table frame) -> the fitted plane's frame the renderer uses
    spot_cam = np.linalg.inv(truth.cam2world) @ np.r_[spot_truth, 1.0]
    spot = (frame.cam2world @ spot_cam)[:3]
    mesh = trimesh.creation.box(extents=np.array([0.4, 1.0, 0.4]) / np.linalg.norm([0.4, 1.0, 0.4]))
    mesh = mesh.subdivide().subdivide()
    extents = np.array([0.4, 1.0, 0.4]) / np.linalg.norm([0.4, 1.0, 0.4])
    scale = 0.35
    t = np.array([spot[0], 0.5 * scale * extents[1], spot[2]])
    return SceneObject(1, 1, "02876657", "tall", (("body", mesh),), extents, scale, np.eye(3), t,
                       (Material((0.9, 0.2, 0.2, 1.0), 0.0, 0.7),))


def test_real_clutter_occludes_synthetic_objects_and_depth_is_composed(frames, cfg, renderer):
    root, truths = frames
    source = _source(root, cfg)
    truth = truths[2]
    frame = source.analyse(_index(source, truth))
    obj = _behind_clutter(frame, truth)
    scene = Scene(0, (0, 0), (obj,), None, None, None, (), 0.8, frame.rgb, (frame.cam2world,))
    raw = next(renderer.render(scene))
    rgb, passes = compose_over_frame(raw, frame.rgb, frame.depth_m, cfg["rgbd"]["occlusion_margin_m"])
    occluded = passes["occluded"]
    assert occluded.sum() > 30 and (passes["instance"] == 1).sum() > 30
    real = frame.depth_m
    assert np.all(real[occluded] > 0) and np.all(real[occluded] < raw["depth_m"][occluded] - 0.01)
    visible = passes["instance"] == 1
    np.testing.assert_array_equal(passes["depth_m"][visible], raw["depth_m"][visible])
    np.testing.assert_array_equal(passes["depth_m"][~visible], real[~visible])  # holes stay 0
    assert np.any((real == 0) & ~visible) and np.all(passes["depth_m"][(real == 0) & ~visible] == 0)
    np.testing.assert_array_equal(rgb[occluded], frame.rgb[occluded])           # the photo shows
    labels = view_labels(passes, [obj], frame.cam2world, INTR.K, 20)
    assert np.all(labels["coord"][occluded] == 0) and np.all(labels["mask"][occluded] == 255)
    y1, x1, y2, x2 = labels["label"]["bboxes"][0]
    ys, xs = np.nonzero(visible)
    assert (y1, x1, y2, x2) == (ys.min(), xs.min(), ys.max() + 1, xs.max() + 1)
    full = np.nonzero(raw["instance"] == 1)
    assert (full[0].max() + 1 > y2) or (full[0].min() < y1) or (full[1].min() < x1) or (full[1].max() + 1 > x2)


def test_lighting_is_estimated_from_the_photo(frames, cfg):
    root, truths = frames
    source = _source(root, cfg)
    errors = []
    for truth in truths:
        a = source.analyse(_index(source, truth))
        lamp = np.linalg.inv(truth.cam2world)[:3, :3] @ [np.sin(truth.light_azimuth_rad), 0,
                                                          np.cos(truth.light_azimuth_rad)]
        lamp = a.cam2world[:3, :3] @ lamp
        assert a.lighting.azimuth_rad is not None
        diff = np.angle(np.exp(1j * (a.lighting.azimuth_rad - np.arctan2(lamp[0], lamp[2]))))
        errors.append(abs(np.degrees(diff)))
    assert np.median(errors) < 25 and max(errors) < 60
