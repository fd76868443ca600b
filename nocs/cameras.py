"""Pinhole intrinsics with pixel centres at integer coordinates (NOCS convention)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from nocs.config import Rule
from nocs.errors import ConfigError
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


def preset_at_size(preset: Intrinsics, width: int, height: int) -> Intrinsics:
    """A preset camera (CAMERA, REAL) for images of width x height.

    Of the preset's aspect ratio: the preset resized (Intrinsics.at_size). Of another: the largest
    centred crop of the preset's frame scaled by one factor s = max(W / W0, H / H0), the pictures
    the same camera takes in another aspect-ratio mode: fx, fy times s (the preset's pixels kept,
    square for CAMERA), the principal point moved with the crop (centred for CAMERA's).
    """
    w0, h0 = preset.width, preset.height
    if int(width) * h0 == int(height) * w0:
        return preset.at_size(width, height)
    s = max(width / w0, height / h0)
    return Intrinsics(preset.fx * s, preset.fy * s, (preset.cx + 0.5) * s - 0.5 - (w0 * s - width) / 2,
                      (preset.cy + 0.5) * s - 0.5 - (h0 * s - height) / 2, int(width), int(height))


def same_camera(a: Intrinsics, b: Intrinsics) -> bool:
    """Whether two Intrinsics describe the same camera at the same size (to float rounding)."""
    return (a.width, a.height) == (b.width, b.height) and bool(
        np.allclose([a.fx, a.fy, a.cx, a.cy], [b.fx, b.fy, b.cx, b.cy], rtol=1e-9, atol=1e-9))


def principal_point_inside(k: Intrinsics) -> bool:
    """Whether (cx, cy) lies inside k's image: pixel centres at integers, so -0.5 .. W - 0.5."""
    return -0.5 <= k.cx <= k.width - 0.5 and -0.5 <= k.cy <= k.height - 0.5


def principal_point_bounds(width: int, height: int) -> str:
    """'cx in -0.5..W-0.5, cy in -0.5..H-0.5': what principal_point_inside accepts, in words."""
    return f"cx in -0.5..{width - 0.5:g}, cy in -0.5..{height - 0.5:g}"


def check_principal_point(k: Intrinsics, source: str) -> Intrinsics:
    """k, or ValueError naming `source` unless its principal point lies inside the image (a point
    outside puts every pose far off: translations of metres)."""
    if not principal_point_inside(k):
        raise ValueError(f"{source} {k.text()} at {k.width}x{k.height}: the principal point lies outside "
                         f"the image (expected {principal_point_bounds(k.width, k.height)})")
    return k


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


INTRINSICS_FORMS = "'camera', 'real', 'fx,fy,cx,cy' or 'fx,fy,cx,cy@WxH'"


def intrinsics_size(text: str) -> tuple[int, int] | None:
    """The image size (W, H) an intrinsics text states ('fx,fy,cx,cy@WxH'); None when it states
    none (a preset, or bare numbers: those of the images they are given with)."""
    numbers, at, size = text.strip().lower().partition("@")
    if not at:
        return None
    try:
        return parse_size(size)
    except ValueError as err:
        raise ValueError(f"intrinsics {text!r}: {err}") from None


def parse_intrinsics(text: str, width: int = 640, height: int = 480) -> Intrinsics:
    """'camera' | 'real' | 'fx,fy,cx,cy' | 'fx,fy,cx,cy@WxH' -> Intrinsics of width x height images.

    Presets: preset_at_size. Bare numbers: taken as width x height's. Numbers @WxH: those of WxH
    images, rescaled exactly to width x height of the same aspect ratio; ConfigError for another
    (numbers of one frame cannot describe a crop of it or another camera).
    """
    key = text.strip().lower()
    if key in NAMED:
        return preset_at_size(NAMED[key], width, height)
    stated = intrinsics_size(key)
    try:
        fx, fy, cx, cy = (float(v) for v in key.partition("@")[0].split(","))
    except ValueError:
        raise ValueError(f"intrinsics {text!r}: expected {INTRINSICS_FORMS}") from None
    if stated is None:
        return Intrinsics(fx, fy, cx, cy, int(width), int(height))
    numbers = Intrinsics(fx, fy, cx, cy, *stated)
    if stated[0] * int(height) != stated[1] * int(width):
        raise ConfigError(f"intrinsics {text} are for {stated[0]}x{stated[1]} images, not {width}x{height} "
                          "(another aspect ratio: a crop or another camera, which they cannot describe)")
    return numbers.at_size(width, height)


def _checked_intrinsics_text(value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError
    parse_intrinsics(value, *(intrinsics_size(value) or (640, 480)))
    return value


INTRINSICS_RULE = Rule(_checked_intrinsics_text,
                       "camera, real, fx,fy,cx,cy or fx,fy,cx,cy@WxH (fx, fy > 0 and every value finite, "
                       "at most 1e7 px)")
"""Config rule (nocs.config) for an intrinsics text."""
