"""The output-folder rule of every command, in one place (built on nocs.atomic's writers).

- a file-system root, the home folder, and an output that is, contains or lies inside one of
  the run's inputs are always refused (`check_not_system_folder`, `check_not_overlapping`);
- an absent or empty folder is used; a folder holding another command's run (its RUN_MARKER,
  or the files such a run made before markers: LEGACY_RUN_FILES) is always refused;
- a folder holding a run of the same command: `publish_folder` (fpc-infer, fpc-metrics eval and
  compare) replaces it as a whole with `force`, `claim_output_folder` (fpc-train) empties it
  with `force` and locks it (flock on the marker) while it trains, `mark_shared_folder`
  (datagen render, resumable, shards side by side) writes into it;
- any other non-empty folder is refused, except by a resumable command (`reuse`);
- leftovers of killed runs beside the folder are removed (`remove_stale_temporaries`).
Every refusal is a DataError naming the folder (one line at the command line).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable
from typing import Any

from nocs.atomic import (LOCK_SUFFIX, TEMP_NAME_RANDOM, atomic_write_bytes, build_beside, is_abandoned,
                         make_parent, os_error, swap_folder)
from nocs.errors import DataError
from nocs.type_aliases import StrPath

RUN_MARKER = ".nocs-run"
"""File in every output folder a command made: JSON {"command": name}. --force replaces only a
folder holding one of the same command's (flocked by fpc-train while it trains)."""

LEGACY_RUN_FILES: dict[str, tuple[str, ...]] = {
    "fpc-train": ("run.json", "checkpoints"),
    "fpc-infer": ("detections.json", "infer_config.json"),
    "fpc-metrics eval": ("evaluation.json", "summary.csv"),
    "fpc-metrics compare": ("comparison.csv", "differences.csv"),
}
"""Command -> the files its runs made before run markers existed always hold (fixed names)."""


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

def write_run_marker(folder: StrPath, command: str | None) -> str:
    """Mark `folder` as holding a run of `command` -> the marker's path."""
    path = os.path.join(os.fspath(folder), RUN_MARKER)
    atomic_write_bytes(path, json.dumps({"command": command}).encode() + b"\n")
    return path


def run_command_of(folder: StrPath) -> str | None:
    """The command whose run `folder` holds (from its marker), or None."""
    try:
        with open(os.path.join(os.fspath(folder), RUN_MARKER), "rb") as f:
            command = json.loads(f.read(4096)).get("command")
    except (OSError, ValueError, AttributeError):
        return None
    return command if isinstance(command, str) else None


def run_in(folder: StrPath) -> str | None:
    """The command whose run `folder` holds: its marker's, else (a run made before markers) the
    command whose LEGACY_RUN_FILES it all holds; None for a folder no command made."""
    if os.path.exists(os.path.join(os.fspath(folder), RUN_MARKER)):
        return run_command_of(folder)
    return next((command for command, files in LEGACY_RUN_FILES.items()
                 if all(os.path.exists(os.path.join(folder, f)) for f in files)), None)


def is_run_of(folder: StrPath, command: str) -> bool:
    """True when `folder` holds a run of `command` (run_in)."""
    return run_in(folder) == command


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


# ----------------------------------------------------------------------------- the rule

def _resolved(out_dir: StrPath) -> str:
    """out_dir made absolute; a symlink to a folder is followed (the link stays and points at
    the new run)."""
    out_dir = os.path.abspath(os.fspath(out_dir)).rstrip(os.sep) or os.sep
    return os.path.realpath(out_dir) if os.path.islink(out_dir) else out_dir


def check_output_folder(out_dir: StrPath, force: bool = False, inputs: Iterable[StrPath] = (),
                        command: str | None = None, reuse: bool = False) -> None:
    """The output-folder rule of every command (DataError naming the folder when refused).

    out_dir must not be a file-system root or the home folder, nor be, contain or lie inside
    any path of `inputs` (every file the command reads); it may be absent or an empty folder.
    A folder holding another command's run (run_in) is refused. Another non-empty folder is used
    when `reuse` (a resumable output, datagen render's) and is otherwise refused, unless
    force=True and it holds a run of `command`: --force never replaces a folder the command did
    not make.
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
    if empty:
        return
    other = run_in(out)
    if other is not None and other != command:
        raise DataError(shown, f"is not a folder this command made: it holds a run of {other} "
                               f"({RUN_MARKER}), which {command or 'this command'} never writes "
                               "into or replaces; choose another output folder")
    if reuse:
        return
    if not force:
        raise DataError(shown, "output folder exists and is not empty (use --force to replace it, "
                                 "or choose another --out)")
    if command is None or other != command:
        raise DataError(shown, f"is not a folder this command made (no {RUN_MARKER} of a "
                                 f"{command or 'its'} run): --force replaces only {command or 'its'} "
                                 "runs; choose another output folder")


def mark_shared_folder(out_dir: StrPath, command: str, inputs: Iterable[StrPath] = ()) -> None:
    """Create out_dir if absent and mark it as holding runs of `command`: a resumable output that
    runs side by side share (datagen render's). The rule of check_output_folder with reuse=True
    applies (never a folder holding another command's run)."""
    check_output_folder(out_dir, inputs=inputs, command=command, reuse=True)
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as err:
        raise os_error(out_dir, err) from None
    if run_command_of(out_dir) != command:
        write_run_marker(out_dir, command)


def remove_stale_temporaries(out_dir: StrPath) -> None:
    """Delete what killed runs left beside out_dir: `.tmp-<name>-*` folders of publish_folder
    whose writer is gone (flock), `.old-<name>-*` folders of an interrupted replacement (put back
    as out_dir when a kill between the two renames left no out_dir) and `.del-<name>-*` folders
    of claim_output_folder that a kill left half deleted."""
    out_dir = os.fspath(out_dir).rstrip(os.sep)
    parent, name = os.path.dirname(out_dir) or ".", os.path.basename(out_dir)
    pattern = re.compile(r"^\.(tmp|old|del)-" + re.escape(name) + "-" + TEMP_NAME_RANDOM
                         + f"({re.escape(LOCK_SUFFIX)})?$")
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


def publish_folder(out_dir: StrPath, build: Callable[[str], Any], force: bool = False,
                   inputs: Iterable[StrPath] = (), command: str | None = None) -> Any:
    """Call build(tmp_folder) in a temporary folder beside out_dir, then rename it to out_dir.

    The rule of check_output_folder applies (force replaces only a run of `command`); the new
    folder gets `command`'s run marker. Nothing is left in out_dir's place on error; an existing
    out_dir is replaced only once the new folder is complete. Leftovers of killed runs beside
    out_dir are removed first. Returns build's value.
    """
    out_dir = _resolved(out_dir)
    check_output_folder(out_dir, force, inputs, command)
    remove_stale_temporaries(out_dir)

    def still_replaceable() -> None:
        check_output_folder(out_dir, force, inputs, command)

    with build_beside(out_dir, ".tmp-" + os.path.basename(out_dir) + "-", still_replaceable) as tmp:
        value = build(tmp)
        if command is not None:
            write_run_marker(tmp, command)
    return value


def claim_output_folder(out_dir: StrPath, force: bool = False, inputs: Iterable[StrPath] = (),
                        command: str | None = None) -> FolderLock:
    """Prepare the output folder of a long run that writes into it as it goes (training).

    The rule of check_output_folder applies; with force, a folder holding a run of `command`
    (and no live one: lock_run_folder) is removed as a whole first. Returns the FolderLock of
    the folder, created, marked and locked for this run (hold it until the run ends).
    """
    out_dir = _resolved(out_dir)
    check_output_folder(out_dir, force, inputs, command)
    remove_stale_temporaries(out_dir)
    if os.path.isdir(out_dir) and os.listdir(out_dir):
        lock_run_folder(out_dir, command).release()    # refuses while another run writes there
        parent = make_parent(out_dir)
        old = tempfile.mkdtemp(prefix=".del-" + os.path.basename(out_dir) + "-", dir=parent)
        os.rmdir(old)
        swap_folder(out_dir, None, old)
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as err:
        raise os_error(out_dir, err) from None
    return lock_run_folder(out_dir, command)
