"""Labels agree with pixels: exact NOCS at pixel centres, masks, boxes, handle visibility."""

import numpy as np
import pytest
import trimesh

from datagen.render.labels import handle_visible, view_labels
from datagen.scene.materials import sample_table_material, table_texture
from datagen.render.renderer import GL_FROM_CV, SceneRenderer
from datagen.scene.sampling import look_at_cam2world
from datagen.scene.description import Light, Material, Scene, SceneObject
from nocs.cameras import CAMERA
from nocs.pose import project

INTR = CAMERA.resized(320, 240)


def _object(inst_id, class_id, parts, t, yaw=0.4, scale=0.3):
    extents = np.ptp(np.concatenate([m.vertices for _, m in parts]), axis=0)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    mat = Material((0.8, 0.5, 0.3, 1.0), 0.0, 0.6)
    return SceneObject(inst_id, class_id, "x", f"m{inst_id}", tuple(parts), extents, scale, R,
                       np.asarray(t, float), tuple(mat for _ in parts))


def _scene(objects, eye, target=(0, 0.05, 0)):
    rng = np.random.default_rng(0)
    light = Light("directional", (1.0, 1.0, 1.0), 0.6, np.eye(4))
    pose = look_at_cam2world(np.asarray(eye, float), np.asarray(target, float), 0.0)
    return Scene(0, (0, 0), tuple(objects), (2.0, 2.0), table_texture(rng), sample_table_material(rng),
                 (light,), 0.4, np.zeros((240, 320, 3), np.uint8), (pose,))


@pytest.fixture(scope="module")
def renderer():
    r = SceneRenderer(320, 240, INTR)
    yield r
    r.close()


def _box_parts(extents):
    box = trimesh.creation.box(extents=extents)
    box = box.subdivide().subdivide()
    return [("body", box)]


def test_nocs_of_a_box_lies_on_its_surface_at_every_pixel(renderer):
    extents = np.array([0.5, 0.6, 0.62]) / np.linalg.norm([0.5, 0.6, 0.62])
    obj = _object(1, 3, _box_parts(extents), t=[0.0, 0.15 * extents[1], 0.0])
    scene = _scene([obj], eye=[0.25, 0.45, 0.55])
    passes = next(renderer.render(scene))
    labels = view_labels(passes, scene.objects, scene.cam2world[0], INTR.K, 20)
    sel = passes["instance"] == 1
    assert sel.sum() > 2000
    nocs = labels["coord"][sel].astype(np.float64) - 0.5
    # Every back-projected pixel lies on one face of the box: its largest normalised coordinate
    # is at the half extent. A 0.5 px principal point error would move points ~4e-3 off it.
    off_surface = np.min(np.abs(np.abs(nocs) - extents / 2), axis=1)
    assert np.percentile(off_surface, 99) < 1e-3
    assert np.all(np.abs(nocs) <= extents / 2 + 2e-3)
    # The mask's box matches the projected box corners' footprint (within a pixel).
    R, t = labels["label"]["rotations"][0], labels["label"]["translations"][0]
    corners = np.array([[x, y, z] for x in (-.5, .5) for y in (-.5, .5) for z in (-.5, .5)]) * extents
    uv = project(INTR.K, 0.3 * corners @ R.T.astype(float) + t)
    y1, x1, y2, x2 = labels["label"]["bboxes"][0]
    assert abs(x1 - uv[:, 0].min()) < 1.5 and abs((x2 - 1) - uv[:, 0].max()) < 1.5
    assert abs(y1 - uv[:, 1].min()) < 1.5 and abs((y2 - 1) - uv[:, 1].max()) < 1.5


def test_depth_covers_the_table_and_mask_ids_match_labels(renderer):
    a = _object(1, 1, _box_parts([0.3, 0.9, 0.3]), t=[-0.1, 0.135, 0])
    b = _object(2, 0, _box_parts([0.5, 0.5, 0.7]), t=[0.12, 0.1, 0.0])  # a distractor
    scene = _scene([a, b], eye=[0.0, 0.6, 0.6])
    passes = next(renderer.render(scene))
    labels = view_labels(passes, scene.objects, scene.cam2world[0], INTR.K, 20)
    assert passes["table"].sum() > 0.3 * passes["table"].size
    assert np.all(passes["depth_m"][passes["table"]] > 0)
    assert set(np.unique(labels["mask"])) == {1, 2, 255}
    assert labels["label"]["instance_ids"] == [1] and labels["label"]["class_ids"] == [1]
    assert [(m.inst_id, m.class_id) for m in labels["meta"]] == [(1, 1), (2, 0)]
    assert np.all(labels["coord"][labels["mask"] == 2] == 0)  # distractors carry no NOCS
    assert labels["label"]["symmetry_orders"].tolist() == [0]  # bottle: continuous


def _mug_parts():
    body = trimesh.creation.cylinder(radius=0.3, height=0.8, sections=32)
    body.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle = trimesh.creation.box(extents=[0.2, 0.4, 0.08])
    handle.apply_translation([0.38, 0, 0])
    return [("body", body), ("handle", handle)]


def test_mug_handle_visibility_follows_what_the_camera_sees(renderer):
    parts = _mug_parts()

    def labels_from(eye):
        mug = _object(1, 6, parts, t=[0, 0.12, 0], yaw=0.0)
        scene = _scene([mug], eye=eye, target=(0, 0.1, 0))
        passes = next(renderer.render(scene))
        return view_labels(passes, scene.objects, scene.cam2world[0], INTR.K, 20)["label"]

    seen = labels_from([0.6, 0.3, 0.05])    # camera on the handle's side (+x)
    hidden = labels_from([-0.6, 0.3, 0.0])  # handle behind the body
    assert seen["handle_visibility"].tolist() == [1] and seen["symmetry_orders"].tolist() == [1]
    assert hidden["handle_visibility"].tolist() == [0] and hidden["symmetry_orders"].tolist() == [0]


def test_a_handle_seen_on_exactly_min_handle_pixels_is_visible_one_fewer_is_not(renderer):
    mug = _object(1, 6, _mug_parts(), t=[0, 0.12, 0], yaw=0.0)
    scene = _scene([mug], eye=[0.6, 0.3, 0.05], target=(0, 0.1, 0))
    passes = next(renderer.render(scene))
    seen = int(np.count_nonzero(passes["handle"] & (passes["instance"] == 1)))
    assert seen > 0
    for min_pixels, visible in ((seen - 1, 1), (seen, 1), (seen + 1, 0)):
        label = view_labels(passes, scene.objects, scene.cam2world[0], INTR.K, min_pixels)["label"]
        assert label["handle_visibility"].tolist() == [visible], min_pixels
    # handle pixels of another instance do not count
    other = dict(passes, instance=np.where(passes["handle"], 2, passes["instance"]))
    assert handle_visible(mug, other, 1) == 0 and handle_visible(mug, passes, seen) == 1


def test_fast_readback_equals_pyrenders_own(renderer):
    """datagen.render.framebuffer reads what each pass needs; values equal pyrender's public readback."""
    import pyrender
    from datagen.render.renderer import GL_FROM_CV
    obj = _object(1, 3, _box_parts([0.5, 0.6, 0.62]), t=[0.0, 0.1, 0.0])
    scene = _scene([obj], eye=[0.25, 0.45, 0.55])
    assert renderer.reader.active
    ours = next(renderer.render(scene))
    gl, seg, cam = renderer._build(scene)
    gl.set_pose(cam, np.asarray(scene.cam2world[0]) @ GL_FROM_CV)
    gl_renderer = renderer.renderer._renderer
    del gl_renderer._read_main_framebuffer          # pyrender's class method again
    try:
        rgba, _ = renderer.renderer.render(gl, flags=pyrender.RenderFlags.RGBA | pyrender.RenderFlags.FLAT)
        codes, depth = renderer.renderer.render(gl, flags=pyrender.RenderFlags.SEG, seg_node_map=seg)
    finally:
        gl_renderer._read_main_framebuffer = renderer.reader._read
    np.testing.assert_array_equal(ours["rgba"], rgba)                      # colour: bit-identical
    np.testing.assert_array_equal(ours["depth_m"] > 0, depth > 0)          # same pixels covered
    np.testing.assert_array_equal(ours["instance"], np.where(ours["table"] | (depth <= 0), 0, codes[:, :, 0]))
    np.testing.assert_array_equal(ours["handle"] | ours["table"], (codes[:, :, 1] == 255) | (codes[:, :, 2] == 255))
    # depth from the single-sampled framebuffer vs pyrender's resolve of the 4x one: the same
    # surfaces, within a few steps of the 24-bit depth buffer (a few micrometres at 2 m)
    np.testing.assert_allclose(ours["depth_m"], depth, rtol=1e-5, atol=0)


def test_every_instance_has_a_meta_line_even_when_hidden(renderer):
    a = _object(1, 1, _box_parts([0.3, 0.9, 0.3]), t=[0.0, 0.135, 0])
    hidden = _object(2, 4, _box_parts([0.3, 0.9, 0.3]), t=[3.0, 0.135, 0])  # out of view
    c = _object(3, 0, _box_parts([0.5, 0.5, 0.7]), t=[0.15, 0.1, 0.0])
    scene = _scene([a, hidden, c], eye=[0.0, 0.6, 0.6])
    passes = next(renderer.render(scene))
    labels = view_labels(passes, scene.objects, scene.cam2world[0], INTR.K, 20)
    assert [(m.inst_id, m.class_id) for m in labels["meta"]] == [(1, 1), (2, 4), (3, 0)]
    assert set(np.unique(labels["mask"])) == {1, 3, 255}
    assert labels["label"]["instance_ids"] == [1]


def test_parts_meeting_at_equal_depth_draw_in_the_order_they_were_added(renderer):
    """Two parts of one object share its pose; where they meet at equal depth the first drawn
    wins the pixel. The draw order breaks such ties by the order the parts were added, whatever
    the order of pyrender's node set (which follows memory addresses)."""
    import pyrender
    box = trimesh.creation.box(extents=[0.6, 0.6, 0.6])
    first, second = Material((0.9, 0.1, 0.1, 1.0), 0.0, 0.6), Material((0.1, 0.1, 0.9, 1.0), 0.0, 0.6)
    obj = _object(1, 3, [("body", box), ("label", box.copy())], t=[0.0, 0.09, 0.0])
    obj = SceneObject(*[getattr(obj, f) for f in ("inst_id", "class_id", "synset", "model_id", "parts",
                                                  "extents", "scale_m", "R_obj2world", "t_obj2world_m")],
                      (first, second))
    scene = _scene([obj], eye=[0.3, 0.5, 0.6])
    pixels = []
    for order in (list, lambda nodes: list(reversed(list(nodes)))):
        gl, _, cam_node = renderer._build(scene)
        gl._mesh_nodes = order(gl._mesh_nodes)     # what pyrender iterates to draw
        gl.set_pose(cam_node, np.asarray(scene.cam2world[0]) @ GL_FROM_CV)
        rgba, _ = renderer.renderer.render(gl, flags=pyrender.RenderFlags.RGBA | pyrender.RenderFlags.FLAT)
        pixels.append(rgba.copy())
    np.testing.assert_array_equal(pixels[0], pixels[1])
    on_object = next(renderer.render(scene))["instance"] == 1
    assert on_object.sum() > 1000
    red, blue = (pixels[0][on_object][:, c].astype(int) for c in (0, 2))
    assert np.all(red > blue)                       # the body (added first) everywhere
