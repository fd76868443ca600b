"""An LRU cache of loaded inputs (meshes, background frames) that also remembers the inputs found
unusable: each of those is reported once, as a SkippedInput warning, and never loaded again."""

from __future__ import annotations

import warnings
from collections import OrderedDict
from typing import Any

from nocs.errors import SkippedInput


class LoadCache:
    """At most `max_items` loaded values (least recently used dropped first) plus a memo
    {key: problem} of the keys skipped as unusable (kept for the cache's lifetime)."""

    def __init__(self, max_items: int) -> None:
        self.max_items = int(max_items)
        self._values: OrderedDict[Any, Any] = OrderedDict()
        self.skipped: dict[Any, str] = {}

    def get(self, key: Any) -> Any:
        """The cached value of `key` (marked most recently used), or None when not cached."""
        if key not in self._values:
            return None
        self._values.move_to_end(key)
        return self._values[key]

    def put(self, key: Any, value: Any) -> Any:
        """Cache `value` under `key` -> value."""
        self._values[key] = value
        self._values.move_to_end(key)
        while len(self._values) > self.max_items:
            self._values.popitem(last=False)
        return value

    def skip(self, key: Any, problem: str, message: str, stacklevel: int = 3) -> None:
        """Remember `key` as unusable (`problem`) and warn `message` (SkippedInput) once."""
        self.skipped[key] = problem
        warnings.warn(message, SkippedInput, stacklevel=stacklevel)

    def __contains__(self, key: Any) -> bool:
        """True when `key` is cached; skipped keys are tested with `key in cache.skipped`."""
        return key in self._values
