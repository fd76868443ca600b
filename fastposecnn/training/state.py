"""Resumable training state: the epoch-seeded sampler, RNG capture and the state file.

The data order of epoch e is a permutation drawn from Generator([seed, e]); a run resumed at
step n skips exactly the samples already seen, so resumed and uninterrupted runs agree.
"""

from __future__ import annotations

import io
import math
import random
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch

from nocs.atomic import atomic_write_bytes
from nocs.errors import DataError
from fastposecnn.torch_files import load_torch_file
from nocs.type_aliases import Array, StrPath


def epoch_order(n: int, seed: int, epoch: int) -> Array:
    """(n,) permutation of range(n) for `epoch` of a run seeded `seed`."""
    return np.random.default_rng([int(seed), int(epoch)]).permutation(n)


class ResumableSampler(torch.utils.data.Sampler):
    """Indices of one epoch for one rank, starting after `start` already-seen batches.

    Each rank takes every world-th index of the epoch's permutation (padded by wrapping so
    all ranks see the same number of batches); batches of `batch_size` are formed by the loader.
    """

    def __init__(self, n: int, seed: int, epoch: int, batch_size: int, start_batch: int = 0, rank: int = 0,
                 world: int = 1) -> None:
        self.n, self.seed, self.epoch = n, seed, epoch
        self.batch_size, self.start_batch, self.rank, self.world = batch_size, start_batch, rank, world

    @staticmethod
    def batches_per_epoch(n: int, batch_size: int, world: int = 1) -> int:
        return max(1, math.ceil(n / (batch_size * world)))

    def _indices(self) -> Array:
        order = epoch_order(self.n, self.seed, self.epoch)
        per_rank = self.batches_per_epoch(self.n, self.batch_size, self.world) * self.batch_size
        total = per_rank * self.world
        order = np.resize(order, total)  # wrap around to fill the last batches
        return order[self.rank::self.world][self.start_batch * self.batch_size:]

    def __iter__(self) -> Iterator[int]:
        return iter(int(i) for i in self._indices())

    def __len__(self) -> int:
        return len(self._indices())


def rng_state() -> dict[str, Any]:
    """Capture Python, numpy and torch (CPU and CUDA) global RNG states."""
    state = {"python": random.getstate(), "numpy": np.random.get_state(),
             "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def state_bytes(state: dict[str, Any]) -> bytes:
    """The bytes of a state file of `state` (dict)."""
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def save_state(path: StrPath, state: dict[str, Any]) -> None:
    """torch.save `state` (dict) atomically."""
    atomic_write_bytes(path, state_bytes(state))


STATE_KEYS = ("step", "epoch", "batch_in_epoch", "stage", "best", "model", "optimizer",
              "scheduler", "scaler", "rng", "config")


def _numpy_rng_globals() -> list[Any]:
    """What numpy's RNG state (a uint32 array) needs from torch's weights-only unpickler."""
    core = getattr(np, "_core", None) or np.core
    return [core.multiarray._reconstruct, np.ndarray, np.dtype, type(np.dtype(np.uint32))]


def load_state(path: StrPath) -> dict[str, Any]:
    """Read a state file written by save_state (torch's weights-only loader, admitting numpy's
    RNG state: a foreign file cannot run code) and check it is one; DataError if missing,
    unreadable or another kind of torch file."""
    state = load_torch_file(path, "training state", missing="file not found (nothing to resume)",
                            safe_globals=_numpy_rng_globals())
    missing = [k for k in STATE_KEYS if not isinstance(state, dict) or k not in state]
    if missing or not isinstance(state["config"], dict) or not isinstance(state["config"].get("model"), dict):
        what = f"missing {', '.join(missing[:4])}" if missing else "config without a model section"
        raise DataError(path, f"not an fpc-train training state ({what}); was it written by "
                              "fpc-train?")
    return state
