"""A render folder's `manifest.json`: written, or checked against this run's settings, under a
claim that runs side by side into one folder (shards, the same command twice) cannot both win
with different settings.

Every run holds a shared flock on the output folder itself (no file is added) while it renders.
A run that finds no other live run (an exclusive flock succeeds) writes the manifest, or checks
it when the folder holds a finished scene (a manifest left by a run that failed before its first
scene blocks nothing), then keeps a shared flock and reads the manifest back: a run that slipped
in between has rewritten it, and this one is refused. A run that finds others live takes the
shared flock (once their claim is done) and must match the manifest they wrote. Where the file
system has no flock, a warning says that only the one-after-the-other check applies.
"""

from __future__ import annotations

import fcntl
import json
import os
import sys
import time
from typing import Any

from nocs.atomic import atomic_write_bytes
from nocs.config import check_same_settings
from nocs.dataset_io import MANIFEST_NAME
from nocs.errors import DataError
from nocs.type_aliases import StrPath

OTHER_SETTINGS = "the folder holds data made with other settings"
OTHER_RUN = "another datagen render is writing into this folder with other settings"
ADVICE = "resume with the same arguments or choose another --out"
_RETRIES = 50          # waits of 0.1 s for a live run's manifest (its claimer may have failed)


def has_scenes(out: StrPath) -> bool:
    """True when `out` holds at least one finished scene folder (<scene:05d>)."""
    return any(len(name) == 5 and name.isdigit() and os.path.isdir(os.path.join(out, name))
               for name in os.listdir(out))


def read_manifest(path: StrPath) -> dict[str, Any] | None:
    """The manifest at `path` as a dict, or None when there is none; DataError when unreadable."""
    try:
        with open(path) as f:
            old = json.load(f)
    except FileNotFoundError:
        return None
    except (OSError, json.JSONDecodeError) as err:
        raise DataError(path, f"unreadable manifest ({err})") from None
    if not isinstance(old, dict):
        raise DataError(path, "unreadable manifest (not a JSON object)")
    return old


def write_manifest(path: StrPath, manifest: dict[str, Any]) -> None:
    atomic_write_bytes(path, (json.dumps(manifest, indent=1, sort_keys=True) + "\n").encode())


class ManifestClaim:
    """The shared flock of a run on its output folder; release() when the run ends."""

    def __init__(self, fd: int | None) -> None:
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def _flock(fd: int, mode: int) -> bool | None:
    """flock -> True, False when another process holds a conflicting lock (LOCK_NB), None when the
    file system has no flock."""
    try:
        fcntl.flock(fd, mode)
        return True
    except BlockingIOError:
        return False
    except OSError:
        return None


def claim_manifest(out: StrPath, new: dict[str, Any],
                   added_defaults: dict[str, Any] | None = None) -> ManifestClaim:
    """Write `<out>/manifest.json` (the dict `new`) or check the one there -> ManifestClaim.
    Settings the manifest there lacks count as `added_defaults` (e.g. {"config": the defaults}:
    settings added since that folder was rendered, whose defaults draw as before).

    DataError(manifest, '<why> (<key> <old> there, <new> here, ...): <advice>') when a finished
    scene or another live run holds other settings (`scenes` aside: a dataset may be extended,
    and the manifest then records the larger count).
    """
    path = os.path.join(out, MANIFEST_NAME)
    os.makedirs(out, exist_ok=True)
    fd = os.open(out, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    try:
        for _ in range(_RETRIES):
            alone = _flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if alone is None:
                print(f"warning: {out}: no file locks here: runs started side by side with other "
                      "settings are not caught (one after the other they are)", file=sys.stderr)
                _write_or_check(path, out, new, added_defaults)
                return ManifestClaim(fd)
            if alone:
                _write_or_check(path, out, new, added_defaults)
                _flock(fd, fcntl.LOCK_SH)           # not atomic: a run may slip in here
                _check_live(path, read_manifest(path), new, added_defaults)
                return ManifestClaim(fd)
            _flock(fd, fcntl.LOCK_SH)               # waits while another run claims
            old = read_manifest(path)
            if old is not None:
                _check_live(path, old, new, added_defaults)
                if int(new["scenes"]) > int(old.get("scenes", 0)):
                    write_manifest(path, new)
                return ManifestClaim(fd)
            _flock(fd, fcntl.LOCK_UN)               # its claimer failed before writing: again
            time.sleep(0.1)
        raise DataError(path, "other runs in this folder left no manifest: try again")
    except BaseException:
        os.close(fd)
        raise


def _write_or_check(path: StrPath, out: StrPath, new: dict[str, Any],
                    added_defaults: dict[str, Any] | None) -> None:
    """With no other run live: check the manifest against `new` once a scene exists, then write."""
    old = read_manifest(path) if has_scenes(out) else None
    if old is not None:
        check_same_settings(path, old, new, OTHER_SETTINGS, ADVICE, ignore=("scenes",),
                            added_defaults=added_defaults)
        new["scenes"] = max(int(old.get("scenes", 0)), int(new["scenes"]))
    write_manifest(path, new)


def _check_live(path: StrPath, old: dict[str, Any] | None, new: dict[str, Any],
                added_defaults: dict[str, Any] | None) -> None:
    """The manifest a live run wrote (`old`; None: removed under us) must hold `new`'s settings."""
    if old is None:
        raise DataError(path, f"{OTHER_RUN}: the manifest was removed: {ADVICE}")
    check_same_settings(path, old, new, OTHER_RUN, ADVICE, ignore=("scenes",), added_defaults=added_defaults)
