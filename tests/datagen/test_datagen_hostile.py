"""`datagen` against a demanding user (issue 20): nothing a command reads is overwritten, nothing
wrong passes verify, no unbounded value starts work, a damaged finished scene is repaired on a
rerun, and Ctrl-C ends any moment of a render in one line (real command lines, subprocesses)."""

import os
import shutil
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest

from clitools import BIN, assert_one_line_error, run_cli, snapshot
from datagen.interrupts import interrupts_deferred, raise_if_interrupted
from datagen.output.writer import scene_damage
from nocs.label_io import load_label, save_label

TINY = ["--size", "64x48", "--views-per-scene", "2", "--quiet"]


def render(out, *extra, scenes=1):
    return run_cli("datagen", "render", "--scenes", scenes, "--out", out, *TINY, *extra)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """One scene of two 64x48 views (the folder is named `data`, which names obj_models/data)."""
    out = tmp_path_factory.mktemp("ref") / "data"
    proc = render(out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out


def copy_of(dataset, tmp_path):
    """A copy of the dataset under the same folder name (its obj_models subset)."""
    dest = tmp_path / "copy" / "data"
    shutil.copytree(dataset, dest, symlinks=True)
    return dest


# -- outputs that are inputs ----------------------------------------------------------------------

def test_preview_out_onto_a_file_of_the_dataset_is_refused(dataset, tmp_path):
    before = snapshot(dataset)
    link = tmp_path / "sheet.png"
    link.symlink_to(dataset / "00000" / "0001_color.png")
    for out, named in ((dataset / "00000" / "0000_color.png", "0000_color.png"),
                       (dataset / "00000" / "0001_depth.png", "0001_depth.png"),
                       (link, "0001_color.png")):
        proc = run_cli("datagen", "preview", dataset, "--out", out)
        assert_one_line_error(proc, str(out), named, "would overwrite the input", "--out")
    assert snapshot(dataset) == before
    sheet = tmp_path / "elsewhere" / "sheet.png"
    assert run_cli("datagen", "preview", dataset, "--out", sheet, "--views", "1").returncode == 0
    assert cv2.imread(str(sheet)) is not None and snapshot(dataset) == before


def test_verify_report_onto_a_label_is_refused(dataset, tmp_path):
    before = snapshot(dataset)
    for out in (dataset / "00000" / "0000_label.pkl", dataset / "00000" / "scene.json",
                dataset / "manifest.json", dataset / "00000", dataset):
        proc = run_cli("datagen", "verify", dataset, "--report", out)
        assert_one_line_error(proc, str(out), "would overwrite the input", "--report")
    assert snapshot(dataset) == before
    data = copy_of(dataset, tmp_path)
    proc = run_cli("datagen", "verify", data, "--report", data / "report.md")   # beside the views: fine
    assert proc.returncode == 0, proc.stdout
    assert (data / "report.md").read_text() == proc.stdout
    assert load_label(str(data / "00000" / "0000_label.pkl"))["class_ids"]


def test_a_config_inside_the_output_folder_is_refused(tmp_path):
    out = tmp_path / "data"
    out.mkdir()
    (out / "my.yaml").write_text("seed: 3\n")
    assert_one_line_error(render(out, "--config", out / "my.yaml"), "overlap", "my.yaml")
    assert os.listdir(out) == ["my.yaml"]


# -- verify: nothing wrong passes -----------------------------------------------------------------

def test_verify_fails_on_a_missing_file_or_view(dataset, tmp_path):
    data = copy_of(dataset, tmp_path)
    (data / "00000" / "0001_depth.png").unlink()
    proc = run_cli("datagen", "verify", data)
    assert proc.returncode == 1 and "FAILED" in proc.stdout and "all checks passed" not in proc.stdout
    assert "0001_depth.png: file not found" in proc.stdout
    for name in os.listdir(data / "00000"):                  # the whole view 0001 gone
        if name.startswith("0001_"):
            (data / "00000" / name).unlink()
    proc = run_cli("datagen", "verify", data)
    assert proc.returncode == 1 and "00000/0001: files: view missing" in proc.stdout


def test_verify_refuses_a_manifest_promising_too_many_views(dataset, tmp_path):
    data = copy_of(dataset, tmp_path)
    manifest = data / "manifest.json"
    manifest.write_text(manifest.read_text().replace('"scenes": 1,', f'"scenes": {10 ** 12},'))
    assert_one_line_error(run_cli("datagen", "verify", data), "manifest.json", str(10 ** 12), "1..100000")


@pytest.mark.parametrize("value", ["-1", "0"])
def test_verify_max_views_below_one_is_refused(dataset, value):
    proc = run_cli("datagen", "verify", dataset, "--max-views", value)
    assert_one_line_error(proc, "--max-views", value, "at least 1")
    proc = run_cli("datagen", "verify", dataset, "--max-views", "1")
    assert proc.returncode == 0 and ": 1 views, all checks passed" in proc.stdout


def test_verify_fails_where_a_labelled_instance_is_not_visible(dataset, tmp_path):
    data = copy_of(dataset, tmp_path)
    mask_path = str(data / "00000" / "0000_mask.png")
    label = load_label(str(data / "00000" / "0000_label.pkl"))
    mask = cv2.imread(mask_path, cv2.IMREAD_UNCHANGED)
    hidden = label["instance_ids"][0]
    cv2.imwrite(mask_path, np.where(mask == hidden, 255, mask).astype(np.uint8))
    proc = run_cli("datagen", "verify", data)
    assert proc.returncode == 1
    assert f"00000/0000: visible: label instance {hidden} has no mask pixels" in proc.stdout


def test_verify_fails_where_no_view_shows_an_object(dataset, tmp_path):
    data = copy_of(dataset, tmp_path)
    for v in range(2):
        prefix = str(data / "00000" / f"{v:04d}")
        label = load_label(prefix + "_label.pkl")
        empty = {k: (value[:0] if hasattr(value, "__len__") and not isinstance(value, str) else value)
                 for k, value in label.items()}
        save_label(prefix + "_label.pkl", empty)
        mask = cv2.imread(prefix + "_mask.png", cv2.IMREAD_UNCHANGED)
        cv2.imwrite(prefix + "_mask.png", np.full_like(mask, 255))
        coord = cv2.imread(prefix + "_coord.png")
        cv2.imwrite(prefix + "_coord.png", np.zeros_like(coord))
    proc = run_cli("datagen", "verify", data)
    assert proc.returncode == 1 and "no labelled object in any of the 2 views checked" in proc.stdout


# -- bounded values: one line before any work -----------------------------------------------------

@pytest.mark.parametrize("extra, needles", [
    (["camera.intrinsics=1e308,1e308,32,24"], ("camera.intrinsics", "1e308", "at most 1e7 px")),
    (["camera.intrinsics=1e6,1e6,32,24"], ("camera.intrinsics", "1e+06", "fx in 6.4..640")),
    (["camera.intrinsics=50,50,-20,24"], ("camera.intrinsics", "cx in -0.5..63.5")),
    (["camera.zfar_m=0.01"], ("camera.zfar_m 0.01", "znear_m must be below zfar_m")),
    (["camera.zfar_m=2"], ("camera.zfar_m 2", "farthest scene point")),
    (["camera.znear_m=1", "camera.zfar_m=30"], ("camera.znear_m 1", "nearest camera distance")),
    (["camera.zfar_m=100"], ("camera.zfar_m 100", "65.535 m")),
    (["--views-per-scene", str(10 ** 12)], ("scene.views", str(10 ** 12), "1..10000")),
    (["--size", "100000x100000"], ("--size", "100000x100000", "at most 16384 px")),
    (["--size", "8000x8000", "--workers", "100"], ("8000x8000", "100 worker", "of memory", "available")),
    (["scene.objects=[1,1000]"], ("scene.objects [1, 1000]", "at most 254 instances")),
    (["lighting.point=[0,9]"], ("lighting.point", "at most 4 lights")),
    (["camera.tries=1e12"], ("camera.tries", "1..100000")),
    (["rgbd.plane_iterations=1e12"], ("rgbd.plane_iterations", "1..100000")),
])
def test_values_beyond_their_bounds_are_one_line_before_any_work(tmp_path, extra, needles):
    out = tmp_path / "data"
    scenes = 100 if "--workers" in extra else 1
    t0 = time.monotonic()
    assert_one_line_error(render(out, *extra, scenes=scenes), *needles)
    assert not out.exists()
    assert time.monotonic() - t0 < 60              # before any render (a start is a few seconds)


def test_scene_counts_and_disk_are_bounded(tmp_path):
    out = tmp_path / "data"
    assert_one_line_error(render(out, scenes=10 ** 12), "--scenes", str(10 ** 12), "1..100000")
    proc = run_cli("datagen", "render", "--scenes", "100000", "--views-per-scene", "10000",
                   "--out", out, "--quiet")
    assert_one_line_error(proc, str(out), "100000 scenes x 10000 views", "need at least", "free")
    assert not out.exists()


@pytest.mark.parametrize("flags, needles", [
    (["--views", "0"], ("--views", "0", "at least 1")),
    (["--views", "-3"], ("--views", "-3", "at least 1")),
    (["--views", "101"], ("--views", "101", "at most 100")),
    (["--seed", "-1"], ("--seed", "-1", "at least 0")),
    (["--out", "sheet.jpg"], ("--out", "sheet.jpg", "PNG")),
])
def test_preview_counts_are_bounded(dataset, flags, needles):
    before = snapshot(dataset)
    assert_one_line_error(run_cli("datagen", "preview", dataset, *flags), *needles)
    assert snapshot(dataset) == before


def test_a_verify_tolerance_that_accepts_anything_is_refused(dataset):
    proc = run_cli("datagen", "verify", dataset, "--depth-tolerance-mm", "1e308")
    assert_one_line_error(proc, "--depth-tolerance-mm", "1e+308", "at most 100 mm")


# -- a rerun repairs what a finished scene lost ---------------------------------------------------

def test_a_rerun_repairs_a_damaged_scene_byte_identically(dataset, tmp_path):
    data = copy_of(dataset, tmp_path)
    ref = snapshot(dataset)
    (data / "00000" / "0001_depth.png").unlink()
    proc = render(data)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "scene 00000 is damaged (0001_depth.png missing): rendering it again" in proc.stdout
    assert snapshot(data) == ref
    (data / "00000" / "scene.json").write_text("{ not json")
    model = next((data / "obj_models").rglob("model.obj"))
    model.write_bytes(model.read_bytes()[:100])
    proc = render(data)
    assert proc.returncode == 0 and "scene 00000 is damaged" in proc.stdout
    assert snapshot(data) == ref
    assert not [n for n in os.listdir(data) if n.startswith(".tmp-")]
    proc = render(data)                                        # whole: nothing to do
    assert proc.returncode == 0 and "is damaged" not in proc.stdout and "1 already there" in proc.stdout
    (data / "00000" / "files.json").unlink()                   # an older render (no record):
    assert scene_damage(str(data), 0, 2) is None               # whole by its names
    (data / "00000" / "0000_mask.png").unlink()
    assert scene_damage(str(data), 0, 2) == "0000_mask.png missing"


# -- Ctrl-C ---------------------------------------------------------------------------------------

def assert_interrupted(proc, stderr):
    """Exit 130, no traceback or 'Exception ignored' noise, last stderr line 'interrupted'."""
    lines = [l for l in stderr.replace("\r", "\n").splitlines() if l.strip()]
    assert proc.returncode == 130, (proc.returncode, lines[-5:])
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr[-3000:]
    assert lines[-1] == "interrupted", lines[-5:]


def interrupt_render(out, after_start_s, workers=1, scenes=2):
    """Start a render in its own process group, wait for its manifest (the start-up done), wait
    `after_start_s` more and press Ctrl-C (SIGINT to the group, as a terminal does)."""
    cmd = [os.path.join(BIN, "datagen"), "render", "--scenes", str(scenes), "--out", str(out),
           "--workers", str(workers)] + TINY
    env = dict(os.environ, PYOPENGL_PLATFORM="egl", OMP_NUM_THREADS="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    deadline = time.monotonic() + 240
    while not (out / "manifest.json").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(after_start_s)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=240)
    return proc, stderr


@pytest.mark.parametrize("after_start_s, workers", [(0.0, 1), (1.5, 1), (4.0, 1), (3.0, 2)])
def test_ctrl_c_at_any_moment_of_a_render_is_one_line_and_130(tmp_path, after_start_s, workers):
    out = tmp_path / "data"
    proc, stderr = interrupt_render(out, after_start_s, workers, scenes=200)   # far from done at 4 s
    assert_interrupted(proc, stderr)
    assert not [n for n in os.listdir(out) if n.startswith(".tmp-")]
    for name in (n for n in os.listdir(out) if n.isdigit()):   # what is there is whole
        assert scene_damage(str(out), int(name), 2) is None


def test_ctrl_c_during_imports_that_swallow_it_is_not_lost():
    # the precondition of a command's process: Python's own SIGINT handler (an earlier in-process
    # test may have left another in this pytest process)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _deferred_interrupt_is_raised_after_the_block()
    finally:
        signal.signal(signal.SIGINT, previous)
    code = ("import os, signal, time\nfrom datagen.interrupts import interrupts_deferred\n"
            "with interrupts_deferred(exit_at_once=True):\n"
            "    os.kill(os.getpid(), signal.SIGINT)\n"
            "    try:\n        time.sleep(5)\n    except BaseException:\n        pass\n"
            "print('went on')\n")
    # the child starts as a command from a terminal does: SIGINT not ignored (a background job of
    # a non-interactive shell, e.g. `nohup make test &`, would hand down SIG_IGN)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert_interrupted(proc, proc.stderr)
    assert "went on" not in proc.stdout


def _deferred_interrupt_is_raised_after_the_block():
    with pytest.raises(KeyboardInterrupt):
        with interrupts_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            try:                                    # a library catching BaseException (trimesh)
                time.sleep(0.2)
            except BaseException:
                pass


def _library_catching_base_exception():
    """A Ctrl-C while a library runs that catches BaseException (trimesh) -> whether it caught one."""
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)
    except BaseException:
        return True
    return False


def test_ctrl_c_held_in_a_render_loop_never_reaches_library_code():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)   # a command's precondition
    try:
        with interrupts_deferred():
            raise_if_interrupted()                       # nothing held yet
            assert not _library_catching_base_exception()
            with pytest.raises(KeyboardInterrupt):       # raised where datagen can stop
                raise_if_interrupted()
            raise_if_interrupted()                       # once
            with pytest.raises(KeyboardInterrupt):       # a nested block (the GL context's):
                with interrupts_deferred():              # raised at its end
                    assert not _library_catching_base_exception()
        with pytest.raises(KeyboardInterrupt):           # no checkpoint: raised after the block
            with interrupts_deferred():
                assert not _library_catching_base_exception()
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        raise_if_interrupted()                           # outside any block: nothing held
    finally:
        signal.signal(signal.SIGINT, previous)


# `datagen render` as the console script runs it, with a Ctrl-C arriving (as SIGINT does:
# _thread.interrupt_main) as the main thread enters function NAME of a file matching PART for the
# K-th time once the render has claimed its folder
_CTRL_C_AT = """
import _thread, sys
name, part, k = sys.argv[1], sys.argv[2], int(sys.argv[3])
seen = {"claimed": False, "calls": 0}
def trace(frame, event, arg):
    code = frame.f_code
    if code.co_name == "claim_manifest":
        seen["claimed"] = True
    elif seen["claimed"] and code.co_name == name and part in code.co_filename:
        seen["calls"] += 1
        if seen["calls"] == k:
            sys.settrace(None)
            print("ctrl-c in", name, flush=True)
            _thread.interrupt_main()
sys.settrace(trace)
sys.argv = ["datagen"] + sys.argv[4:]
from nocs.entry import datagen
sys.exit(datagen())
"""


@pytest.mark.parametrize("name, part, k", [
    ("remove", "/weakref.py", 1),             # a weakref callback: a scene's pyrender nodes freed
    ("weighted_vertex_normals", "trimesh", 1),   # trimesh catches BaseException in it
    ("__del__", "pyrender/platforms", 1),     # the GL context released after the last scene
    ("cb", "importlib._bootstrap", 1),        # a module lock's callback: an import before the first scene
])
def test_ctrl_c_in_library_code_of_a_render_is_one_line_and_130(tmp_path, name, part, k):
    """A KeyboardInterrupt raised in a weakref callback or a __del__ is printed as 'Exception
    ignored' and dropped (in pyrender's Platform.__del__, as the GL context is released after the
    last scene, the run then printed its summary and exited 0); trimesh catches one and logs it
    with a traceback. datagen holds the Ctrl-C there and raises it between views and scenes."""
    out = tmp_path / "data"
    env = dict(os.environ, PYOPENGL_PLATFORM="egl", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", _CTRL_C_AT, name, part, str(k), "render",
                           "--scenes", "2", "--out", str(out)] + TINY,
                          capture_output=True, text=True, env=env, timeout=240)
    assert f"ctrl-c in {name}" in proc.stdout, (proc.stdout, proc.stderr[-2000:])
    assert_interrupted(proc, proc.stderr)
    assert "scenes rendered" not in proc.stdout and "falling back" not in proc.stderr
    assert not [n for n in os.listdir(out) if n.startswith(".tmp-")]
    for scene in (n for n in os.listdir(out) if n.isdigit()):
        assert scene_damage(str(out), int(scene), 2) is None


def test_ctrl_c_after_a_render_is_complete_leaves_no_noise(tmp_path):
    out = tmp_path / "data"
    cmd = [os.path.join(BIN, "datagen"), "render", "--scenes", "1", "--out", str(out)] + TINY
    env = dict(os.environ, PYOPENGL_PLATFORM="egl", OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = proc.stdout.readline()                   # the summary: the output is complete
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert "1 scenes rendered" in line
    assert proc.returncode == 0 and stderr == "", stderr
