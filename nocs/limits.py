"""Bounds on values that would exhaust memory or time: checked before any work, refused in one line
that says the limit (DataError naming the value)."""

from __future__ import annotations

import os
from typing import Any

from nocs.errors import DataError

MAX_IMAGE_SIDE_PX = 16384
"""Largest image side accepted anywhere (OpenCV's resize and drawing work in int32 / short
coordinates; 16384 x 16384 RGB is already 805 MB)."""

MEMORY_FRACTION = 0.8
"""Share of the machine's available memory one run may plan to use."""


def available_memory_bytes() -> int | None:
    """Memory available to a new allocation now: MemAvailable of /proc/meminfo, else the free
    physical pages (os.sysconf); None when neither can be read."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def format_bytes(n: float) -> str:
    """A byte count for a message: '3.2 GB', '512 MB', '4.0e+18 bytes'."""
    n = float(n)
    if n >= 1e15:
        return f"{n:.1e} bytes"
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n:.0f} bytes"


def check_memory_estimate(what: str, bytes_needed: Any, available: Any | None = None) -> None:
    """DataError(what, ...) when a run would need more than MEMORY_FRACTION of the available
    memory (`available` bytes, default: available_memory_bytes()); the message gives both."""
    available = available_memory_bytes() if available is None else available
    if available is None:
        return
    limit = MEMORY_FRACTION * available
    if bytes_needed > limit:
        raise DataError(what, f"needs about {format_bytes(bytes_needed)} of memory, more than the "
                              f"{format_bytes(limit)} a run may use here ({MEMORY_FRACTION:.0%} of "
                              f"the {format_bytes(available)} available): choose a smaller value")


def check_image_size(what: str, width: int, height: int) -> None:
    """DataError(what, ...) unless width and height are whole pixels in 1..MAX_IMAGE_SIDE_PX."""
    try:
        ok = all(float(v) == int(v) and 1 <= int(v) <= MAX_IMAGE_SIDE_PX for v in (width, height))
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise DataError(what, f"image size {width}x{height}: each side must be 1 to "
                              f"{MAX_IMAGE_SIDE_PX} px")
