"""The RGB-D mode on a real capture: Middlebury 2014 "Motorcycle" as scikit-image's wheel ships it
(datagen.testing.real_capture). Its floor is fitted, objects stand on it, the motorcycle hides an
object standing behind it, and a render on it verifies with --sensor-depth.

The floor truth is a plane fitted here, by SVD, to the ground-truth depth of hand-picked bare floor
(FLOOR_BOXES_PX) at the capture's own size, independently of datagen.rgbd.plane_fit.
"""

import copy

import numpy as np
import pytest
import trimesh

pytest.importorskip("skimage.data")  # a pinned dependency: skips only where it cannot be installed

from datagen.cli import main  # noqa: E402
from datagen.render.composite import compose_over_frame  # noqa: E402
from datagen.config import DEFAULTS  # noqa: E402
from datagen.render.labels import view_labels  # noqa: E402
from datagen.meshes import ProceduralMeshSource, sample_metric_scale_m  # noqa: E402
from datagen.rgbd.mixed_reality import UNIT_FOOTPRINT, ray_plane_xz, sample_mixed_reality_scene  # noqa: E402
from datagen.rgbd.frames import RGBDFrameSource, find_frame_folder  # noqa: E402
from datagen.scene.sampling import footprint_radius_m  # noqa: E402
from datagen.scene.description import Material, Scene, SceneObject  # noqa: E402
from datagen.testing.real_capture import (floor_mask, motorcycle_rgbd,  # noqa: E402
                                          write_motorcycle_frames)
from nocs.dataset_io import read_depth  # noqa: E402
from nocs.pose import backproject, backproject_pixels  # noqa: E402

SIZE = (320, 216)  # the capture's aspect (741 x 500)


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """(frame folder, rgb, depth_m, Intrinsics at 741 x 500, floor truth (normal (3,), offset_m))."""
    root = tmp_path_factory.mktemp("real") / "frames"
    write_motorcycle_frames(root)
    rgb, depth_m, k = motorcycle_rgbd()
    v, u = np.nonzero(floor_mask() & (depth_m > 0))
    points = backproject_pixels(k.K, u.astype(float), v.astype(float), depth_m[v, u])
    centroid = points.mean(axis=0)
    normal = np.linalg.svd(points - centroid, full_matrices=False)[2][2]
    offset = -float(normal @ centroid)
    if offset < 0:
        normal, offset = -normal, -offset
    return root, rgb, depth_m, k, (normal, offset)


@pytest.fixture
def cfg():
    c = copy.deepcopy(DEFAULTS)
    c["image"]["width"], c["image"]["height"] = SIZE
    c["scene"]["views"], c["seed"] = 2, 3
    return c


def _height_m(floor, points_m):
    normal, offset = floor
    return points_m @ normal + offset


def test_the_capture_is_metric_depth_of_a_planar_floor_and_upright_walls(capture):
    root, rgb, depth_m, k, floor = capture
    known = depth_m > 0
    assert rgb.shape == (500, 741, 3) and 0.9 < known.mean() < 0.95
    assert 2.0 < depth_m[known].min() < 2.2 and 4.9 < depth_m[known].max() < 5.1
    points = backproject(k.K, depth_m)
    residual = _height_m(floor, points[floor_mask() & known])
    assert np.sqrt(np.mean(residual ** 2)) < 0.007           # the floor is a plane (5.5 mm RMS)
    normal, offset = floor
    assert 1.0 < offset < 1.2                                  # camera 1.08 m above the floor
    assert 12 < np.degrees(np.arcsin(-normal[2])) < 18         # pitched 15 deg down
    # the calibration's doffs makes the box fronts and the whiteboard stand upright on the floor
    # (87.4-87.8 deg here; 55-62 deg with doffs = 0)
    for rows, cols in ((slice(200, 265), slice(620, 675)), (slice(35, 90), slice(530, 580)),
                       (slice(5, 85), slice(190, 280))):
        face = points[rows, cols][known[rows, cols]]
        face_normal = np.linalg.svd(face - face.mean(0), full_matrices=False)[2][2]
        assert np.degrees(np.arccos(abs(face_normal @ normal))) > 86
    # the frame folder holds the depth in whole mm, 0 where unknown, and the capture's intrinsics
    written = read_depth(str(root / "motorcycle" / "0000_depth.png"))
    np.testing.assert_array_equal(written, np.rint(depth_m * 1000))
    source = RGBDFrameSource(find_frame_folder(str(root), 741, 500, DEFAULTS["rgbd"]["intrinsics"]), DEFAULTS["rgbd"])
    assert source.intrinsics == k and len(source.entries) == 1


@pytest.mark.parametrize("size", [(741, 500), SIZE, (160, 108)])
def test_the_support_plane_found_is_the_floor(capture, size):
    root, _, _, _, floor = capture
    source = RGBDFrameSource(find_frame_folder(str(root), *size, DEFAULTS["rgbd"]["intrinsics"]), DEFAULTS["rgbd"])
    frame = source.analyse(0)
    normal, offset = floor
    angle_deg = np.degrees(np.arccos(np.clip(frame.plane.normal @ normal, -1, 1)))
    assert angle_deg < 0.4                                     # 0.15-0.22 deg measured
    assert abs(frame.plane.offset_m - offset) < 0.006          # |difference| 0.1-3.7 mm
    assert 0.2 < frame.region.mean() < 0.35                    # the floor is 27 % of the frame
    v, u = np.nonzero(frame.region)
    on = backproject_pixels(source.intrinsics.K, u.astype(float), v.astype(float),
                            frame.depth_m[v, u].astype(float))
    heights = np.abs(_height_m(floor, on))
    # the region is floor: nothing of the motorcycle, the bench or the shelves (median 4.4 mm,
    # with a depth that stays aligned with the intrinsics when resized)
    assert np.median(heights) < 0.006 and np.percentile(heights, 99) < 0.012 and heights.max() < 0.025
    sx, sy = source.native_size[0] / size[0], source.native_size[1] / size[1]
    rows = np.minimum(((np.arange(size[1]) + 0.5) * sy).astype(int), source.native_size[1] - 1)
    cols = np.minimum(((np.arange(size[0]) + 0.5) * sx).astype(int), source.native_size[0] - 1)
    floor_at_size = floor_mask()[rows][:, cols]
    assert frame.region[floor_at_size].mean() > 0.85          # and most of the bare floor


def test_depth_resized_to_the_render_size_samples_the_pixel_centres(capture):
    root, _, depth_m, _, _ = capture
    native = np.rint(depth_m * 1000) / 1000
    for width, height in (SIZE, (1482, 1000)):
        _, depth = RGBDFrameSource(find_frame_folder(str(root), width, height, DEFAULTS["rgbd"]["intrinsics"]), DEFAULTS["rgbd"]).read(0)
        rows = ((np.arange(height) + 0.5) * 500 / height).astype(int)
        cols = ((np.arange(width) + 0.5) * 741 / width).astype(int)
        np.testing.assert_allclose(depth, native[rows][:, cols], atol=1e-6)


def test_objects_stand_upright_on_the_real_floor(capture, cfg):
    root, _, _, _, floor = capture
    source = RGBDFrameSource(find_frame_folder(str(root), *SIZE, DEFAULTS["rgbd"]["intrinsics"]), DEFAULTS["rgbd"])
    K = source.intrinsics.K
    placed = 0
    for index in range(2):
        scene = sample_mixed_reality_scene(index, cfg, ProceduralMeshSource(), sample_metric_scale_m, source)
        for view in scene.views:
            world2cam = np.linalg.inv(view.scene.cam2world[0])
            frame = view.frame
            for o in view.scene.objects:
                vertices = np.concatenate([m.vertices for _, m in o.parts]) * o.scale_m @ o.R_obj2world.T
                cam = (vertices + o.t_obj2world_m) @ world2cam[:3, :3].T + world2cam[:3, 3]
                assert abs(_height_m(floor, cam).min()) < 0.008     # its base on the floor
                up = world2cam[:3, :3] @ o.R_obj2world[:, 1]
                assert up @ floor[0] > np.cos(np.deg2rad(0.4))      # upright on it
                # its footprint circle (and centre) lands on pixels whose real depth is floor
                radius = footprint_radius_m(o.extents, o.scale_m)
                xz = o.t_obj2world_m[[0, 2]] + radius * UNIT_FOOTPRINT
                world = np.stack([xz[:, 0], np.zeros(len(xz)), xz[:, 1]], 1)
                ground = world @ world2cam[:3, :3].T + world2cam[:3, 3]
                uv = np.rint((ground @ K.T)[:, :2] / ground[:, 2:]).astype(int)
                assert np.all((uv >= 0) & (uv < SIZE)), uv
                z = frame.depth_m[uv[:, 1], uv[:, 0]].astype(float)
                assert np.all(z > 0)
                seen = backproject_pixels(K, uv[:, 0].astype(float), uv[:, 1].astype(float), z)
                assert np.all(np.abs(_height_m(floor, seen)) < 0.02)
                placed += 1
    assert placed >= 8


def _box_behind_the_motorcycle(frame, K, native_uv, height_m):
    """A tall box standing on the fitted floor where the ray through a pixel of the motorcycle
    (given at 741 x 500) meets it, i.e. behind the motorcycle."""
    w = frame.region.shape[1]
    uv = (np.asarray(native_uv, float) + 0.5) * (w / 741.0) - 0.5
    xz, hit = ray_plane_xz(uv[None], np.linalg.inv(K), frame.cam2world)
    assert hit[0]
    extents = np.array([0.3, 1.0, 0.3]) / np.linalg.norm([0.3, 1.0, 0.3])
    mesh = trimesh.creation.box(extents=extents).subdivide().subdivide()
    scale = height_m / extents[1]
    t = np.array([xz[0, 0], 0.5 * height_m, xz[0, 1]])
    return SceneObject(1, 1, "02876657", "tall", (("body", mesh),), extents, scale, np.eye(3), t,
                       (Material((0.2, 0.4, 0.9, 1.0), 0.0, 0.7),))


def test_the_motorcycle_hides_an_object_standing_behind_it(capture, cfg):
    from datagen.render.renderer import SceneRenderer
    root, _, _, _, floor = capture
    source = RGBDFrameSource(find_frame_folder(str(root), *SIZE, DEFAULTS["rgbd"]["intrinsics"]), DEFAULTS["rgbd"])
    frame, K = source.analyse(0), source.intrinsics.K
    obj = _box_behind_the_motorcycle(frame, K, (400, 330), 0.8)   # behind the engine, 3.3 m away
    scene = Scene(0, (0, 0), (obj,), None, None, None, (), 0.8, frame.rgb, (frame.cam2world,))
    renderer = SceneRenderer(*SIZE, source.intrinsics)
    try:
        raw = next(renderer.render(scene))
    finally:
        renderer.close()
    margin = cfg["rgbd"]["occlusion_margin_m"]
    rgb, passes = compose_over_frame(raw, frame.rgb, frame.depth_m, margin)
    silhouette, visible, occluded = raw["depth_m"] > 0, passes["instance"] == 1, passes["occluded"]
    assert 2.9 < raw["depth_m"][silhouette].min() and raw["depth_m"][silhouette].max() < 3.6
    # the motorcycle: real geometry nearer than 2.9 m standing over 5 cm above the floor
    real = frame.depth_m
    v, u = np.nonzero(real > 0)
    above = np.zeros(real.shape, bool)
    points = backproject_pixels(K, u.astype(float), v.astype(float), real[v, u].astype(float))
    above[v, u] = _height_m(floor, points) > 0.05
    motorcycle = above & (real < 2.9)
    behind = silhouette & motorcycle
    assert behind.sum() > 0.4 * silhouette.sum()                # mostly behind the tank and engine
    assert not np.any(visible & motorcycle)                     # never shown over the motorcycle
    assert np.all(occluded[behind])
    assert np.all(occluded == (silhouette & (real > 0) & (real < raw["depth_m"] - margin)))
    # it shows above the tank, in front of the shelves; a hole in the capture counts as nothing
    # in front (the object shows there: 7 % of its pixels, some between the engine's fins)
    assert visible.sum() > 0.2 * silhouette.sum() and np.median(real[visible & (real > 0)]) > 3.4
    assert np.all(visible[silhouette & (real == 0)])
    np.testing.assert_array_equal(rgb[occluded], frame.rgb[occluded])     # the photo shows
    np.testing.assert_array_equal(passes["depth_m"][~visible], real[~visible])
    labels = view_labels(passes, [obj], frame.cam2world, K, 20)
    assert np.all(labels["mask"][occluded] == 255) and np.all(labels["coord"][occluded] == 0)
    ys, xs = np.nonzero(visible)
    assert tuple(labels["label"]["bboxes"][0]) == (ys.min(), xs.min(), ys.max() + 1, xs.max() + 1)


def test_a_render_on_the_capture_verifies_with_sensor_depth(capture, tmp_path, capsys):
    root = capture[0]
    out = tmp_path / "mr" / "train"
    assert main(["render", "--scenes", "1", "--out", str(out), "--size", f"{SIZE[0]}x{SIZE[1]}",
                 "--views-per-scene", "2", "--backgrounds", str(root), "--quiet", "--seed", "4"]) == 0
    assert main(["verify", str(out), "--sensor-depth"]) == 0
    assert main(["verify", str(out)]) == 0                        # the objects' depth is rendered
    text = capsys.readouterr()
    assert "skipping" not in text.err
    depth = read_depth(str(out / "00000" / "0000_depth.png"))
    _, real = RGBDFrameSource(find_frame_folder(str(root), *SIZE, DEFAULTS["rgbd"]["intrinsics"]), DEFAULTS["rgbd"]).read(0)
    assert np.mean(depth == np.rint(real * 1000)) > 0.9          # the capture's depth around the objects
