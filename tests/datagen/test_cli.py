"""The datagen CLI: render with user meshes and backgrounds, preview, verify, and bad input."""

import os
import pickle

import cv2
import numpy as np
import pytest
import trimesh

import yaml

from clitools import assert_one_line_error, run_cli
from datagen.cli import main, parse_arguments, render_config
from datagen.tools.preview import class_legend
from nocs import categories


def _render(out, *extra):
    return main(["render", "--scenes", "1", "--out", str(out), "--size", "160x120",
                 "--views-per-scene", "2", "--quiet", *extra])


def test_user_meshes_and_backgrounds_and_overrides(tmp_path, capsys):
    meshes = tmp_path / "meshes"
    for name in ("bottle", "can"):
        (meshes / name).mkdir(parents=True)
        trimesh.creation.cylinder(radius=0.2, height=1.0, sections=16).export(meshes / name / "a.obj")
    bgs = tmp_path / "bgs"
    bgs.mkdir()
    cv2.imwrite(str(bgs / "room.png"), np.full((300, 400, 3), (10, 200, 30), np.uint8))
    out = tmp_path / "data"
    assert _render(out, "--meshes", str(meshes), "--backgrounds", str(bgs), "scene.distractors=[0,0]",
                   "scene.classes=[1,4]", "scene.table_size_m=[0.4,0.5]") == 0
    label = pickle.load(open(out / "00000" / "0000_label.pkl", "rb"))
    assert set(label["class_ids"]) <= {1, 4} and len(label["class_ids"]) >= 1
    assert all(m.startswith(("bottle_", "can_")) for m in label["model_list"])
    color = cv2.imread(str(out / "00000" / "0000_color.png"))
    mask = cv2.imread(str(out / "00000" / "0000_mask.png"), cv2.IMREAD_UNCHANGED)
    depth = cv2.imread(str(out / "00000" / "0000_depth.png"), cv2.IMREAD_UNCHANGED)
    beyond = ((mask == 255) & (depth == 0)).astype(np.uint8)  # neither object nor table
    beyond = cv2.erode(beyond, np.ones((3, 3), np.uint8)).astype(bool)  # away from anti-aliased edges
    assert beyond.any() and np.all(np.abs(color[beyond].astype(int) - (10, 200, 30)).max(1) <= 2)
    assert main(["verify", str(out)]) == 0
    assert main(["preview", str(out), "--views", "2"]) == 0
    sheet = cv2.imread(str(out / "preview.png"))
    assert sheet is not None and sheet.shape[0] > 200
    shown = sorted({int(c) for view in ("0000", "0001")
                    for c in pickle.load(open(out / "00000" / f"{view}_label.pkl", "rb"))["class_ids"]})
    assert [n for n, _ in class_legend(categories.NOCS, shown)] == [categories.NOCS.by_id(c).name for c in shown]
    for cid in shown:   # the legend's patch: a solid block of the class's box colour
        solid = np.all(sheet == categories.NOCS.color_rgb(cid)[::-1], axis=2).astype(np.uint8)
        assert cv2.erode(solid, np.ones((8, 8), np.uint8)).any(), categories.NOCS.by_id(cid).name
    said = capsys.readouterr().out
    assert "verify" in said
    for name in ("bottle", "can"):  # trimesh's cylinders stand on z: found and turned upright
        assert f"datagen: meshes {name}/: 1 files (1 looked at): up z (auto: round about z)" in said


def test_a_bad_meshes_yaml_is_a_one_line_error_naming_it(tmp_path, capsys):
    (tmp_path / "meshes" / "can").mkdir(parents=True)
    trimesh.creation.cylinder(radius=0.03, height=0.1).export(tmp_path / "meshes" / "can" / "a.obj")
    (tmp_path / "meshes" / "can" / "meshes.yaml").write_text("units: inches\n")
    with pytest.raises(SystemExit) as err:
        _render(tmp_path / "o", "--meshes", str(tmp_path / "meshes"))
    text = capsys.readouterr().err.strip()
    assert err.value.code == 2 and text.count("\n") == 0
    assert "meshes.yaml" in text and "units 'inches': expected one of m, cm, mm, auto" in text
    assert not os.path.exists(tmp_path / "o")


@pytest.mark.parametrize("args, message", [
    (["--size", "abc"], "--size"),
    (["--shard", "3/2"], "--shard"),
    (["--scenes", "-1"], "--scenes: -1 must be at least 1"),
    (["--scenes", "0"], "--scenes: 0 must be at least 1"),
    (["--views-per-scene", "0"], "--views-per-scene: 0 must be at least 1"),
    (["--workers", "0"], "--workers"),
    (["--background-depth-unit-mm", "nan"], "--background-depth-unit-mm"),
])
def test_bad_arguments_exit_2_before_anything_is_written(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as err:
        main(["render", "--scenes", "1", "--out", str(tmp_path / "o"), *args])
    assert err.value.code == 2 and message in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "o")


def test_print_config_prints_the_resolved_config_and_writes_nothing(tmp_path):
    recipe = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                          "configs", "datagen", "small.yaml")
    out = tmp_path / "o"
    proc = run_cli("datagen", "render", "--config", recipe, "--size", "64x48", "scene.views=3",
                   "--seed", "7", "--out", out, "--print-config")
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    printed = yaml.safe_load(proc.stdout)
    args = parse_arguments(["render", "--config", recipe, "--size", "64x48", "scene.views=3", "--seed", "7",
                            "--print-config"])
    assert printed == render_config(args)
    assert printed["image"] == {**printed["image"], "width": 64, "height": 48}
    assert printed["scene"]["views"] == 3 and printed["seed"] == 7
    assert not out.exists()
    assert_one_line_error(run_cli("datagen", "render", "--out", out), "required: --scenes")
    assert_one_line_error(run_cli("datagen", "render", "--scenes", "1"), "required: --out")
    assert not out.exists()


@pytest.mark.parametrize("override, message", [
    ("scene.views=0", "scene.views = 0: expected an integer 1..10000"),
    ("scene.objects=[4,2]", "scene.objects"),
    ("scene.objects=abc", "scene.objects = 'abc'"),
    ("backgrounds.kind=video", "backgrounds.kind = 'video'"),
    ("camera.intrinsics=0,500,320,240", "camera.intrinsics"),
    ("lighting.ambient=[0.9,0.1]", "lo <= hi"),
])
def test_config_that_cannot_make_a_dataset_is_one_line_before_writing(tmp_path, capsys, override, message):
    with pytest.raises(SystemExit) as err:
        main(["render", "--scenes", "1", "--out", str(tmp_path / "o"), override])
    assert err.value.code == 2
    text = capsys.readouterr().err.strip()
    assert text.count("\n") == 0 and message in text
    assert not os.path.exists(tmp_path / "o")


def test_a_mesh_at_an_absurd_scale_is_a_one_line_error_naming_it(tmp_path, capsys):
    box = trimesh.creation.box(extents=[1, 2, 3])
    mesh_path = tmp_path / "meshes" / "can" / "tiny.obj"
    mesh_path.parent.mkdir(parents=True)
    mesh_path.write_text("".join(f"v {float(x) * 1e-200!r} {float(y) * 1e-200!r} {float(z) * 1e-200!r}\n"
                                 for x, y, z in box.vertices)
                         + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in box.faces))
    with pytest.raises(SystemExit) as err:
        _render(tmp_path / "o", "--meshes", str(tmp_path / "meshes"), "meshes.on_error=raise",
                "scene.classes=[4]")
    text = capsys.readouterr().err.strip()
    assert err.value.code == 2 and text.count("\n") == 0
    assert str(mesh_path) in text and "too small" in text
    assert not os.path.exists(tmp_path / "o" / "00000")


def test_unknown_override_and_missing_folders_are_one_line_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        _render(tmp_path / "o", "scene.nothing=1")
    assert err.value.code == 2 and "scene.nothing" in capsys.readouterr().err
    with pytest.raises(SystemExit) as err:  # an override before a flag reaches the config too
        main(["render", "--scenes", "1", "--out", str(tmp_path / "o"), "scene.nothing=1", "--quiet"])
    assert err.value.code == 2 and "unknown config key" in capsys.readouterr().err
    with pytest.raises(SystemExit) as err:
        main(["render", "--scenes", "1", "--out", str(tmp_path / "o"), "a=1", "--quiet", "stray"])
    assert err.value.code == 2 and "unrecognized arguments: stray" in capsys.readouterr().err
    with pytest.raises(SystemExit) as err:
        _render(tmp_path / "o2", "--backgrounds", str(tmp_path / "none"))
    assert err.value.code == 2
    text = capsys.readouterr().err.strip()
    assert text.count("\n") == 0 and "none" in text and "not found" in text
    assert not os.path.exists(tmp_path / "o2" / "00000")


def test_verify_reports_broken_files(tmp_path, capsys):
    out = tmp_path / "d"
    assert _render(out) == 0
    (out / "00000" / "0001_label.pkl").write_bytes(b"\x80\x04trunc")
    assert main(["verify", str(out)]) == 1
    text = capsys.readouterr().out
    assert "FAILED" in text and "0001_label.pkl" in text and "unreadable pickle" in text
    with pytest.raises(SystemExit) as err:
        main(["verify", str(tmp_path / "empty_dir_that_is_missing")])
    assert err.value.code == 2
