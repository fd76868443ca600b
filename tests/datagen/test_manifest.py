"""The manifest claim (datagen.output.manifest): runs into one folder with other settings are
refused whether they run one after the other or side by side (real command lines, in
subprocesses)."""

import fcntl
import json
import os
import subprocess

from clitools import BIN, assert_one_line_error

SMALL = ["--size", "64x48", "--views-per-scene", "1", "--quiet", "scene.distractors=[0,0]"]
ENV = dict(os.environ, PYOPENGL_PLATFORM="egl", OMP_NUM_THREADS="1")


def command(out, seed, scenes=3):
    return [os.path.join(BIN, "datagen"), "render", "--scenes", str(scenes), "--seed", str(seed),
            "--out", str(out), *SMALL]


def test_a_run_with_other_settings_beside_a_live_one_is_refused(tmp_path):
    """A live run (its shared flock on the folder, its manifest there, no scene finished yet)
    keeps its settings: another seed is refused in one line and writes nothing."""
    first = tmp_path / "first" / "data"           # the live run's manifest, as it writes it
    assert subprocess.run(command(first, 1), capture_output=True, env=ENV).returncode == 0
    out = tmp_path / "data"
    out.mkdir()
    live = json.loads((first / "manifest.json").read_text())
    (out / "manifest.json").write_text(json.dumps(live))
    fd = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)
        proc = subprocess.run(command(out, 2), capture_output=True, text=True, timeout=300, env=ENV)
    finally:
        os.close(fd)
    assert_one_line_error(proc, "manifest.json", "another datagen render is writing into this folder",
                          "seed 1 there, 2 here")
    assert sorted(os.listdir(out)) == ["manifest.json"]
    assert json.loads((out / "manifest.json").read_text()) == live


def test_two_seeds_started_together_into_one_folder_leave_one_seed(tmp_path):
    """Two shards of different seeds started at once: one renders, the other is refused in one
    line; every scene is the one seed's, as the manifest says."""
    out = tmp_path / "data"
    procs = [subprocess.Popen(command(out, seed), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=ENV) for seed in (1, 2)]
    results = [p.communicate(timeout=600) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], results
    refused = next(err for p, (_, err) in zip(procs, results) if p.returncode == 2)
    lines = [line for line in refused.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "other settings" in lines[0], refused
    seed = json.loads((out / "manifest.json").read_text())["seed"]
    assert seed == (1 if procs[0].returncode == 0 else 2)
    scenes = sorted(out.glob("0000*/scene.json"))
    assert len(scenes) == 3 and all(json.loads(s.read_text())["seed"][0] == seed for s in scenes)


def test_a_folder_rendered_before_a_setting_existed_resumes_when_it_is_at_its_default(tmp_path):
    """A manifest that lacks a setting added since (here scene.distractor_shapes and the whole
    backgrounds.photos key, as before the clutter settings came) reads as that setting's default:
    the folder is extended with the defaults, and refused in one line with another value."""
    out = tmp_path / "data"
    assert subprocess.run(command(out, 1, scenes=1), capture_output=True, env=ENV).returncode == 0
    manifest = json.loads((out / "manifest.json").read_text())
    del manifest["config"]["scene"]["distractor_shapes"]
    del manifest["config"]["backgrounds"]["photos"]
    (out / "manifest.json").write_text(json.dumps(manifest))
    proc = subprocess.run(command(out, 1, scenes=2), capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 0, proc.stderr
    assert sorted(d for d in os.listdir(out) if d.isdigit()) == ["00000", "00001"]
    (out / "manifest.json").write_text(json.dumps(manifest))
    proc = subprocess.run(command(out, 1, scenes=3) + ["scene.distractor_shapes=varied"],
                          capture_output=True, text=True, timeout=300, env=ENV)
    assert_one_line_error(proc, "manifest.json", "other settings", "config.scene.distractor_shapes 'simple' there, 'varied' here")
    assert not (out / "00002").exists()
