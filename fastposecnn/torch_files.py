"""The one reader of torch-saved files (checkpoints, training states, weights files): torch's
weights-only loader (a foreign file cannot run code), every failure a DataError naming the file."""

import torch

from nocs.errors import DataError


def load_torch_file(path, what, missing="file not found", safe_globals=()):
    """torch.load(path) on the CPU, weights only, admitting `safe_globals` besides torch's own.

    what: the kind of file, for the messages ("checkpoint" -> "unreadable checkpoint (...)",
    "is a directory, not a checkpoint"); missing: the problem stated for a missing file.
    """
    try:
        with torch.serialization.safe_globals(list(safe_globals)):
            return torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise DataError(path, missing) from None
    except IsADirectoryError:
        raise DataError(path, f"is a directory, not a {what}") from None
    except Exception as err:  # torch raises many types for a truncated, corrupt or foreign file
        msg = (str(err).strip().splitlines() or [""])[-1][:200]
        raise DataError(path, f"unreadable {what} ({type(err).__name__}: {msg})") from None
