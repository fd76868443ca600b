"""Pinhole intrinsics with pixel centres at integer coordinates (NOCS convention)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from nocs.config import Rule
from nocs.type_aliases import Array


MAX_INTRINSIC_PX = 1e7
"""Bound on |fx|, |fy|, |cx|, |cy| (pixels): 1e7 px is about 17,000 times CAMERA's focal length;
larger values only overflow projections (and drawing) downstream."""


@dataclass(frozen=True)
class Intrinsics:
    """fx, fy, cx, cy in pixels for an image of width x height pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int = 640
    height: int = 480

    def __post_init__(self) -> None:
        """ValueError unless fx, fy > 0 and finite, cx, cy finite and the size positive."""
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v) for v in values):
            raise ValueError(f"intrinsics fx,fy,cx,cy = {self.text()}: every value must be a finite number")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"intrinsics fx,fy,cx,cy = {self.text()}: fx and fy must be positive")
        if max(abs(v) for v in values) > MAX_INTRINSIC_PX:
            raise ValueError(f"intrinsics fx,fy,cx,cy = {self.text()}: every value must be at most "
                             f"{MAX_INTRINSIC_PX:g} px in size")
        if int(self.width) < 1 or int(self.height) < 1:
            raise ValueError(f"intrinsics: image size {self.width}x{self.height} must be positive")

    def text(self) -> str:
        """'fx,fy,cx,cy' (what parse_intrinsics reads back)."""
        return ",".join(f"{v:g}" if isinstance(v, (int, float)) else str(v)
                        for v in (self.fx, self.fy, self.cx, self.cy))

    @property
    def K(self) -> Array:
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def resized(self, width: int, height: int) -> Intrinsics:
        """Intrinsics of the same camera after resizing the image to width x height.

        Pixel centres stay at integers: u' = (u + 0.5) * sx - 0.5.
        """
        sx, sy = width / self.width, height / self.height
        return Intrinsics(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5,
                          (self.cy + 0.5) * sy - 0.5, int(width), int(height))

    def at_size(self, width: int, height: int) -> Intrinsics:
        """These intrinsics for images of width x height: `self` when they are already for that
        size (no rounding), else resized."""
        if (self.width, self.height) == (int(width), int(height)):
            return self
        return self.resized(width, height)

    def as_dict(self) -> dict[str, float]:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "width": self.width, "height": self.height}


CAMERA = Intrinsics(577.5, 577.5, 319.5, 239.5, 640, 480)
REAL = Intrinsics(591.0125, 590.16775, 322.525, 244.11084, 640, 480)
NAMED = {"camera": CAMERA, "real": REAL}


def parse_size(text: str, minimum: Any = 1) -> tuple[int, int]:
    """'WxH' -> (width, height) in pixels; ValueError naming the text when malformed or below
    `minimum` pixels on a side."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise ValueError(f"size {text!r}: expected WxH, e.g. 320x240") from None
    if w < minimum or h < minimum:
        raise ValueError(f"size {text!r}: width and height must be at least {minimum} px")
    return w, h


def parse_intrinsics(text: str, width: int = 640, height: int = 480) -> Intrinsics:
    """'camera' | 'real' | 'fx,fy,cx,cy' -> Intrinsics (named ones resized to width x height)."""
    key = text.strip().lower()
    if key in NAMED:
        base = NAMED[key]
        return base.at_size(width, height)
    try:
        fx, fy, cx, cy = (float(v) for v in key.split(","))
    except ValueError:
        raise ValueError(f"intrinsics {text!r}: expected 'camera', 'real' or 'fx,fy,cx,cy'") from None
    return Intrinsics(fx, fy, cx, cy, int(width), int(height))


def _checked_intrinsics_text(value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError
    parse_intrinsics(value)
    return value


INTRINSICS_RULE = Rule(_checked_intrinsics_text,
                       "camera, real or fx,fy,cx,cy (fx, fy > 0 and every value finite, at most 1e7 px)")
"""Config rule (nocs.config) for an intrinsics text."""
