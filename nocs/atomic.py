"""Atomic outputs: a file or a folder appears whole or not at all (built beside, then renamed).

The writers of every command (nocs.output_folder holds the rule for a run's output folder):
- `atomic_write_bytes` / `atomic_path`: one file;
- `build_beside` / `swap_folder`: a folder built beside its place, then swapped in whole;
- `atomic_directory`: one item folder inside a shared output (a rendered scene): when another
  process finished the same item first, that one is kept and this one is dropped;
- `is_abandoned`, `remove_stale_directories`, `remove_stale_files`: what killed writers left.
Outputs get the permissions a plain open() / mkdir() would give under the user's umask (not the
private 0600 / 0700 of temporary files). OS failures raise DataError naming the path and reason.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator

from nocs.errors import DataError
from nocs.type_aliases import StrPath

LOCK_SUFFIX = ".lock"
TEMP_NAME_RANDOM = r"[a-z0-9_]{8}"
"""The random part of tempfile's names (a regular expression)."""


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


def swap_folder(path: StrPath, new: StrPath | None, aside: StrPath) -> None:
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
def build_beside(path: StrPath, prefix: str,
                  replace: Callable[[], None] | None = None) -> Iterator[str]:
    """The one build-beside routine: yield a new locked temporary folder `<prefix><random>` beside
    `path` (locked_temporary_folder: removed on failure); once the body succeeds it becomes
    `path`. A `path` already there then is kept when replace is None (another process made the
    same item first: the new folder is dropped), else replace() is called (it raises to refuse)
    and the folder is swapped in (swap_folder)."""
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
        swap_folder(path, tmp, os.path.join(parent, ".old-" + os.path.basename(tmp)[len(".tmp-"):]))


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
        with build_beside(path, prefix or ".tmp-" + os.path.basename(path) + "-") as tmp:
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


def remove_stale_files(folder: StrPath) -> None:
    """Delete atomic_path's `.tmp-*` files directly inside `folder` (a killed writer's); call only
    while holding the folder's lock (nocs.output_folder.lock_run_folder), so no live writer owns
    them."""
    pattern = re.compile(r"^\.tmp-" + TEMP_NAME_RANDOM + r"(\.\w+)?$")
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            if pattern.match(entry.name) and entry.is_file(follow_symlinks=False):
                with contextlib.suppress(FileNotFoundError):
                    os.remove(entry.path)
