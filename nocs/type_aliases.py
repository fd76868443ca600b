"""Type aliases of the annotated API (nocs/, metrics/): paths and arrays."""

from __future__ import annotations

import os
from typing import Any

import numpy.typing as npt

StrPath = str | os.PathLike[str]
"""A file-system path: str or pathlib.Path."""

Array = npt.NDArray[Any]
"""A numpy array (its shape and dtype are given in the docstring)."""

ArrayLike = npt.ArrayLike
"""Anything np.asarray takes: an array, a number, a (nested) list of numbers."""
