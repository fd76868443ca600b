"""README.md's quick start as a newcomer meets it: its set-up block gives exactly the two `make`
commands (the second is what CI runs), and its command block, as printed between the
`<!-- quick-start:begin -->` / `<!-- quick-start:end -->` markers, runs in a fresh shell.

Fresh shell: `env -i` with PATH=/usr/bin:/bin and HOME a new empty folder (no virtualenv on the
PATH, no `python`, no `datagen`), `bash -e -o pipefail`, the repository root as working folder and
its `.venv`, which the set-up makes. The lines run exactly as printed (no flag or value is
substituted: they are small by their own flags, a few views at 160x120 and 10 training steps);
PYTHONPATH is the one variable passed on where it is set, so that a worktree run with its own
code first (as tests/clitools.py does) runs that code. The quick start's outputs, `out/quick/`,
are removed first, so every line does its work."""

import json
import os
import re
import shutil
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
README = os.path.join(ROOT, "README.md")
VENV_PYTHON = os.path.join(ROOT, ".venv", "bin", "python")
OUT = os.path.join(ROOT, "out", "quick")


def block(name, text=None):
    """The lines of the fenced code block between `<!-- NAME:begin -->` and `<!-- NAME:end -->`
    in README.md (or `text`), without the fences, comment-only and blank lines."""
    text = open(README, encoding="utf-8").read() if text is None else text
    found = re.search(rf"<!-- {re.escape(name)}:begin -->\s*```\w*\n(.*?)\n```\s*<!-- {re.escape(name)}:end -->",
                      text, re.S)
    assert found, f"README.md has no fenced block between the {name} markers"
    return [line for line in found.group(1).splitlines() if line.strip() and not line.lstrip().startswith("#")]


def fresh_shell(script, home, timeout):
    """Run `script` with bash -e -o pipefail in an empty environment (see the module docstring)."""
    env = {"PATH": "/usr/bin:/bin", "HOME": str(home)}
    if os.environ.get("PYTHONPATH"):
        env["PYTHONPATH"] = os.environ["PYTHONPATH"]
    return subprocess.run(["/usr/bin/env", "-i", *(f"{k}={v}" for k, v in env.items()),
                           "/bin/bash", "-e", "-o", "pipefail", "-c", script],
                          cwd=ROOT, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.fixture
def venv():
    if not os.path.isfile(VENV_PYTHON):
        if os.environ.get("CI"):
            pytest.fail(f"{VENV_PYTHON} is missing: the set-up (make test) makes it")
        pytest.skip(f"no {VENV_PYTHON}: run the set-up (make test) in this checkout")


def test_the_set_up_is_the_two_make_commands_and_ci_runs_the_test_command():
    commands = [line.split("#")[0].split() for line in block("quick-start-setup")]
    assert commands == [["make", "demo"], ["make", "test"]]
    targets = re.findall(r"^([\w-]+):", open(os.path.join(ROOT, "Makefile"), encoding="utf-8").read(), re.M)
    assert {"demo", "test"} <= set(targets)
    ci = [line.strip() for line in open(os.path.join(ROOT, ".ci", "run"), encoding="utf-8")
          if line.strip() and not line.lstrip().startswith("#")]
    assert "make test" in ci


def test_block_parsing_takes_the_marked_fenced_lines_only():
    text = "x\n<!-- q:begin -->\n```sh\n. a\n# note\n\nb --flag 1\n```\n<!-- q:end -->\n    c\n"
    assert block("q", text) == [". a", "b --flag 1"]
    with pytest.raises(AssertionError):
        block("other", text)


def test_the_shell_is_fresh_so_a_block_without_activating_the_venv_fails(venv, tmp_path):
    lines = block("quick-start")
    assert lines[0] == ". .venv/bin/activate"
    proc = fresh_shell("\n".join(lines[1:2]), tmp_path, timeout=60)   # the first command, venv not active
    assert proc.returncode == 127 and "command not found" in proc.stderr, proc.stderr
    proc = fresh_shell("command -v python || command -v datagen || command -v fpc-infer", tmp_path, timeout=60)
    assert proc.returncode != 0 and proc.stdout == ""


def test_the_quick_start_runs_as_printed_in_a_fresh_shell(venv, tmp_path):
    lines = block("quick-start")
    shutil.rmtree(OUT, ignore_errors=True)
    proc = fresh_shell("\n".join(lines), tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    # every line did its work
    own = json.load(open(os.path.join(OUT, "own", "manifest.json")))
    assert own["intrinsics"] == {"fx": 150.0, "fy": 150.0, "cx": 80.0, "cy": 60.0, "width": 160, "height": 120}
    assert re.search(r"meshes can/: 1 files .*units mm", proc.stderr + proc.stdout)
    assert os.path.isfile(os.path.join(OUT, "run", "checkpoints", "last.pt"))
    photos = json.load(open(os.path.join(OUT, "photos", "detections.json")))["images"]
    assert len(photos) == 2 and {tuple(p["intrinsics"]) for p in photos} == {(150.0, 150.0, 80.0, 60.0)}
    assert sum(len(p["detections"]) for p in photos) > 0
    with open(os.path.join(OUT, "video", "detections.jsonl")) as f:
        assert len(f.readlines()) == 30
    assert os.path.getsize(os.path.join(OUT, "video", "overlay.mp4")) > 0
    assert os.path.isfile(os.path.join(OUT, "eval", "evaluation.json"))
    assert os.path.isfile(os.path.join(OUT, "compare", "report.html"))
