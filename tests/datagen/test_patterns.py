"""Patterns on procedural objects (materials.pattern_probability): off by default without a draw,
visible in the rendered pixels when on."""

import numpy as np
import pytest

from datagen.config import DEFAULTS, render_setup
from datagen.scene.materials import (PATTERNS, cylindrical_uv, object_materials, pattern_texture,
                               sample_object_material, wrapped_uv)
from datagen.meshes import procedural_mesh
from datagen.worker import SceneWorker
from nocs.dataset_io import read_color, read_mask


def test_off_by_default_and_then_no_random_number_is_drawn():
    parts = procedural_mesh(6, 0).parts               # a mug: body and handle
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    with_default = object_materials(a, parts, 6, DEFAULTS["materials"])
    expected = tuple(sample_object_material(b) for _ in parts)    # what a scene drew until now
    assert with_default == expected and all(m.pattern == () for m in with_default)
    assert a.uniform() == b.uniform()                             # and no draw more


def test_every_pattern_has_two_colours_and_handles_stay_plain():
    for kind in PATTERNS:
        texture = pattern_texture((kind, 3), (0.2, 0.6, 0.3, 1.0))
        assert texture.shape == (256, 256, 3) and len(np.unique(texture.reshape(-1, 3), axis=0)) >= 2
        assert (texture.reshape(-1, 3) == [51, 153, 76]).all(1).mean() > 0.1   # the base colour shows
    cfg = dict(DEFAULTS["materials"], pattern_probability=1.0)
    body, handle = object_materials(np.random.default_rng(0), procedural_mesh(6, 0).parts, 6, cfg)
    assert body.pattern and body.vertex_bands == () and handle.pattern == ()
    distractor = object_materials(np.random.default_rng(0), procedural_mesh(1, 0).parts, 0, cfg)
    assert all(m.pattern == () for m in distractor)          # class 0: never


def test_uv_wraps_around_the_up_axis_without_a_seam():
    uv = cylindrical_uv(np.array([[1.0, -0.5, 0], [0, 0.5, 1.0], [-1.0, 0, 0]]))
    np.testing.assert_allclose(uv, [[0.0, 0.0], [0.25, 1.0], [0.5, 0.5]])
    can = procedural_mesh(4, 0).mesh
    source, uv, faces = wrapped_uv(can.vertices, can.faces)
    np.testing.assert_array_equal(np.asarray(can.vertices)[source][faces], np.asarray(can.vertices)[can.faces])
    v = np.asarray(can.vertices)[source]
    off_axis = np.all(np.hypot(v[faces, 0], v[faces, 2]) > 1e-9, axis=1)  # u is undefined on the axis
    assert np.ptp(uv[faces[off_axis], 0], axis=1).max() < 0.1   # no face spans the whole texture
    assert len(source) > len(can.vertices)                   # the seam's vertices were copied


def _chroma(rgb):
    rgb = np.asarray(rgb, float).reshape(-1, 3)
    return rgb / np.maximum(rgb.sum(1, keepdims=True), 1.0)   # colour without the shading's level


@pytest.mark.parametrize("shading", ["baked", "pbr"])
def test_a_checked_can_shows_both_colours_of_its_checks(tmp_path, small_cfg, shading):
    cfg = small_cfg
    cfg["scene"].update(views=1, objects=[1, 1], distractors=[0, 0], classes=[4])
    cfg["camera"]["distance_m"] = [0.35, 0.4]
    cfg["lighting"]["shading"] = shading
    cfg["materials"].update(pattern_probability=1.0, patterns=["checks"])
    worker = SceneWorker(render_setup(cfg, str(tmp_path)), str(tmp_path))
    material = worker.sample(0).objects[0].materials[0]
    colours = np.unique(pattern_texture(material.pattern, material.base_color).reshape(-1, 3), axis=0)
    assert len(colours) == 2
    worker.render_scene(0)
    rgb, mask = read_color(str(tmp_path / "00000/0000_color.png")), read_mask(str(tmp_path / "00000/0000_mask.png"))
    pixels = _chroma(rgb[mask == 1])
    distances = np.linalg.norm(pixels[:, None] - _chroma(colours)[None], axis=2)
    nearest = distances.argmin(1)
    assert len(pixels) > 300
    assert min(np.mean(nearest == 0), np.mean(nearest == 1)) > 0.15       # both colours show
    assert np.median(distances.min(1)) < 0.05                             # and little else
