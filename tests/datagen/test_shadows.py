"""Contact shadows: darker surface right under an object, nothing else touched (labels included)."""

import copy
import os

import numpy as np
import pytest
import trimesh

from clitools import tree_digest
from datagen.render.composite import over_background
from datagen.config import DEFAULTS
from datagen.scene.materials import sample_table_material
from datagen.run import render_dataset
from datagen.scene.sampling import look_at_cam2world
from datagen.scene.description import Light, Material, Scene, SceneObject
from datagen.render.shadows import apply_contact_shadows, shadow_occlusion, shadow_stamp
from nocs.cameras import CAMERA

INTR = CAMERA.resized(320, 240)


def _can(t_xz, scale=0.15):
    mesh = trimesh.creation.cylinder(radius=0.25, height=0.9, sections=32)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    extents = np.ptp(mesh.vertices, axis=0)
    mesh.apply_scale(1 / np.linalg.norm(extents))
    extents = extents / np.linalg.norm(extents)
    t = np.array([t_xz[0], 0.5 * scale * extents[1], t_xz[1]])
    return SceneObject(1, 4, "x", "can", (("can", mesh),), extents, scale, np.eye(3), t,
                       (Material((0.8, 0.8, 0.8, 1.0), 0.0, 0.5),))


def test_stamp_is_darkest_under_the_object_and_zero_beyond_it():
    obj = _can((0.0, 0.0))
    stamp = shadow_stamp(obj.parts, obj.scale_m, 0.5, 0.35)
    assert stamp.occlusion.max() == pytest.approx(0.5, abs=1e-6)
    middle = stamp.occlusion.shape[0] // 2
    assert stamp.occlusion[middle, middle] > 0.45
    assert stamp.occlusion[0, 0] < 0.01 and stamp.occlusion[middle, 0] < 0.02


def test_shadows_darken_the_table_around_the_base_only():
    from datagen.render.renderer import SceneRenderer
    obj = _can((0.0, 0.0))
    rng = np.random.default_rng(0)
    pose = look_at_cam2world(np.array([0.0, 0.45, 0.5]), np.array([0.0, 0.03, 0.0]), 0.0)
    scene = Scene(0, (0, 0), (obj,), (2.0, 2.0), np.full((8, 8, 3), 200, np.uint8),
                  sample_table_material(rng), (Light("directional", (1, 1, 1), 0.5, np.eye(4)),), 0.5,
                  np.zeros((240, 320, 3), np.uint8), (pose,))
    renderer = SceneRenderer(320, 240, INTR)
    try:
        passes = next(renderer.render(scene))
    finally:
        renderer.close()
    rgb = over_background(passes["rgba"], scene.background)
    stamp = shadow_stamp(obj.parts, obj.scale_m, 0.5, 0.35)
    occlusion = shadow_occlusion([stamp], [obj], pose, INTR.K, 320, 240)
    surface = passes["table"] & (passes["instance"] == 0)
    shaded = apply_contact_shadows(rgb, occlusion, surface)
    assert np.array_equal(shaded[~surface], rgb[~surface])           # objects, background: untouched
    near = surface & (occlusion > 0.25)
    far = surface & (occlusion == 0)
    assert near.sum() > 50 and far.sum() > 1000
    ratio = shaded[near].astype(float).mean() / rgb[near].astype(float).mean()
    assert ratio < 0.72
    assert np.array_equal(shaded[far], rgb[far])
    # the darkest ring hugs the base: nearer pixels are darker
    assert occlusion[near].mean() > occlusion[surface & (occlusion > 0) & ~near].mean()


def test_the_switch_changes_colour_only(tmp_path):
    cfg = copy.deepcopy(DEFAULTS)
    cfg["image"]["width"], cfg["image"]["height"] = 160, 120
    cfg["scene"]["views"], cfg["seed"] = 2, 3
    off = copy.deepcopy(cfg)
    off["shadows"]["enabled"] = False
    render_dataset(cfg, str(tmp_path / "on" / "train"), 1, progress=False)
    render_dataset(off, str(tmp_path / "off" / "train"), 1, progress=False)
    on, no = tree_digest(tmp_path / "on" / "train"), tree_digest(tmp_path / "off" / "train")
    differ = sorted(k for k in on if on[k] != no[k])
    assert "00000/0000_color.png" in differ and "00000/0001_color.png" in differ
    assert set(differ) <= {"manifest.json", "00000/0000_color.png", "00000/0001_color.png",
                           "00000/files.json"}       # the done-record holds the colour files' sizes
