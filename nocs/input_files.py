"""Reading input files: regular files only, so a FIFO, a device or a folder given where a file is
expected is refused in one line instead of blocking (a FIFO) or never ending (/dev/zero)."""

from __future__ import annotations

import os
import stat

from nocs.errors import DataError
from nocs.type_aliases import StrPath

_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISDIR, "a folder"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def check_regular_file(path: StrPath) -> None:
    """DataError naming `path` unless it is a regular file (symlinks followed)."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise DataError(path, "file not found") from None
    except OSError as err:
        raise DataError(path, f"cannot read ({err.strerror or err})") from None
    if not stat.S_ISREG(mode):
        raise DataError(path, f"is {_kind(mode)}, not a regular file")


def read_bytes(path: StrPath) -> bytes:
    """The bytes of a regular file; DataError naming the path for anything else (not found, a
    FIFO or device, permission denied). Opened non-blocking, so a FIFO cannot block the open."""
    path = os.fspath(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise DataError(path, "file not found") from None
    except IsADirectoryError:
        raise DataError(path, "is a folder, not a regular file") from None
    except OSError as err:
        raise DataError(path, f"cannot read ({err.strerror or err})") from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise DataError(path, f"is {_kind(mode)}, not a regular file")
        with os.fdopen(fd, "rb", closefd=False) as f:
            return f.read()
    except OSError as err:
        raise DataError(path, f"cannot read ({err.strerror or err})") from None
    finally:
        os.close(fd)


def read_text(path: StrPath, encoding: str = "utf-8") -> str:
    """The text of a regular file (see read_bytes); DataError when it is not `encoding`."""
    data = read_bytes(path)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as err:
        raise DataError(path, f"not {encoding} text ({err.reason} at byte {err.start})") from None
