"""A user's meshes as authored: up axis, units, their own looks (textures, vertex colours), and the
textures travelling with obj_models/."""

import copy

import numpy as np
import pytest
import trimesh
from PIL import Image

from datagen.config import DEFAULTS, render_setup
from datagen.meshes import FolderMeshSource, procedural_mesh
from datagen.meshes.looks import look_of, mesh_look
from datagen.meshes.orientation import Z_UP_TO_Y_UP, decide_up_axis
from datagen.output.obj_models import model_files
from datagen.worker import SceneWorker
from nocs.dataset_io import read_color, read_mask
from nocs.errors import DataError

CAN_RADIUS_M, CAN_HEIGHT_M = 0.033, 0.115


def z_up_can(scale=1.0):
    """A 330 ml can standing on z (trimesh's cylinders are along z), in metres times `scale`."""
    can = trimesh.creation.cylinder(radius=CAN_RADIUS_M, height=CAN_HEIGHT_M, sections=32)
    can.apply_scale(scale)
    return can


def write(path, mesh):
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    return path


def checker_texture(cells=4, size=64):
    """(size, size, 3) uint8: red and blue squares."""
    index = (np.indices((size, size)) // (size // cells)).sum(0) % 2
    return np.where(index[..., None] == 1, [220, 20, 20], [20, 20, 220]).astype(np.uint8)


def textured_box(extents=(0.12, 0.08, 0.06)):
    """A box whose every face shows the whole checker texture (uv per face corner)."""
    box = trimesh.creation.box(extents=extents)
    box = box.subdivide()  # faces stay planar; more vertices for the unwrap below
    box = trimesh.Trimesh(box.vertices[box.faces].reshape(-1, 3), np.arange(3 * len(box.faces)).reshape(-1, 3),
                          process=False)
    normals = np.repeat(box.face_normals, 3, axis=0)
    axis = np.abs(normals).argmax(1)
    others = np.array([[1, 2], [0, 2], [0, 1]])[axis]
    v = box.vertices
    uv = np.stack([v[np.arange(len(v)), others[:, 0]], v[np.arange(len(v)), others[:, 1]]], 1)
    uv = (uv - uv.min(0)) / (uv.max(0) - uv.min(0))
    box.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(checker_texture()))
    return box


def test_a_z_up_can_stands_upright_at_its_true_size_in_m_or_mm(tmp_path):
    write(tmp_path / "can" / "metres.obj", z_up_can())
    write(tmp_path / "can" / "millimetres.ply", z_up_can(1000.0))
    source = FolderMeshSource(tmp_path)
    true_diagonal = float(np.linalg.norm([2 * CAN_RADIUS_M, 2 * CAN_RADIUS_M, CAN_HEIGHT_M]))
    for index in range(2):
        entry = source._index[4][index]
        can = source._load(4, entry)
        height, width = can.extents[1], max(can.extents[0], can.extents[2])
        assert height == pytest.approx(CAN_HEIGHT_M / true_diagonal, rel=1e-6)     # y is up
        assert width == pytest.approx(2 * CAN_RADIUS_M / true_diagonal, rel=1e-3)
        assert can.diagonal_m == pytest.approx(true_diagonal, rel=1e-6)
    line, = source.describe()
    assert line.startswith("meshes can/: 2 files (2 looked at): up z (auto: round about z)")
    assert "m (auto" in line and "mm (auto" in line and "GUESSED" not in line


@pytest.mark.parametrize("class_id", [1, 2, 4, 5, 6])   # bottle, bowl, can, laptop, mug
def test_auto_turns_z_up_procedural_models_upright_and_keeps_y_up_ones(class_id):
    for seed in range(3):
        mesh = procedural_mesh(class_id, seed).mesh
        z_up = mesh.copy()
        z_up.vertices = np.asarray(mesh.vertices) @ Z_UP_TO_Y_UP   # the inverse rotation
        assert decide_up_axis(mesh, "auto").value == "y"
        assert decide_up_axis(z_up, "auto").value == "z"


def test_a_box_is_a_guess_and_a_folder_setting_decides(tmp_path):
    write(tmp_path / "camera" / "box.obj", trimesh.creation.box(extents=[0.05, 0.12, 0.08]))
    guessed = FolderMeshSource(tmp_path)
    assert "GUESSED" in guessed.describe()[0]
    np.testing.assert_allclose(guessed.sample(3, np.random.default_rng(0)).extents,
                               np.array([0.05, 0.12, 0.08]) / np.linalg.norm([0.05, 0.12, 0.08]))
    (tmp_path / "camera" / "meshes.yaml").write_text("up_axis: z\nunits: cm\n")
    told = FolderMeshSource(tmp_path)
    line, = told.describe()
    assert "up z (set)" in line and "cm (set)" in line, line
    model = told.sample(3, np.random.default_rng(0))
    np.testing.assert_allclose(model.extents, np.array([0.05, 0.08, 0.12]) / np.linalg.norm([0.05, 0.12, 0.08]))
    assert model.diagonal_m == pytest.approx(0.01 * np.linalg.norm([0.05, 0.12, 0.08]))


@pytest.mark.parametrize("text, problem", [("up_axis: x\n", "up_axis 'x': expected one of y, z, auto"),
                                           ("upaxis: z\n", "unknown key 'upaxis'"),
                                           ("- z\n", "expected a mapping")])
def test_a_bad_folder_setting_is_an_error_naming_the_file(tmp_path, text, problem):
    write(tmp_path / "can" / "a.obj", z_up_can())
    (tmp_path / "can" / "meshes.yaml").write_text(text)
    with pytest.raises(DataError, match="meshes.yaml") as err:
        FolderMeshSource(tmp_path)
    assert problem in str(err.value)


def test_looks_of_obj_mtl_glb_and_ply(tmp_path):
    box = textured_box()
    for name in ("box.obj", "box.glb"):
        loaded = trimesh.load(write(tmp_path / name, box), force="mesh", process=False)
        look = mesh_look(loaded)
        assert look is not None and look.texture is not None and look.uv.shape == (len(loaded.vertices), 2)
        np.testing.assert_array_equal(np.unique(look.texture.reshape(-1, 3), axis=0),
                                      [[20, 20, 220], [220, 20, 20]])
    coloured = trimesh.creation.box(extents=[1, 2, 3])
    coloured.visual.vertex_colors = np.where(coloured.vertices[:, 1:2] > 0, [0, 200, 0, 255], [200, 0, 200, 255])
    look = mesh_look(trimesh.load(write(tmp_path / "c.ply", coloured), force="mesh", process=False))
    assert sorted(map(tuple, np.unique(look.vertex_rgba, axis=0))) == [(0, 200, 0, 255), (200, 0, 200, 255)]
    assert mesh_look(trimesh.load(write(tmp_path / "plain.obj", trimesh.creation.box()), force="mesh")) is None
    (tmp_path / "red.mtl").write_text("newmtl red\nKd 0.8 0.2 0.1\n")
    (tmp_path / "red.obj").write_text("mtllib red.mtl\nusemtl red\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                                      "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    red = mesh_look(trimesh.load(tmp_path / "red.obj", force="mesh", process=False))
    assert red.texture is None and red.base_color == pytest.approx((0.8, 0.2, 0.1, 1.0), abs=1 / 255)
    assert look_of(procedural_mesh(1, 0).mesh) is None


def _render_one_view(meshes_dir, out, source, shading="baked", class_id=3):
    cfg = copy.deepcopy(DEFAULTS)
    cfg["image"]["width"], cfg["image"]["height"] = 160, 120
    cfg["scene"].update(views=1, objects=[1, 1], distractors=[0, 0], classes=[class_id])
    cfg["camera"]["distance_m"] = [0.35, 0.4]
    cfg["meshes"]["dir"], cfg["materials"]["source"] = str(meshes_dir), source
    cfg["lighting"]["shading"] = shading
    SceneWorker(render_setup(cfg, str(out)), str(out)).render_scene(0)
    rgb, mask = read_color(str(out / "00000" / "0000_color.png")), read_mask(str(out / "00000" / "0000_mask.png"))
    return rgb[mask == 1].astype(int)


def _reds_and_blues(pixels):
    red = (pixels[:, 0] > pixels[:, 2] + 40) & (pixels[:, 0] > pixels[:, 1] + 40)
    blue = (pixels[:, 2] > pixels[:, 0] + 40) & (pixels[:, 2] > pixels[:, 1] + 40)
    return red.mean(), blue.mean()


@pytest.mark.parametrize("shading", ["baked", "pbr"])
def test_the_texture_pattern_is_in_the_rendered_pixels(tmp_path, shading):
    write(tmp_path / "meshes" / "camera" / "box.obj", textured_box())
    pixels = _render_one_view(tmp_path / "meshes", tmp_path / "own", "mixed", shading)
    assert len(pixels) > 200
    red, blue = _reds_and_blues(pixels)
    assert red > 0.2 and blue > 0.2, (red, blue)        # both colours of the checker show
    folder = tmp_path / "own" / "obj_models" / "own" / "02942699" / "camera_box"
    assert sorted(p.name for p in folder.iterdir()) == ["bbox.txt", "model.mtl", "model.obj", "texture.png"]
    assert "map_Kd texture.png" in (folder / "model.mtl").read_text()
    random_pixels = _render_one_view(tmp_path / "meshes", tmp_path / "random", "random", shading)
    red, blue = _reds_and_blues(random_pixels)
    assert min(red, blue) < 0.05                         # a random material has no checker


@pytest.mark.parametrize("shading", ["baked", "pbr"])
def test_vertex_colours_are_rendered_as_authored(tmp_path, shading):
    mesh = trimesh.creation.box(extents=[0.1, 0.14, 0.1]).subdivide().subdivide()
    colours = np.where(mesh.vertices[:, :1] > 0, [220, 20, 20, 255], [20, 20, 220, 255])  # halves in x
    mesh.visual.vertex_colors = colours.astype(np.uint8)
    write(tmp_path / "meshes" / "can" / "painted.ply", mesh)
    red, blue = _reds_and_blues(_render_one_view(tmp_path / "meshes", tmp_path / "out", "mesh", shading, 4))
    assert red > 0.15 and blue > 0.15, (red, blue)


def test_a_written_textured_model_reads_back_with_its_texture(tmp_path):
    write(tmp_path / "meshes" / "camera" / "box.obj", textured_box())
    model = FolderMeshSource(tmp_path / "meshes").sample(3, np.random.default_rng(0))
    folder = tmp_path / "obj_models" / "train" / "02942699" / "box"
    folder.mkdir(parents=True)
    for name, data in model_files(model.parts).items():
        (folder / name).write_bytes(data)
    lines = (folder / "model.obj").read_text().splitlines()    # as SPD's and NOCS's line parsers read
    vertices = np.array([[float(x) for x in l[2:].split(" ")] for l in lines if l[:2] == "v "])
    faces = np.array([[int(i.split("/")[0]) - 1 for i in l[1:].strip().split(" ")] for l in lines if l[0] == "f"])
    np.testing.assert_allclose(vertices * [1, 1, -1], model.mesh.vertices, atol=1e-5)
    np.testing.assert_array_equal(faces, np.asarray(model.mesh.faces)[:, ::-1])
    back = FolderMeshSource(tmp_path / "obj_models").sample(3, np.random.default_rng(0))
    np.testing.assert_allclose(back.mesh.vertices, model.mesh.vertices, atol=1e-5)
    look, original = look_of(back.parts[0][1]), look_of(model.parts[0][1])
    np.testing.assert_array_equal(look.texture, original.texture)
    np.testing.assert_allclose(look.uv, original.uv, atol=1e-6)
