import numpy as np

from datagen.scene.backgrounds import BackgroundSource
from datagen.meshes import ProceduralMeshSource, sample_metric_scale_m
from datagen.scene.sampling import centres_in_view, footprint_radius_m, place_on_table, sample_scene
from nocs.cameras import CAMERA


def _scenes(cfg, n):
    meshes, bgs = ProceduralMeshSource(), BackgroundSource(160, 120)
    K = CAMERA.resized(160, 120).K
    return [sample_scene(i, cfg, meshes, sample_metric_scale_m, bgs, K) for i in range(n)], K


def test_objects_rest_on_the_table_without_overlap(small_cfg):
    scenes, _ = _scenes(small_cfg, 12)
    for scene in scenes:
        assert 3 <= sum(o.class_id > 0 for o in scene.objects) <= 6
        for o in scene.objects:
            verts = np.concatenate([m.vertices for _, m in o.parts]) * o.scale_m @ o.R_obj2world.T
            verts += o.t_obj2world_m
            assert abs(verts[:, 1].min()) < 1e-6          # lowest point on the plane y = 0
            np.testing.assert_allclose(o.R_obj2world[:, 1], [0, 1, 0], atol=1e-12)  # upright
        for i, a in enumerate(scene.objects):
            for b in scene.objects[i + 1:]:
                gap = np.linalg.norm((a.t_obj2world_m - b.t_obj2world_m)[[0, 2]])
                assert gap >= footprint_radius_m(a.extents, a.scale_m) + footprint_radius_m(b.extents, b.scale_m)


def test_views_look_down_from_the_configured_range_and_see_the_objects(small_cfg):
    scenes, K = _scenes(small_cfg, 12)
    seen, total = 0, 0
    for scene in scenes:
        centres = np.array([o.t_obj2world_m for o in scene.objects])
        for pose in scene.cam2world:
            eye, forward = pose[:3, 3], pose[:3, 2]
            elevation = np.degrees(np.arcsin(-forward[1]))
            assert 15 < elevation < 90 and eye[1] > 0
            assert 0.3 < np.linalg.norm(eye - centres.mean(0)) < 1.8
            seen += centres_in_view(pose, centres, K, 160, 120, 0.0) == len(centres)
            total += 1
    assert seen / total > 0.9


def test_same_index_same_scene_and_different_indices_differ(small_cfg):
    a, _ = _scenes(small_cfg, 2)
    b, _ = _scenes(small_cfg, 2)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.background, y.background)
        assert [o.model_id for o in x.objects] == [o.model_id for o in y.objects]
        np.testing.assert_array_equal(np.array(x.cam2world), np.array(y.cam2world))
    assert [o.model_id for o in a[0].objects] != [o.model_id for o in a[1].objects]


def test_place_on_table_reports_discs_that_do_not_fit():
    rng = np.random.default_rng(0)
    spots = place_on_table([0.1, 0.1, 0.1], rng, 0.01, tries=50)
    assert all(s is not None for s in spots)
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.linalg.norm(spots[i] - spots[j]) >= 0.21
    assert place_on_table([0.1, 0.1], rng, 0.01, tries=0) == [None, None]
