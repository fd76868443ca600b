"""nocs.output_folder, the output-folder rule of every command, tested directly: what a folder may
be, that --force replaces only the command's own runs, that another command's run is never
written into (not even by a resumable command), publish_folder's whole-folder replacement and
claim_output_folder's lock."""

import os

import pytest

from clitools import snapshot
from nocs import atomic
from nocs.errors import DataError
from nocs.output_folder import (RUN_MARKER, check_output_folder, claim_output_folder, mark_shared_folder,
                                publish_folder, run_command_of, run_in, write_run_marker)

CMD = "test-command"


def _mode(path):
    return os.stat(path).st_mode & 0o777


def _old_folder(tmp_path):
    """An earlier output folder with a nested file -> (its path, snapshot)."""
    old = tmp_path / "out"
    (old / "sub").mkdir(parents=True)
    (old / "a.txt").write_bytes(b"old a")
    (old / "sub" / "b.bin").write_bytes(b"\x00old b")
    return old, snapshot(old)


def _old_run(tmp_path, command=CMD):
    """An earlier output folder holding a run of `command` (its marker) -> (path, snapshot)."""
    old, _ = _old_folder(tmp_path)
    write_run_marker(old, command)
    return old, snapshot(old)


# ----------------------------------------------------------------------------- the folder policy

def test_check_output_folder_policy(tmp_path):
    check_output_folder(tmp_path / "absent" / "deeper")                 # absent: fine
    (tmp_path / "empty").mkdir()
    check_output_folder(tmp_path / "empty")                             # empty: fine
    full, _ = _old_folder(tmp_path)
    with pytest.raises(DataError) as err:
        check_output_folder(full)
    assert err.value.path == str(full) and "not empty" in err.value.problem and "--force" in err.value.problem
    with pytest.raises(DataError) as err:                               # force: only its runs
        check_output_folder(full, force=True, command=CMD)
    assert "not a folder this command made" in err.value.problem
    write_run_marker(full, "another-command")
    with pytest.raises(DataError):
        check_output_folder(full, force=True, command=CMD)
    write_run_marker(full, CMD)
    check_output_folder(full, force=True, command=CMD)                  # its own run: allowed
    f = tmp_path / "file"
    f.write_bytes(b"x")
    for out, words in ((f, "exists and is not a folder"), (f / "sub" / "deeper", "lies under a file")):
        with pytest.raises(DataError) as err:
            check_output_folder(out, force=True)
        assert err.value.path == str(out) and words in err.value.problem


def test_an_output_that_is_contains_or_lies_inside_an_input_is_refused_even_with_force(tmp_path):
    data = tmp_path / "data"
    (data / "scene").mkdir(parents=True)
    link = tmp_path / "link"
    link.symlink_to(data)
    for out in (data, data / "scene" / "out", tmp_path, link / "res"):
        with pytest.raises(DataError) as err:
            check_output_folder(out, force=True, inputs=[data])
        assert err.value.path == str(out) and "overlap the input" in err.value.problem
    check_output_folder(tmp_path / "data2", inputs=[data])             # a sibling sharing a prefix


def test_another_commands_run_is_refused_with_or_without_force_or_reuse(tmp_path):
    run, before = _old_run(tmp_path, "fpc-infer")
    for kwargs in ({}, {"force": True}, {"reuse": True}):
        with pytest.raises(DataError) as err:
            check_output_folder(run, command=CMD, **kwargs)
        assert err.value.path == str(run) and "holds a run of fpc-infer" in err.value.problem
    with pytest.raises(DataError, match="holds a run of fpc-infer"):
        mark_shared_folder(run, CMD)
    assert snapshot(run) == before                                      # its marker kept
    legacy = tmp_path / "legacy"                                        # made before markers
    legacy.mkdir()
    for name in ("evaluation.json", "summary.csv"):
        (legacy / name).write_text("{}")
    assert run_in(legacy) == "fpc-metrics eval" and run_in(tmp_path / "absent") is None
    with pytest.raises(DataError, match="holds a run of fpc-metrics eval"):
        check_output_folder(legacy, command=CMD, reuse=True)
    check_output_folder(legacy, force=True, command="fpc-metrics eval")  # its own command's


def test_a_shared_folder_is_marked_once_and_reused(tmp_path):
    out = tmp_path / "render"
    mark_shared_folder(out, CMD)
    assert os.listdir(out) == [RUN_MARKER] and run_command_of(out) == CMD
    (out / "00000").mkdir()
    mark_shared_folder(out, CMD)                                        # a rerun, a shard: used
    user, _ = _old_folder(tmp_path)                                     # files no command made
    mark_shared_folder(user, CMD)
    assert run_command_of(user) == CMD
    with pytest.raises(DataError, match="overlap the input"):
        mark_shared_folder(tmp_path / "in" / "out", CMD, inputs=[tmp_path / "in"])


# ----------------------------------------------------------------------------- publish_folder

def test_publish_folder_appears_whole_with_the_umask_mode(tmp_path, umask_027):
    out = tmp_path / "res" / "out"

    def build(folder):
        assert os.path.basename(folder).startswith(".tmp-out-") and not out.exists()
        with open(os.path.join(folder, "r.txt"), "wb") as f:
            f.write(b"r")
        return 42

    assert publish_folder(out, build) == 42
    assert snapshot(out) == {"r.txt": b"r"} and _mode(out) == 0o750
    assert os.listdir(out.parent) == ["out"]


@pytest.mark.parametrize("error", [RuntimeError("build failed"), KeyboardInterrupt()])
def test_a_failing_build_leaves_no_folder_or_the_old_one_byte_identical(tmp_path, error):
    def build(folder):
        with open(os.path.join(folder, "a.txt"), "wb") as f:
            f.write(b"half")
        raise error

    with pytest.raises(type(error)):
        publish_folder(tmp_path / "fresh", build, command=CMD)
    assert os.listdir(tmp_path) == []                                   # nothing in its place
    old, before = _old_run(tmp_path)
    with pytest.raises(type(error)):
        publish_folder(old, build, force=True, command=CMD)
    assert snapshot(old) == before and os.listdir(tmp_path) == ["out"]


def test_force_replaces_the_old_folder_as_a_whole_and_without_it_nothing_runs(tmp_path):
    old, before = _old_run(tmp_path)
    calls = []
    with pytest.raises(DataError) as err:
        publish_folder(old, calls.append, command=CMD)
    assert "not empty" in err.value.problem and calls == [] and snapshot(old) == before

    def build(folder):
        with open(os.path.join(folder, "new.txt"), "wb") as f:
            f.write(b"new")

    publish_folder(old, build, force=True, command=CMD)
    after = snapshot(old)
    assert after.pop(RUN_MARKER) and after == {"new.txt": b"new"} and os.listdir(tmp_path) == ["out"]
    assert run_command_of(old) == CMD                                   # the new run is marked


def test_when_the_final_rename_fails_the_old_folder_is_put_back(tmp_path, monkeypatch):
    out, before = _old_run(tmp_path)
    real_replace = os.replace

    def replace(src, dst):
        if os.path.basename(src).startswith(".tmp-") and os.fspath(dst) == str(out):
            raise OSError(28, "No space left on device", str(out))
        return real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    with pytest.raises(DataError) as err:
        publish_folder(out, lambda folder: open(os.path.join(folder, "n"), "w").close(), force=True,
                       command=CMD)
    assert err.value.path == str(out) and err.value.problem == "No space left on device"
    assert snapshot(out) == before and os.listdir(tmp_path) == ["out"]


# ----------------------------------------------------------------------------- claim_output_folder

def test_claim_output_folder_creates_marks_and_locks_the_folder(tmp_path):
    out = tmp_path / "a" / "run"
    lock = claim_output_folder(out, command=CMD)
    assert lock.folder == str(out) and os.listdir(out) == [RUN_MARKER] and run_command_of(out) == CMD
    with pytest.raises(DataError) as err:                               # one live run at a time
        claim_output_folder(out, force=True, command=CMD)
    assert "another test-command is writing into this folder" in err.value.problem
    lock.release()
    (tmp_path / "empty").mkdir()
    claim_output_folder(tmp_path / "empty", command=CMD).release()
    assert os.listdir(tmp_path / "empty") == [RUN_MARKER]


def test_claim_refuses_a_full_folder_and_force_replaces_only_what_the_command_made(tmp_path):
    old, before = _old_folder(tmp_path)
    with pytest.raises(DataError) as err:
        claim_output_folder(old, command=CMD)
    assert "not empty" in err.value.problem and snapshot(old) == before
    with pytest.raises(DataError) as err:                               # no marker: not its run
        claim_output_folder(old, force=True, command=CMD)
    assert "not a folder this command made" in err.value.problem and snapshot(old) == before
    write_run_marker(old, "another-command")
    before = snapshot(old)
    with pytest.raises(DataError):                                      # another command's run
        claim_output_folder(old, force=True, command=CMD)
    assert snapshot(old) == before
    write_run_marker(old, CMD)
    claim_output_folder(old, force=True, command=CMD).release()
    assert os.listdir(old) == [RUN_MARKER] and os.listdir(tmp_path) == ["out"]   # nothing left beside
    with pytest.raises(DataError) as err:
        claim_output_folder(tmp_path / "in" / "run", inputs=[tmp_path / "in"], command=CMD)
    assert "overlap the input" in err.value.problem and not (tmp_path / "in").exists()


