"""obj_models/: files in the layout and frame NOCS's and SPD's loaders read, and read back by --meshes."""

import numpy as np
import trimesh

from datagen.meshes import FolderMeshSource, procedural_mesh
from datagen.meshes.primitives import signed_volume
from datagen.output.obj_models import model_dir, model_files, obj_text, write_obj_models
from datagen.scene.description import SceneObject


def _camera():
    return procedural_mesh(3, 1234)  # asymmetric: the lens looks along +z


def _instance(mesh, model_id="m1"):
    return SceneObject(1, mesh.class_id, "02942699", model_id, mesh.parts, mesh.extents, 0.15,
                       np.eye(3), np.zeros(3), ())


def test_model_obj_is_the_nocs_model_with_z_negated_and_outward_faces(tmp_path):
    mesh = _camera()
    files = model_files(mesh.parts)
    path = tmp_path / "model.obj"
    path.write_bytes(files["model.obj"])
    loaded = trimesh.load(path, force="mesh", process=False)
    original = np.asarray(mesh.mesh.vertices)
    np.testing.assert_allclose(loaded.vertices, original * [1, 1, -1], atol=1e-6)
    assert signed_volume(loaded.vertices, loaded.faces) > 0    # mirrored, winding reversed: outward
    rows = np.array([[float(x) for x in line.split()] for line in files["bbox.txt"].decode().splitlines()])
    np.testing.assert_allclose(rows[0] - rows[1], mesh.extents, atol=1e-8)   # NOCS: bbox[0] - bbox[1]
    np.testing.assert_allclose(rows[0], -rows[1], atol=1e-8)                 # centred


def test_the_folder_source_reads_a_written_tree_back_into_the_same_frame(tmp_path):
    mesh = _camera()
    assert write_obj_models(tmp_path / "obj_models", "train", [_instance(mesh)]) == 2
    source = FolderMeshSource(tmp_path / "obj_models")
    back = source.sample(3, np.random.default_rng(0))
    assert back.model_name == "02942699/m1"
    np.testing.assert_allclose(back.mesh.vertices, mesh.mesh.vertices, atol=1e-5)
    np.testing.assert_allclose(back.extents, mesh.extents, atol=1e-5)
    lens = np.asarray(mesh.part("lens").vertices)
    assert back.mesh.vertices[:, 2].max() > lens[:, 2].max() - 1e-5  # lens still along +z


def test_writing_again_or_from_another_shard_leaves_the_same_bytes(tmp_path):
    mesh = _camera()
    root = tmp_path / "obj_models"
    write_obj_models(root, "val", [_instance(mesh)])
    folder = model_dir(root, "val", "02942699", "m1")
    before = {n: open(f"{folder}/{n}", "rb").read() for n in ("model.obj", "bbox.txt")}
    assert write_obj_models(root, "val", [_instance(mesh)]) == 0     # already there
    (tmp_path / "obj_models" / "val" / "02942699" / "m1" / "bbox.txt").unlink()
    assert write_obj_models(root, "val", [_instance(mesh)]) == 1     # only the missing file
    assert {n: open(f"{folder}/{n}", "rb").read() for n in before} == before
    assert not list(root.rglob(".tmp-*"))


def test_obj_text_lines_parse_with_split_on_single_spaces():
    text = obj_text(np.array([[0.5, -0.25, 1e-7], [1, 2, 3], [4, 5, 6]]), np.array([[0, 1, 2]]))
    lines = text.splitlines()
    assert lines[0].split(" ") == ["v", "0.500000", "-0.250000", "0.000000"]
    assert lines[-1].split(" ") == ["f", "1", "2", "3"]
