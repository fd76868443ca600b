"""Atomic outputs: a file or a folder appears whole or not at all (built beside, then renamed).

One writer for every command:
- `atomic_write_bytes` / `atomic_path`: one file;
- `publish_folder`: an output folder of one run (`--out`), under one policy (`check_output_folder`):
  an absent or empty folder is used, a non-empty one is refused unless `force` and it holds a run
  of the same command (its RUN_MARKER; then it is replaced as a whole once the new one is
  complete); a file-system root, the home folder, and an output that is, contains or lies inside
  one of the run's inputs are always refused; leftovers of killed runs beside it are removed;
- `claim_output_folder`: the same policy for a run that writes as it goes (training), whose
  folder is locked (flock on the marker) while it runs;
- `atomic_directory`: one item folder inside a shared output (a rendered scene): when another
  process finished the same item first, that one is kept and this one is dropped.
Outputs get the permissions a plain open() / mkdir() would give under the user's umask (not the
private 0600 / 0700 of temporary files). OS failures raise DataError naming the path and reason.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from nocs.errors import DataError
from nocs.type_aliases import StrPath

LOCK_SUFFIX = ".lock"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """Mode of a new file under the current umask (0o666 & ~umask)."""
    return 0o666 & ~_umask()


def folder_mode() -> int:
    """Mode of a new folder under the current umask (0o777 & ~umask)."""
    return 0o777 & ~_umask()


def os_error(path: StrPath, err: OSError) -> DataError:
    """OSError -> DataError(path, its reason), e.g. 'Permission denied', 'No space left on device'."""
    return DataError(getattr(err, "filename", None) or path, err.strerror or str(err))


def make_parent(path: StrPath) -> str:
    """Create the folder that will hold `path` (DataError naming the path on failure)."""
    directory = os.path.dirname(os.path.abspath(os.fspath(path)))
    try:
        os.makedirs(directory, exist_ok=True)
    except FileExistsError:
        raise DataError(directory, "exists and is not a folder") from None
    except NotADirectoryError:
        raise DataError(directory, "lies under a file, not a folder") from None
    except OSError as err:
        raise os_error(directory, err) from None
    return directory


@contextlib.contextmanager
def atomic_path(path: StrPath) -> Iterator[str]:
    """Yield a temporary path beside `path`; on success it gets the umask's mode and is renamed
    onto `path`. On failure (or an OSError, re-raised as DataError) nothing changes at `path`."""
    path = os.fspath(path)
    directory = make_parent(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.splitext(path)[1], dir=directory)
        os.close(fd)
    except OSError as err:
        raise os_error(directory, err) from None
    try:
        yield tmp
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except OSError as err:
        raise os_error(path, err) from None
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def atomic_write_bytes(path: StrPath, data: bytes) -> None:
    """Write bytes to `path` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def _inside(a: Any, b: Any) -> bool:
    """True when path a is b or lies inside b (both absolute, resolved)."""
    return a == b or a.startswith(b.rstrip(os.sep) + os.sep)


def _system_folders() -> set[str]:
    """Resolved paths no command may use as its output folder: the file-system root and the
    user's home folder (and the folders holding it)."""
    home = os.path.realpath(os.path.expanduser("~"))
    out = {os.path.realpath(os.sep)}
    while True:
        out.add(home)
        parent = os.path.dirname(home)
        if parent == home:
            return out
        home = parent


def check_not_system_folder(out_dir: StrPath, shown: Any | None = None) -> None:
    """DataError (naming `shown`, default out_dir) unless out_dir is neither a file-system root
    nor the home folder (or above it)."""
    out = os.path.realpath(os.fspath(out_dir))
    out_dir = shown or out_dir
    if out in _system_folders():
        what = "the file-system root" if os.path.dirname(out) == out else \
            "your home folder" if out == os.path.realpath(os.path.expanduser("~")) else \
            "a folder holding your home folder"
        raise DataError(out_dir, f"is {what}: refusing to write a run there (choose a folder of its own)")


def check_not_overlapping(out_dir: StrPath, inputs: Iterable[StrPath], shown: Any | None = None) -> None:
    """DataError (naming `shown`, default out_dir) unless out_dir is none of `inputs` (every file
    and folder the command reads), contains none and lies inside none."""
    out = os.path.realpath(os.fspath(out_dir))
    out_dir = shown or out_dir
    for item in inputs:
        src = os.path.realpath(os.fspath(item))
        if _inside(out, src) or _inside(src, out):
            raise DataError(out_dir, f"output folder would overlap the input {item} "
                                     "(it is, contains or lies inside it): choose another --out")


# ----------------------------------------------------------------------------- run markers

RUN_MARKER = ".nocs-run"
"""File in every output folder a command made: JSON {"command": name}. --force replaces only a
folder holding one of the same command's (flocked by fpc-train while it trains)."""


def write_run_marker(folder: StrPath, command: str | None) -> str:
    """Mark `folder` as holding a run of `command` -> the marker's path."""
    path = os.path.join(os.fspath(folder), RUN_MARKER)
    atomic_write_bytes(path, json.dumps({"command": command}).encode() + b"\n")
    return path


def run_command_of(folder: StrPath) -> str | None:
    """The command whose run `folder` holds (from its marker), or None."""
    try:
        with open(os.path.join(os.fspath(folder), RUN_MARKER), "rb") as f:
            return json.loads(f.read(4096)).get("command")
    except (OSError, ValueError, AttributeError):
        return None


def is_run_of(folder: StrPath, command: str, legacy_files: Sequence[str] = ()) -> bool:
    """True when `folder` holds a run of `command`: its marker says so, or (runs made before
    markers existed) it holds every file of `legacy_files`."""
    if run_command_of(folder) == command:
        return True
    return bool(legacy_files) and not os.path.exists(os.path.join(folder, RUN_MARKER)) and all(
        os.path.exists(os.path.join(folder, f)) for f in legacy_files)


class FolderLock:
    """An exclusive flock on a run folder's marker, held while a long run writes into it."""

    def __init__(self, folder: StrPath, fd: int | None) -> None:
        self.folder, self.fd = folder, fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def lock_run_folder(folder: StrPath, command: str | None) -> FolderLock:
    """Lock the run of `command` in `folder` (its marker is made if missing) -> FolderLock.
    DataError when another process holds it: one run at a time writes into a folder."""
    path = os.path.join(os.fspath(folder), RUN_MARKER)
    if not os.path.exists(path):
        write_run_marker(folder, command)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise os_error(path, err) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise DataError(folder, f"another {command} is writing into this folder right now: wait "
                                "for it to end, or choose another output folder") from None
    return FolderLock(os.fspath(folder), fd)


def _resolved(out_dir: StrPath) -> str:
    """out_dir made absolute; a symlink to a folder is followed (the link stays and points at
    the new run)."""
    out_dir = os.path.abspath(os.fspath(out_dir)).rstrip(os.sep) or os.sep
    return os.path.realpath(out_dir) if os.path.islink(out_dir) else out_dir


def check_output_folder(out_dir: StrPath, force: bool = False, inputs: Iterable[StrPath] = (),
                        command: str | None = None, legacy_files: Sequence[str] = (),
                        reuse: bool = False) -> None:
    """The output-folder policy of every command (DataError naming the folder when refused).

    out_dir must not be a file-system root or the home folder, nor be, contain or lie inside
    any path of `inputs` (every file the command reads); it may be absent or an empty folder.
    A non-empty folder is used when `reuse` (a resumable output, datagen render's) and is
    otherwise refused, unless force=True and it holds a run of `command` (is_run_of): --force
    never replaces a folder the command did not make.
    """
    path = os.fspath(out_dir)
    out = os.path.realpath(path)
    shown = path if os.path.isabs(path) else f"{path} ({os.path.abspath(path)})"   # '..' named
    check_not_system_folder(out, shown)
    check_not_overlapping(out, inputs, shown)
    if not os.path.lexists(out):
        ancestor = os.path.dirname(out)
        while not os.path.lexists(ancestor):
            ancestor = os.path.dirname(ancestor)
        if not os.path.isdir(ancestor):
            raise DataError(shown, f"lies under a file, not a folder ({ancestor})")
        return
    if not os.path.isdir(out):
        raise DataError(shown, "exists and is not a folder")
    try:
        empty = not os.listdir(out)
    except OSError as err:
        raise os_error(shown, err) from None
    if empty or reuse:
        return
    if not force:
        raise DataError(shown, "output folder exists and is not empty (use --force to replace it, "
                                 "or choose another --out)")
    if command is None or not is_run_of(out, command, legacy_files):
        raise DataError(shown, f"is not a folder this command made (no {RUN_MARKER} of a "
                                 f"{command or 'its'} run): --force replaces only {command or 'its'} "
                                 "runs; choose another output folder")


_RANDOM = r"[a-z0-9_]{8}"   # tempfile's random part


def remove_stale_temporaries(out_dir: StrPath) -> None:
    """Delete what killed runs left beside out_dir: `.tmp-<name>-*` folders of publish_folder
    whose writer is gone (flock), `.old-<name>-*` folders of an interrupted replacement (put back
    as out_dir when a kill between the two renames left no out_dir) and `.del-<name>-*` folders
    of claim_output_folder that a kill left half deleted."""
    out_dir = os.fspath(out_dir).rstrip(os.sep)
    parent, name = os.path.dirname(out_dir) or ".", os.path.basename(out_dir)
    pattern = re.compile(r"^\.(tmp|old|del)-" + re.escape(name) + "-" + _RANDOM + f"({re.escape(LOCK_SUFFIX)})?$")
    try:
        names = os.listdir(parent)
    except OSError:
        return
    for entry in names:
        if not pattern.match(entry):
            continue
        tmp = os.path.join(parent, ".tmp-" + entry[len(".xxx-"):].removesuffix(LOCK_SUFFIX))
        if is_abandoned(tmp):
            path = os.path.join(parent, entry)
            if entry.startswith(".old-") and not os.path.lexists(out_dir) and os.path.isdir(path):
                os.replace(path, out_dir)     # killed between the two renames: the old run is back
                continue
            shutil.rmtree(path, ignore_errors=True)
            with contextlib.suppress(FileNotFoundError):
                os.remove(tmp + LOCK_SUFFIX)


def remove_stale_files(folder: StrPath) -> None:
    """Delete atomic_path's `.tmp-*` files directly inside `folder` (a killed writer's); call only
    while holding the folder's lock (lock_run_folder), so no live writer owns them."""
    pattern = re.compile(r"^\.tmp-" + _RANDOM + r"(\.\w+)?$")
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            if pattern.match(entry.name) and entry.is_file(follow_symlinks=False):
                with contextlib.suppress(FileNotFoundError):
                    os.remove(entry.path)


def publish_folder(out_dir: StrPath, build: Callable[[str], Any], force: bool = False,
                   inputs: Iterable[StrPath] = (), command: str | None = None,
                   legacy_files: Sequence[str] = ()) -> Any:
    """Call build(tmp_folder) in a temporary folder beside out_dir, then rename it to out_dir.

    The policy of check_output_folder applies (force replaces only a run of `command`); the new
    folder gets `command`'s run marker. Nothing is left in out_dir's place on error; an existing
    out_dir is replaced only once the new folder is complete. Leftovers of killed runs beside
    out_dir are removed first. Returns build's value.
    """
    out_dir = _resolved(out_dir)
    check_output_folder(out_dir, force, inputs, command, legacy_files)
    remove_stale_temporaries(out_dir)

    def still_replaceable() -> None:
        check_output_folder(out_dir, force, inputs, command, legacy_files)

    with _built_beside(out_dir, ".tmp-" + os.path.basename(out_dir) + "-", still_replaceable) as tmp:
        value = build(tmp)
        if command is not None:
            write_run_marker(tmp, command)
    return value


def claim_output_folder(out_dir: StrPath, force: bool = False, inputs: Iterable[StrPath] = (),
                        command: str | None = None, legacy_files: Sequence[str] = ()) -> FolderLock:
    """Prepare the output folder of a long run that writes into it as it goes (training).

    The policy of check_output_folder applies; with force, a folder holding a run of `command`
    (and no live one: lock_run_folder) is removed as a whole first. Returns the FolderLock of
    the folder, created, marked and locked for this run (hold it until the run ends).
    """
    out_dir = _resolved(out_dir)
    check_output_folder(out_dir, force, inputs, command, legacy_files)
    remove_stale_temporaries(out_dir)
    if os.path.isdir(out_dir) and os.listdir(out_dir):
        lock_run_folder(out_dir, command).release()    # refuses while another run writes there
        parent = make_parent(out_dir)
        old = tempfile.mkdtemp(prefix=".del-" + os.path.basename(out_dir) + "-", dir=parent)
        os.rmdir(old)
        _swap_folder(out_dir, None, old)
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as err:
        raise os_error(out_dir, err) from None
    return lock_run_folder(out_dir, command)


def _swap_folder(path: StrPath, new: StrPath | None, aside: StrPath) -> None:
    """The one swap of an output folder: put folder `new` (None: nothing) at `path`. An existing
    `path` is first renamed to `aside` and deleted at the end; it is put back when `new` cannot
    take its place. OSError -> DataError naming `path`."""
    try:
        if os.path.lexists(path):
            os.replace(path, aside)
        if new is not None:
            try:
                os.replace(new, path)
            except OSError:
                if os.path.lexists(aside):
                    os.replace(aside, path)
                raise
    except OSError as err:
        raise os_error(path, err) from None
    finally:
        if os.path.lexists(aside):
            shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def _built_beside(path: StrPath, prefix: str,
                  replace: Callable[[], None] | None = None) -> Iterator[str]:
    """The one build-beside routine: yield a new locked temporary folder `<prefix><random>` beside
    `path` (locked_temporary_folder: removed on failure); once the body succeeds it becomes
    `path`. A `path` already there then is kept when replace is None (another process made the
    same item first: the new folder is dropped), else replace() is called (it raises to refuse)
    and the folder is swapped in (_swap_folder)."""
    parent = make_parent(path)
    with locked_temporary_folder(parent, prefix) as tmp:
        yield tmp
        if replace is None:
            try:
                os.rename(tmp, path)
            except OSError as err:
                if err.errno not in (errno.ENOTEMPTY, errno.EEXIST) or not os.path.isdir(path):
                    raise os_error(path, err) from None
            return
        if os.path.lexists(path):
            replace()
        _swap_folder(path, tmp, os.path.join(parent, ".old-" + os.path.basename(tmp)[len(".tmp-"):]))


@contextlib.contextmanager
def locked_temporary_folder(parent: StrPath, prefix: str) -> Iterator[str]:
    """Yield a new folder `<parent>/<prefix><8 random chars>` while `<folder>.lock` beside it is
    flocked (is_abandoned tells a killed writer's leftovers from a live one's); the folder, if
    still there, and its lock file are removed at the end."""
    try:
        fd, lock_path = tempfile.mkstemp(prefix=prefix, suffix=LOCK_SUFFIX, dir=parent)
        fcntl.flock(fd, fcntl.LOCK_EX)
        tmp = lock_path[: -len(LOCK_SUFFIX)]
        os.mkdir(tmp, folder_mode())
    except OSError as err:
        raise os_error(parent, err) from None
    try:
        yield tmp
    finally:
        if os.path.exists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
        os.remove(lock_path)
        os.close(fd)


@contextlib.contextmanager
def atomic_directory(path: StrPath, prefix: str | None = None) -> Iterator[str]:
    """Yield a temporary folder beside `path` (locked_temporary_folder); on success rename it to
    `path`.

    When `path` already exists at the end (another process made the same item first), the
    temporary folder is discarded and the existing one kept. On failure the temporary folder is
    removed. `prefix` (default '.tmp-<name>-') starts the temporary folder's name; OSError in
    the body -> DataError naming `path`.
    """
    path = os.fspath(path).rstrip(os.sep)
    try:
        with _built_beside(path, prefix or ".tmp-" + os.path.basename(path) + "-") as tmp:
            yield tmp
    except OSError as err:
        raise os_error(path, err) from None


def is_abandoned(tmp_dir: str) -> bool:
    """True when a temporary folder of atomic_directory has no live writer: its lock file is
    missing (the writer was killed while cleaning up) or not locked by anyone."""
    try:
        fd = os.open(tmp_dir + LOCK_SUFFIX, os.O_RDWR)
    except FileNotFoundError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    finally:
        os.close(fd)


def remove_stale_directories(paths: Iterable[StrPath]) -> None:
    """Delete the temporary folders among `paths` (and their lock files) whose writer is gone (a
    killed run), leaving those of runs still working (shards side by side, a concurrent rerun)."""
    for path in paths:
        path = os.fspath(path).rstrip(os.sep)
        if path.endswith(LOCK_SUFFIX):   # an orphan lock file (killed before its folder was made)
            path = path[: -len(LOCK_SUFFIX)]
        if not os.path.isdir(path) and not os.path.exists(path + LOCK_SUFFIX):
            continue
        if is_abandoned(path):
            shutil.rmtree(path, ignore_errors=True)
            with contextlib.suppress(FileNotFoundError):
                os.remove(path + LOCK_SUFFIX)
