"""The one reader of torch-saved files (checkpoints, training states, weights files): torch's
weights-only loader (a foreign file cannot run code), every failure a DataError naming the file."""

from __future__ import annotations

import io
from collections.abc import Iterable
from typing import Any

import torch

from nocs.errors import DataError
from nocs.type_aliases import StrPath


def read_file_bytes(path: StrPath, what: str, missing: str = "file not found") -> bytes:
    """The bytes of the file at `path` (DataError naming it when missing or a directory)."""
    try:
        with open(path, "rb") as f:
            return f.read()
    except FileNotFoundError:
        raise DataError(path, missing) from None
    except IsADirectoryError:
        raise DataError(path, f"is a directory, not a {what}") from None
    except OSError as err:
        raise DataError(path, f"unreadable {what} ({err.strerror or type(err).__name__})") from None


def load_torch_bytes(data: bytes, path: StrPath, what: str, safe_globals: Iterable[Any] = ()) -> Any:
    """torch.load of a file's bytes `data` (read from `path`, named in the errors) on the CPU,
    weights only, admitting `safe_globals` besides torch's own."""
    try:
        with torch.serialization.safe_globals(list(safe_globals)):
            return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises many types for a truncated, corrupt or foreign file
        msg = (str(err).strip().splitlines() or [""])[-1][:200]
        raise DataError(path, f"unreadable {what} ({type(err).__name__}: {msg})") from None


def load_torch_file(path: StrPath, what: str, missing: str = "file not found",
                    safe_globals: Iterable[Any] = ()) -> Any:
    """torch.load(path) on the CPU, weights only, admitting `safe_globals` besides torch's own.

    what: the kind of file, for the messages ("checkpoint" -> "unreadable checkpoint (...)",
    "is a directory, not a checkpoint"); missing: the problem stated for a missing file.
    """
    return load_torch_bytes(read_file_bytes(path, what, missing), path, what, safe_globals)
