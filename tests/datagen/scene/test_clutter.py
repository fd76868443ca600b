"""configs/datagen/clutter.yaml: varied distractor shapes, exact labels where distractors hide
objects, and default scenes that sample exactly as before the clutter keys existed."""

import dataclasses
import hashlib
import os

import numpy as np
import pytest
from clitools import run_cli
from datagen.config import DEFAULTS, RULES, render_setup
from datagen.scene.clutter import CLUTTER_KINDS, LOOKALIKES, sample_clutter_shape
from datagen.worker import SceneWorker
from nocs.config import resolve_config
from nocs.dataset_io import read_mask
from nocs.label_io import load_label

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
CLUTTER_YAML = os.path.join(ROOT, "configs", "datagen", "clutter.yaml")


def scene_digest(scene):
    """sha256 of a sampled Scene's plain data (instances, meshes, poses, materials, cameras,
    table, lights, background), independent of the renderer."""
    h = hashlib.sha256()
    for o in scene.objects:
        h.update(f"{o.inst_id} {o.class_id} {o.synset}/{o.model_id} {o.scale_m!r}".encode())
        h.update(np.asarray(o.R_obj2world, np.float64).tobytes())
        h.update(np.asarray(o.t_obj2world_m, np.float64).tobytes())
        h.update(repr(o.materials).encode())
        for _, mesh in o.parts:
            h.update(np.asarray(mesh.vertices, np.float64).tobytes())
    for c in scene.cam2world:
        h.update(np.asarray(c, np.float64).tobytes())
    h.update(scene.table_texture.tobytes())
    h.update(scene.background.tobytes())
    h.update(repr(scene.lights).encode())
    h.update(repr((scene.table_size_m, scene.ambient, scene.shadow_strength, scene.table_material)).encode())
    return h.hexdigest()


def _config(path=None, overrides=(), width=160, height=120):
    return resolve_config(DEFAULTS, path, [f"image.width={width}", f"image.height={height}", *overrides], RULES)


def test_default_scenes_sample_byte_for_byte_as_before_the_clutter_keys():
    # digests made by the code of 1d5d672 (before this change), same config and seed
    cfg = _config(overrides=["seed=11", "scene.distractors=[2,2]"])
    worker = SceneWorker(render_setup(cfg, "unused"), None)
    assert [scene_digest(worker.sample(i)) for i in range(3)] == [
        "6a8b03f54307623b6e5db0af6b466d751d243cff5b51a0c1fedae669428492eb",
        "4d77efceba8370f33ac340a031cc4617e8106084b5e5bdb6ce0b02ee7de871e0",
        "99d94d6a6c7fb99a41603446c9bee5c2e8f4cf0f40c37ea3398bb56103ac0bc3"]


@pytest.mark.parametrize("kind", CLUTTER_KINDS)
def test_every_shape_kind_is_a_normalised_closed_solid_made_the_same_by_the_same_seed(kind):
    for seed in range(12):
        model_id, mesh = sample_clutter_shape(np.random.default_rng(seed), (kind,))
        again_id, again = sample_clutter_shape(np.random.default_rng(seed), (kind,))
        assert model_id == again_id and model_id.startswith(kind + "-")
        np.testing.assert_array_equal(mesh.vertices, again.vertices)
        lo, hi = mesh.bounds
        np.testing.assert_allclose(lo + hi, 0, atol=1e-9)
        assert np.linalg.norm(hi - lo) == pytest.approx(1.0)
        assert mesh.volume > 0 and np.isfinite(mesh.vertices).all()
    ids = {sample_clutter_shape(np.random.default_rng(s), (kind,))[0] for s in range(12)}
    assert len(ids) > 6                                       # different seeds, different shapes


def test_look_alikes_cover_the_categories_shapes():
    assert set(LOOKALIKES) == {"can", "bottle", "bowl", "mug_body", "camera_box", "laptop_slab"}
    flat = [m.extents[1] / max(m.extents[0], m.extents[2])
            for m in (sample_clutter_shape(np.random.default_rng(s), ("flat",))[1] for s in range(10))]
    assert max(flat) < 0.2                                    # 'flat' things are flat


def _clutter_cfg(seed):
    return _config(CLUTTER_YAML, [f"seed={seed}", "scene.views=2"], 200, 150)


def test_distractors_hide_objects_and_the_labels_follow_what_shows():
    """Per view of clutter scenes: each object's pixels in the mask are its pixels rendered
    without the distractors minus those a distractor covers in front of it; the label lists the
    category objects that show (class 0 never), with their mask's box."""
    mostly_hidden = 0      # objects a tenth of which or more the distractors hide
    for seed in (1, 2, 3, 4, 5):
        cfg = _clutter_cfg(seed)
        worker = SceneWorker(render_setup(cfg, "unused"), None)
        scene = worker.sample(0)
        distractors = [o for o in scene.objects if o.class_id == 0]
        assert 5 <= len(distractors) <= 30 and all(o.synset == "distractor" for o in distractors)
        alone = dataclasses.replace(scene, objects=tuple(o for o in scene.objects if o.class_id > 0))
        for (rgb, passes, labels), bare in zip(worker.view_outputs(scene), worker.renderer.render(alone)):
            mask, label = labels["mask"], labels["label"]
            classes = {m.inst_id: m.class_id for m in labels["meta"]}
            assert len(labels["meta"]) == len(scene.objects)
            for o in alone.objects:
                own = bare["instance"] == o.inst_id
                shown = mask == o.inst_id
                assert not (shown & ~own).any()               # nothing shows that was not there
                covered = own & ~shown
                assert all(classes[i] == 0 for i in np.unique(mask[covered]) if i != 255)
                # what covers it is a distractor in front of it
                assert (passes["depth_m"][covered] <= bare["depth_m"][covered] + 1e-6).all()
                mostly_hidden += bool(own.any() and covered.sum() >= 0.1 * own.sum())
            shown_ids = sorted(int(i) for i in np.unique(mask) if i != 255 and classes[int(i)] > 0)
            assert sorted(label["instance_ids"]) == shown_ids
            assert all(c > 0 for c in label["class_ids"])
            for inst, (y0, x0, y1, x1) in zip(label["instance_ids"], label["bboxes"]):
                rows, cols = np.nonzero(mask == inst)
                assert (y0, x0, y1, x1) == (rows.min(), cols.min(), rows.max() + 1, cols.max() + 1)
            distractor_pixels = np.isin(mask, [i for i, c in classes.items() if c == 0])
            assert not labels["coord_foreground"][distractor_pixels].any()   # no NOCS on class 0
        worker.close()
    assert mostly_hidden >= 2                                 # and some objects were hidden


def test_the_clutter_config_renders_and_verifies_through_the_command_line(tmp_path):
    out = tmp_path / "clutter"
    proc = run_cli("datagen", "render", "--scenes", 1, "--views-per-scene", 2, "--size", "160x120",
                   "--out", out, "--config", CLUTTER_YAML, "--quiet", "--workers", 1)
    assert proc.returncode == 0, proc.stderr[-2000:]
    meta = (out / "00000" / "0000_meta.txt").read_text().split("\n")
    distractor_lines = [line for line in meta if line.split(" ")[1:2] == ["0"]]
    assert len(distractor_lines) >= 5
    for view in ("0000", "0001"):
        label = load_label(str(out / "00000" / f"{view}_label.pkl"))
        assert 0 not in list(label["class_ids"])
        assert set(label["instance_ids"]) <= set(np.unique(read_mask(str(out / "00000" / f"{view}_mask.png"))))
    proc = run_cli("datagen", "verify", out)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


def test_built_in_photos_and_a_background_folder_together_are_refused(tmp_path):
    (tmp_path / "bg").mkdir()
    proc = run_cli("datagen", "render", "--scenes", 1, "--out", tmp_path / "out", "--size", "64x48",
                   "--backgrounds", tmp_path / "bg", "backgrounds.photos=training")
    from clitools import assert_one_line_error
    assert_one_line_error(proc, "backgrounds.photos", "one source of backgrounds")
    assert not (tmp_path / "out").exists()
