"""`datagen` as a hostile but realistic user runs it: bad values, reruns, concurrent runs and
file-system faults give one line naming the thing and no traceback, and leave earlier output
byte-identical (real command lines, in subprocesses)."""

import os
import subprocess

import cv2
import numpy as np

from clitools import BIN, assert_one_line_error, run_cli, snapshot

SMALL = ["--size", "160x120", "--views-per-scene", "2", "--quiet"]


def render(out, *extra, scenes=2):
    """`datagen render` of small scenes; `extra`: options and key=value overrides (overrides are
    passed last, together, as argparse wants its positional list in one piece)."""
    overrides = [e for e in extra if isinstance(e, str) and "=" in e and not e.startswith("--")]
    options = [e for e in extra if e not in overrides]
    return run_cli("datagen", "render", "--scenes", scenes, "--out", out, *SMALL, *options,
                   "scene.distractors=[0,0]", *overrides)


def test_bad_values_write_nothing_and_block_nothing(tmp_path):
    out = tmp_path / "data"
    for extra, words in ((["scene.objects=abc"], ("scene.objects", "'abc'")),
                         (["--views-per-scene", "0"], ("--views-per-scene", "at least 1")),
                         (["lighting.ambient=[0.9,0.1]"], ("lighting.ambient", "lo <= hi")),
                         (["camera.intrinsics=0,500,320,240"], ("camera.intrinsics",))):
        assert_one_line_error(render(out, *extra), *words)
        assert not out.exists()
    assert_one_line_error(render(out, scenes=-1), "--scenes")
    assert not out.exists()
    assert render(out, "scene.objects=[2,3]").returncode == 0          # the corrected run


def test_a_run_that_failed_before_its_first_scene_does_not_block_the_folder(tmp_path):
    meshes = tmp_path / "meshes" / "can"
    meshes.mkdir(parents=True)
    (meshes / "broken.obj").write_text("v 0 0 0\nf 1 2 3\n")
    out = tmp_path / "data"
    proc = render(out, "--meshes", tmp_path / "meshes", "meshes.on_error=raise", "scene.classes=[4]")
    assert_one_line_error(proc, "broken.obj")
    assert not out.exists()              # the mesh folder is read (and described) before anything is written
    assert render(out).returncode == 0                                  # other settings: fine
    assert sorted(n for n in os.listdir(out) if n.isdigit()) == ["00000", "00001"]


def test_output_that_is_a_file_under_a_file_or_overlaps_an_input(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    assert_one_line_error(render(f), "file")
    assert_one_line_error(render(f / "data"), "file")
    bgs = tmp_path / "bgs"
    bgs.mkdir()
    cv2.imwrite(str(bgs / "room.png"), np.full((60, 80, 3), 90, np.uint8))
    assert_one_line_error(render(bgs / "data", "--backgrounds", bgs), "overlap the input")
    assert sorted(os.listdir(bgs)) == ["room.png"]
    assert f.read_text() == "x"


def test_two_identical_runs_side_by_side_make_the_same_folder_as_one(tmp_path):
    ref = tmp_path / "one" / "data"          # same folder name: obj_models/<name> is in the files
    assert render(ref, scenes=4).returncode == 0
    out = tmp_path / "two" / "data"
    cmd = [os.path.join(BIN, "datagen"), "render", "--scenes", "4", "--out", str(out)] + SMALL + [
        "scene.distractors=[0,0]"]
    env = dict(os.environ, PYOPENGL_PLATFORM="egl", OMP_NUM_THREADS="1")
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for _ in range(2)]
    results = [p.communicate(timeout=600) for p in procs]
    for p, (_, err) in zip(procs, results):
        assert p.returncode == 0 and "Traceback" not in err, err
    assert snapshot(out) == snapshot(ref)
    assert not [n for n in os.listdir(out) if n.startswith(".tmp-")]


def test_a_full_disk_leaves_finished_scenes_whole(tmp_path, small_disk):
    disk = small_disk(1100)   # above the run's disk estimate (datagen.limits), far below its models
    out = disk / "data"
    proc = render(out, scenes=40)
    assert_one_line_error(proc, "No space left on device")
    finished = sorted(n for n in os.listdir(out) if n.isdigit())
    ref = tmp_path / "data"
    assert render(ref, scenes=40).returncode == 0
    for name in finished:                      # what is there is whole and what one run makes
        assert snapshot(out / name) == snapshot(ref / name), name


def test_read_only_output_and_preview_verify_outputs(tmp_path, small_disk):
    ro = small_disk(64, read_only=True)
    assert_one_line_error(render(ro / "data"), "Read-only file system")
    data = tmp_path / "data"
    assert render(data).returncode == 0
    before = snapshot(data)
    f = tmp_path / "file"
    f.write_text("x")
    assert_one_line_error(run_cli("datagen", "preview", data, "--out", f / "sheet.png"), "file")
    assert_one_line_error(run_cli("datagen", "verify", data, "--report", ro / "report.md"),
                          "Read-only file system", code=2)
    assert snapshot(data) == before
