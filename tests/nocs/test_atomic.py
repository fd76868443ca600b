"""nocs.atomic, the writers of every command, tested directly: what appears on success, that a
failing or interrupted writer leaves the old content byte-identical and no temporaries, and the
lock that tells a live writer's temporary folder from a killed one's."""

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from clitools import snapshot
from nocs import atomic
from nocs.atomic import atomic_directory, atomic_path, atomic_write_bytes, is_abandoned, remove_stale_directories
from nocs.errors import DataError


def _mode(path):
    return os.stat(path).st_mode & 0o777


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
