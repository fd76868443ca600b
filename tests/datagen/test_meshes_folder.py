"""FolderMeshSource: layouts, normalisation into the NOCS frame, broken files, lazy loading."""

import warnings

import numpy as np
import pytest
import trimesh

from datagen.meshes import FolderMeshSource, load_normalised_mesh
from nocs.errors import DataError

NAN_OBJ = "v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 2 3 4\nf 1 2 4\n"
TRUNCATED_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n"  # cut off after its vertices
GARBAGE_OBJ = "this is not\na mesh at all\n"


def box(extents, offset):
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(offset)
    return mesh


def write(path, mesh_or_text):
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(mesh_or_text, str):
        path.write_text(mesh_or_text)
    else:
        mesh_or_text.export(path)
    return path


@pytest.fixture
def folder(tmp_path):
    """A NOCS obj_models tree, category folders (OBJ, PLY, GLB) and a REAL-style file."""
    root = tmp_path / "meshes"
    write(root / "obj_models/train/02876657/aaa111/model.obj", box([1, 4, 1], [3, 2, 1]))
    write(root / "obj_models/val/02876657/bbb222/model.obj", box([1, 3, 1], [0, 0, 0]))
    write(root / "mug/white mug.ply", box([2, 2, 3], [10, -5, 7]))
    write(root / "camera/sub/cam.glb", box([3, 2, 1], [0, 0, 0]))
    write(root / "obj_models/real_test/can_red_norm.obj", box([1, 2, 1], [0, 1, 0]))
    write(root / "other/chair.obj", box([1, 1, 1], [0, 0, 0]))  # no category: left out
    return root


def test_index_layouts_and_names(folder):
    src = FolderMeshSource(folder)
    assert src.class_ids() == [1, 3, 4, 6]
    assert src.model_names(1) == ["02876657/aaa111", "02876657/bbb222"]
    assert src.model_names(6) == ["mug/white_mug"]
    assert src.model_names(3) == ["camera/sub/cam"]
    assert src.model_names(4) == ["can_red_norm"]
    assert len(src) == 5


@pytest.mark.parametrize("class_id, extents", [(1, None), (6, [2, 2, 3]), (3, [3, 2, 1]), (4, [1, 2, 1])])
def test_normalised_into_nocs_frame(folder, class_id, extents):
    src = FolderMeshSource(folder)
    m = src.sample(class_id, np.random.default_rng(0))
    assert m.class_id == class_id and m.part_names == ("model",)
    v = np.asarray(m.mesh.vertices)
    np.testing.assert_allclose((v.min(0) + v.max(0)) / 2, 0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(v.max(0) - v.min(0)), 1, atol=1e-9)
    np.testing.assert_allclose(m.extents, v.max(0) - v.min(0), atol=1e-9)
    if extents is not None:  # orientation kept: the extents keep their axes
        np.testing.assert_allclose(m.extents, np.array(extents) / np.linalg.norm(extents), atol=1e-6)


def test_sampling_is_a_function_of_the_rng_and_cached(folder):
    src = FolderMeshSource(folder, cache_size=1)
    names = [src.sample(1, np.random.default_rng(s)).model_name for s in range(12)]
    assert set(names) == {"02876657/aaa111", "02876657/bbb222"}
    other = FolderMeshSource(folder)
    assert names == [other.sample(1, np.random.default_rng(s)).model_name for s in range(12)]
    a = other.sample(6, np.random.default_rng(0))
    assert other.sample(6, np.random.default_rng(1)) is a  # cached, not reloaded


@pytest.mark.parametrize("text, problem", [
    (GARBAGE_OBJ, "no triangles"), (TRUNCATED_OBJ, "unreadable"), (NAN_OBJ, "non-finite"),
    ("v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n", "zero extent"), ("", "no triangles"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "zero extent along z"),
])
def test_broken_file_raise_mode(tmp_path, text, problem):
    bad = write(tmp_path / "bowl" / "bad.obj", text)
    write(tmp_path / "bowl" / "good.obj", box([2, 1, 2], [0, 0, 0]))
    src = FolderMeshSource(tmp_path, on_error="raise")  # lazy: constructing does not load
    with pytest.raises(DataError) as err:
        for seed in range(20):
            src.sample(2, np.random.default_rng(seed))
    assert err.value.path == str(bad) and problem in err.value.problem
    assert str(err.value).startswith(str(bad) + ": ") and "\n" not in str(err.value)
    with pytest.raises(DataError):
        load_normalised_mesh(bad)


def test_broken_files_skip_mode_warns_once_and_leaves_them_out(tmp_path):
    for name, text in [("garbage", GARBAGE_OBJ), ("truncated", TRUNCATED_OBJ), ("nan", NAN_OBJ)]:
        write(tmp_path / "bowl" / f"{name}.obj", text)
    write(tmp_path / "bowl" / "good.obj", box([2, 1, 2], [0, 0, 0]))
    src = FolderMeshSource(tmp_path, on_error="skip")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        names = {src.sample(2, np.random.default_rng(s)).model_name for s in range(40)}
    assert names == {"bowl/good"}
    messages = [str(w.message) for w in caught]
    assert len(messages) == 3 and len(set(messages)) == 3
    assert any("nan.obj" in m and "non-finite" in m for m in messages)
    broken = {str(tmp_path / "bowl" / f"{n}.obj") for n in ("garbage", "truncated", "nan")}
    assert set(src.check_all()) == broken


def test_folder_without_usable_meshes_is_a_data_error(tmp_path):
    with pytest.raises(DataError, match="no mesh files"):
        FolderMeshSource(tmp_path)
    with pytest.raises(DataError, match="not found"):
        FolderMeshSource(tmp_path / "missing")
    write(tmp_path / "can" / "bad.obj", NAN_OBJ)
    src = FolderMeshSource(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(DataError, match="no usable mesh of class 4"):
            src.sample(4, np.random.default_rng(0))
    with pytest.raises(DataError, match="no mesh of class 1"):
        src.sample(1, np.random.default_rng(0))
    with pytest.raises(ValueError):
        FolderMeshSource(tmp_path, on_error="ignore")


@pytest.mark.parametrize("scale, words", [(1e-200, "too small"), (1e200, "too large")])
def test_absurd_scales_are_named_not_normalised_to_infinity(tmp_path, scale, words):
    """A 1e-200 box used to normalise to infinite vertices (squared extents underflow to 0) and a
    1e200 one was called 'zero extent' (they overflow): both are refused with their true size."""
    verts = trimesh.creation.box(extents=[1, 2, 3]).vertices * scale
    faces = trimesh.creation.box(extents=[1, 2, 3]).faces
    path = write(tmp_path / "mug" / "tiny_or_huge.obj",
                 "".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in verts)
                 + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    with pytest.raises(DataError) as err:
        load_normalised_mesh(path)
    assert err.value.path == str(path) and words in err.value.problem
    assert f"{scale * np.sqrt(14):.3g}" in err.value.problem and "zero extent" not in err.value.problem
    from datagen.meshes import normalise_parts
    with pytest.raises(ValueError, match=words):
        normalise_parts([("m", trimesh.Trimesh(verts, faces, process=False))])


def test_normalisation_is_exact_near_the_usable_limits():
    from datagen.meshes import normalise_parts
    box = trimesh.creation.box(extents=[1, 2, 3])
    for scale in (2e-9, 2e8):
        parts, extents = normalise_parts([("m", trimesh.Trimesh(box.vertices * scale, box.faces, process=False))])
        assert np.all(np.isfinite(parts[0][1].vertices))
        np.testing.assert_allclose(extents, np.array([1, 2, 3]) / np.sqrt(14), rtol=1e-12)


OWN_TABLE = "categories:\n  - {name: box, symmetry: 2}\n  - {name: cup, symmetry: continuous}\n"
TINY = ["--size", "64x48", "--quiet", "--views-per-scene", "1", "camera.distance_m=[0.6,0.7]",
        "scene.distractors=[0,0]"]


def test_a_nested_and_a_flat_file_of_one_derived_id_keep_their_own_models(tmp_path):
    """box/s1/m.obj and box/s1_m.obj would both be 's1_m': each gets its own id (with its path's
    digest), obj_models holds both models and scene.json's extents follow each id; ids no two
    files share stay as derived (box/plain.obj -> plain)."""
    from clitools import run_cli
    meshes = tmp_path / "meshes"
    write(meshes / "box/s1/m.obj", box([0.1, 0.02, 0.02], [0, 0, 0]))
    write(meshes / "box/s1_m.obj", box([0.02, 0.1, 0.05], [0, 0, 0]))
    write(meshes / "box/plain.obj", box([0.05, 0.05, 0.05], [0, 0, 0]))
    (meshes / "meshes.yaml").write_text("up_axis: y\nunits: m\n")
    (tmp_path / "cats.yaml").write_text("categories:\n  - {name: box, symmetry: 2}\n")
    out = tmp_path / "out"
    proc = run_cli("datagen", "render", "--categories", tmp_path / "cats.yaml", "--meshes", meshes,
                   "--scenes", 4, "--out", out, "scene.objects=[3,3]", *TINY)
    assert proc.returncode == 0, proc.stderr[-2000:]
    ids = sorted(p.name for p in (out / "obj_models" / "out" / "box").iterdir())
    assert len(ids) == 3 and "plain" in ids, ids
    assert sorted(i for i in ids if i != "plain") == sorted(
        i for i in ids if i.startswith("s1_m-") and len(i) == len("s1_m-") + 8)
    import json
    extents = {}
    for scene in sorted(out.glob("0000*/scene.json")):
        for obj in json.loads(scene.read_text())["objects"]:
            extents.setdefault(obj["model_id"], set()).add(tuple(np.round(obj["extents"], 6)))
    assert set(extents) == set(ids) and all(len(v) == 1 for v in extents.values()), extents
    bboxes = {i: (out / "obj_models" / "out" / "box" / i / "bbox.txt").read_text() for i in ids}
    assert len(set(bboxes.values())) == 3


def test_unused_folders_and_categories_without_meshes_are_named(tmp_path):
    """A folder of no category (stuff/) and a declared category with no meshes (cup) each give
    one warning line naming it; the render goes on with box. No mesh of any category asked for
    is a one-line error, nothing written."""
    from clitools import assert_one_line_error, run_cli
    meshes = tmp_path / "meshes"
    write(meshes / "box/a.obj", box([0.1, 0.05, 0.05], [0, 0, 0]))
    write(meshes / "stuff/x.obj", box([0.1, 0.05, 0.05], [0, 0, 0]))
    write(meshes / "stuff/deep/y.obj", box([0.1, 0.05, 0.05], [0, 0, 0]))
    (meshes / "meshes.yaml").write_text("up_axis: y\nunits: m\n")
    (tmp_path / "cats.yaml").write_text(OWN_TABLE)
    out = tmp_path / "out"
    proc = run_cli("datagen", "render", "--categories", tmp_path / "cats.yaml", "--meshes", meshes,
                   "--scenes", 1, "--out", out, *TINY)
    assert proc.returncode == 0, proc.stderr[-2000:]
    warned = [line for line in proc.stderr.splitlines() if line.startswith("warning: ")]
    assert len(warned) == 2, proc.stderr
    assert str(meshes / "stuff") in warned[0] and "2 mesh files of no category" in warned[0]
    assert "box, cup" in warned[0] and "left out" in warned[0]
    assert warned[1].endswith("no meshes of category cup: it is not rendered")
    meta = (out / "00000" / "0000_meta.txt").read_text().split()
    assert "box" in meta and "cup" not in meta
    proc = run_cli("datagen", "render", "--categories", tmp_path / "cats.yaml", "--meshes", meshes,
                   "--scenes", 1, "--out", tmp_path / "out2", "scene.classes=[2]", *TINY)
    assert_one_line_error(proc, str(meshes), "no meshes of any category asked for (cup)")
    assert not (tmp_path / "out2").exists()


TEXTURED_OBJ = ("mtllib {mtl}\nusemtl a\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nvt 0 0\nvt 1 0\n"
                "vt 0 1\nvt {last}\nf 1/1 3/3 2/2\nf 1/1 4/4 3/3\nf 1/1 2/2 4/4\nf 2/2 3/3 4/4\n")


def test_textures_trimesh_drops_and_non_finite_uv_are_named(tmp_path):
    """A texture named by an absolute path, one outside the mesh's folder and uv of NaN / inf
    each give one warning line naming the mesh (and the texture); the models are rendered
    without those textures, and no non-finite number reaches obj_models."""
    import cv2
    from clitools import run_cli
    meshes = tmp_path / "meshes"
    (meshes / "box").mkdir(parents=True)
    (meshes / "cup").mkdir()
    elsewhere = tmp_path / "elsewhere.png"
    for png in (elsewhere, meshes / "cup" / "in.png"):
        cv2.imwrite(str(png), np.full((8, 8, 3), 200, np.uint8))
    for mesh, texture in (("box/abs", str(elsewhere)), ("box/up", "../../elsewhere.png"),
                          ("cup/nan", "in.png")):
        (meshes / f"{mesh}.mtl").write_text(f"newmtl a\nKd 1 1 1\nmap_Kd {texture}\n")
        last = "nan inf" if mesh == "cup/nan" else "1 1"
        (meshes / f"{mesh}.obj").write_text(TEXTURED_OBJ.format(mtl=mesh.split("/")[1] + ".mtl", last=last))
    (meshes / "meshes.yaml").write_text("up_axis: y\nunits: m\n")
    (tmp_path / "cats.yaml").write_text(OWN_TABLE)
    out = tmp_path / "out"
    proc = run_cli("datagen", "render", "--categories", tmp_path / "cats.yaml", "--meshes", meshes,
                   "--scenes", 3, "--out", out, "scene.objects=[3,3]", "materials.source=mesh", *TINY)
    assert proc.returncode == 0, proc.stderr[-2000:]
    warned = sorted(line for line in proc.stderr.splitlines() if line.startswith("warning: "))
    assert len(warned) == 3, proc.stderr
    assert str(meshes / "box" / "abs.obj") in warned[0] and f"{elsewhere} is an absolute path" in warned[0]
    assert str(meshes / "box" / "up.obj") in warned[1] and "../../elsewhere.png is outside the mesh's folder" in warned[1]
    assert str(meshes / "cup" / "nan.obj") in warned[2] and "non-finite (NaN or inf) texture coordinates" in warned[2]
    models = list((out / "obj_models").rglob("model.obj"))
    assert any("cup" in str(m) for m in models), models
    for model in models:
        text = model.read_text().lower()
        assert "nan" not in text and "inf" not in text and "vt " not in text, model


def test_a_mesh_without_a_handle_part_in_a_handle_category_is_named(tmp_path):
    """cup has the handle rule: its OBJ (no handle part) gives one warning line naming it and is
    labelled as having no handle information (visible, symmetry none); its GLB with a 'handle'
    mesh gives no warning."""
    import pickle
    from clitools import run_cli
    meshes = tmp_path / "meshes"
    write(meshes / "cup/plain.obj", trimesh.creation.cylinder(radius=0.04, height=0.1, sections=16))
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.cylinder(radius=0.04, height=0.1, sections=16), geom_name="body")
    scene.add_geometry(box([0.02, 0.05, 0.01], [0.05, 0, 0]), geom_name="handle")
    scene.export(meshes / "cup" / "handled.glb")
    (meshes / "meshes.yaml").write_text("up_axis: z\nunits: m\n")
    (tmp_path / "cats.yaml").write_text("categories:\n  - {name: cup, symmetry: continuous, handle: true}\n")
    out = tmp_path / "out"
    proc = run_cli("datagen", "render", "--categories", tmp_path / "cats.yaml", "--meshes", meshes,
                   "--scenes", 2, "--out", out, "scene.objects=[3,3]", *TINY)
    assert proc.returncode == 0, proc.stderr[-2000:]
    warned = [line for line in proc.stderr.splitlines() if line.startswith("warning: ")]
    assert len(warned) == 1 and str(meshes / "cup" / "plain.obj") in warned[0], proc.stderr
    assert "no handle part" in warned[0] and "handle visible (symmetry none" in warned[0]
    plain = 0
    for scene in ("00000", "00001"):
        with open(out / scene / "0000_label.pkl", "rb") as f:
            label = pickle.load(f)
        for model, hv, order in zip(label["model_list"], label["handle_visibility"], label["symmetry_orders"]):
            if model == "plain":
                plain += 1
                assert hv == 1 and order == 1
    assert plain, "the plain cup was not labelled"


def test_with_the_nocs_table_a_box_folder_and_a_mug_without_handle_are_each_one_warning(tmp_path):
    """The default table (the NOCS six): `box/` names no category (left out) and a mug OBJ has no
    handle part; each is one warning line naming the folder or the file, said once."""
    from clitools import run_cli
    meshes = tmp_path / "meshes"
    write(meshes / "box/a.obj", box([0.1, 0.05, 0.05], [0, 0, 0]))
    write(meshes / "mug/plain.obj", trimesh.creation.cylinder(radius=0.04, height=0.1, sections=16))
    (meshes / "meshes.yaml").write_text("up_axis: z\nunits: m\n")
    proc = run_cli("datagen", "render", "--meshes", meshes, "--scenes", 2, "--out", tmp_path / "out",
                   "scene.objects=[2,2]", *TINY)
    assert proc.returncode == 0, proc.stderr[-2000:]
    warned = [line for line in proc.stderr.splitlines() if line.startswith("warning: ")]
    about_box = [line for line in warned if str(meshes / "box") in line]
    about_mug = [line for line in warned if str(meshes / "mug") in line]
    assert len(about_box) == 1 and "1 mesh file of no category" in about_box[0] and "left out" in about_box[0]
    assert len(about_mug) == 1 and str(meshes / "mug" / "plain.obj") in about_mug[0]
    assert "has the handle rule but this mesh has no handle part" in about_mug[0]
    others = set(warned) - set(about_box) - set(about_mug)     # the five categories without meshes
    assert sorted(line.rsplit("category ", 1)[1] for line in others) == [
        f"{name}: it is not rendered" for name in ("bottle", "bowl", "camera", "can", "laptop")]
