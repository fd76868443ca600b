"""nocs.atomic, the output policy of every command, tested directly: what appears on success, that
a failing or interrupted writer leaves the old content byte-identical and no temporaries, the
folder policy, and the lock that tells a live writer's temporary folder from a killed one's."""

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from clitools import snapshot
from nocs import atomic
from nocs.atomic import (atomic_directory, atomic_path, atomic_write_bytes, check_output_folder,
                         claim_output_folder, is_abandoned, publish_folder, remove_stale_directories,
                         RUN_MARKER, run_command_of, write_run_marker)
from nocs.errors import DataError

CMD = "test-command"


@pytest.fixture
def umask_027():
    """Run under umask 027 (not the usual 022), so modes show the umask was applied."""
    old = os.umask(0o027)
    yield
    os.umask(old)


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


# ----------------------------------------------------------------------------- one file

def test_atomic_write_creates_parents_and_gets_the_umask_mode(tmp_path, umask_027):
    path = tmp_path / "new" / "deeper" / "x.bin"
    atomic_write_bytes(path, b"\x01\x02")
    assert path.read_bytes() == b"\x01\x02"
    assert _mode(path) == 0o640 == atomic.file_mode()          # not mkstemp's private 0600
    assert _mode(path.parent) == 0o750 == atomic.folder_mode()
    assert os.listdir(path.parent) == ["x.bin"]


def test_atomic_path_replaces_and_keeps_the_suffix(tmp_path):
    path = tmp_path / "x.npy"
    path.write_bytes(b"old")
    with atomic_path(path) as tmp:
        assert os.path.dirname(tmp) == str(tmp_path) and os.path.basename(tmp).startswith(".tmp-")
        assert tmp.endswith(".npy")                             # writers that append suffixes
        assert path.read_bytes() == b"old"                      # nothing visible until the end
        with open(tmp, "wb") as f:
            f.write(b"new")
    assert path.read_bytes() == b"new" and os.listdir(tmp_path) == ["x.npy"]


@pytest.mark.parametrize("error", [ValueError("bad value"), KeyboardInterrupt()])
def test_a_failing_or_interrupted_file_writer_leaves_the_old_bytes(tmp_path, error):
    path = tmp_path / "x.txt"
    path.write_bytes(b"old content")
    with pytest.raises(type(error)):
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                f.write(b"half")
            raise error
    assert path.read_bytes() == b"old content" and os.listdir(tmp_path) == ["x.txt"]


def test_an_os_error_in_the_writer_is_one_data_error_naming_the_file(tmp_path):
    temporaries = []
    with pytest.raises(DataError) as err:
        with atomic_path(tmp_path / "x.txt") as tmp:
            temporaries.append(tmp)
            os.mkdir(tmp)                               # the temporary file exists: EEXIST
    assert err.value.path == temporaries[0] and err.value.problem == "File exists"
    assert os.listdir(tmp_path) == []


def test_a_file_or_a_file_above_in_the_way_of_the_parent(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_bytes(b"x")
    with pytest.raises(DataError) as err:
        atomic_write_bytes(blocker / "x.txt", b"y")
    assert err.value.path == str(blocker) and "exists and is not a folder" in err.value.problem
    with pytest.raises(DataError) as err:
        atomic_write_bytes(blocker / "sub" / "x.txt", b"y")
    assert "lies under a file" in err.value.problem
    assert blocker.read_bytes() == b"x"


def test_a_writer_killed_mid_write_leaves_the_old_bytes(tmp_path):
    path = tmp_path / "x.txt"
    path.write_bytes(b"old content")
    code = textwrap.dedent(f"""
        import sys, time
        from nocs.atomic import atomic_path
        with atomic_path({str(path)!r}) as tmp:
            open(tmp, "wb").write(b"half")
            print(tmp, flush=True)
            time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    tmp = proc.stdout.readline().strip()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert path.read_bytes() == b"old content"
    assert sorted(os.listdir(tmp_path)) == sorted(["x.txt", os.path.basename(tmp)])  # only its temporary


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


# ----------------------------------------------------------------------------- atomic_directory

def test_atomic_directory_appears_whole_and_cleans_up(tmp_path, umask_027):
    item = tmp_path / "scenes" / "00003"
    with atomic_directory(item) as tmp:
        assert os.path.basename(tmp).startswith(".tmp-00003-") and os.path.isdir(tmp)
        assert os.path.exists(tmp + atomic.LOCK_SUFFIX) and not item.exists()
        with open(os.path.join(tmp, "0000_color.png"), "wb") as f:
            f.write(b"png")
    assert snapshot(item) == {"0000_color.png": b"png"} and _mode(item) == 0o750
    assert os.listdir(item.parent) == ["00003"]                         # no folder, no lock left
    with atomic_directory(tmp_path / "x", prefix=".part-x-") as tmp:
        assert os.path.basename(tmp).startswith(".part-x-")


@pytest.mark.parametrize("error", [RuntimeError("render failed"), KeyboardInterrupt()])
def test_a_failing_item_leaves_nothing(tmp_path, error):
    with pytest.raises(type(error)):
        with atomic_directory(tmp_path / "00000") as tmp:
            open(os.path.join(tmp, "half.png"), "wb").close()
            raise error
    assert os.listdir(tmp_path) == []


def test_an_item_another_writer_finished_first_is_kept(tmp_path):
    item = tmp_path / "00000"
    with atomic_directory(item) as tmp:
        with open(os.path.join(tmp, "mine.png"), "wb") as f:
            f.write(b"second")
        item.mkdir()                                    # the other writer's, finished meanwhile
        (item / "theirs.png").write_bytes(b"first")
    assert snapshot(item) == {"theirs.png": b"first"} and os.listdir(tmp_path) == ["00000"]


def test_the_lock_tells_a_live_writer_from_a_killed_one(tmp_path):
    """Two writers in other processes: one is killed, one is still inside atomic_directory.
    remove_stale_directories removes the killed one's folder and lock, and keeps the live one's."""
    code = textwrap.dedent("""
        import sys, time
        from nocs.atomic import atomic_directory
        with atomic_directory(sys.argv[1]) as tmp:
            open(tmp + "/part.png", "wb").close()
            print(tmp, flush=True)
            time.sleep(120)
    """)
    writers = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path / name)], stdout=subprocess.PIPE,
                                text=True) for name in ("00000", "00001")]
    try:
        killed, live = (w.stdout.readline().strip() for w in writers)
        assert not is_abandoned(killed) and not is_abandoned(live)
        writers[0].send_signal(signal.SIGKILL)
        writers[0].wait()
        assert is_abandoned(killed) and not is_abandoned(live)
        remove_stale_directories(str(tmp_path / n) for n in os.listdir(tmp_path))
        assert sorted(os.listdir(tmp_path)) == sorted(os.path.basename(p) for p in
                                                      (live, live + atomic.LOCK_SUFFIX))
        assert os.listdir(live) == ["part.png"]
    finally:
        for w in writers:
            w.kill()
            w.wait()


def test_leftovers_without_a_lock_and_orphan_locks_are_stale(tmp_path):
    folder = tmp_path / ".tmp-00000-abc"
    folder.mkdir()                                      # its writer died while cleaning up
    assert is_abandoned(str(folder))
    orphan = tmp_path / (".tmp-00001-def" + atomic.LOCK_SUFFIX)
    orphan.write_bytes(b"")                             # killed before its folder was made
    keep = tmp_path / "00002"
    keep.mkdir()
    (keep / "x.png").write_bytes(b"x")
    remove_stale_directories([str(folder), str(orphan), str(tmp_path / "gone")])
    assert os.listdir(tmp_path) == ["00002"] and snapshot(keep) == {"x.png": b"x"}
