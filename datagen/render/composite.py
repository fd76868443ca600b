"""Putting a rendered view over its background: a plain image, or a real RGB-D frame.

The colour pass is premultiplied by coverage (cleared to transparent black), so a background goes
under it as rgb = colour + (1 - alpha) * background. Over an RGB-D frame (CAMERA's mixed reality)
an object shows only where it is in front of the real geometry: real objects occlude synthetic
ones, and the labels follow (mask, NOCS, boxes and handle visibility come from the masked passes).
"""

from __future__ import annotations

import cv2
import numpy as np

from nocs.type_aliases import Array


def over_background(rgba: Array, background_rgb: Array) -> Array:
    """(H, W, 4) uint8 premultiplied colour over (H, W, 3) uint8 RGB -> (H, W, 3) uint8."""
    inverse = cv2.subtract(255, np.ascontiguousarray(rgba[:, :, 3]))  # type: ignore[call-overload]  # cv2's stubs take no scalar
    behind = cv2.multiply(background_rgb, cv2.merge((inverse, inverse, inverse)), scale=1 / 255)
    return cv2.add(cv2.cvtColor(np.ascontiguousarray(rgba), cv2.COLOR_RGBA2RGB), behind)


def in_front_of_frame(object_depth_m: Array, frame_depth_m: Array, margin_m: float) -> Array:
    """(H, W) bool: pixels where a rendered object is visible in front of the frame's geometry.

    object_depth_m: rendered objects' depth (0 = none); frame_depth_m: the sensor's (0 = hole).
    Visible where the object is at most `margin_m` behind the real surface (sensor noise must not
    eat the object's base where it stands on the real plane), or where the sensor has a hole
    (no evidence of anything in front).
    """
    drawn = object_depth_m > 0
    return drawn & ((frame_depth_m <= 0) | (object_depth_m <= frame_depth_m + margin_m))


def _coverage_in_front(object_depth_m: Array, visible: Array, frame_depth_m: Array, margin_m: float) -> Array:
    """(H, W) bool for the colour pass: `visible` on single-sampled object pixels, and on the
    anti-aliased fringe beyond them the test made with the nearest neighbouring object depth."""
    far = np.float32(1e9)
    nearest = cv2.erode(np.where(object_depth_m > 0, object_depth_m, far), np.ones((3, 3), np.uint8))
    fringe = (frame_depth_m <= 0) | (nearest <= frame_depth_m + margin_m)
    return np.where(object_depth_m > 0, visible, fringe)


def compose_over_frame(passes: dict[str, Array], frame_rgb: Array, frame_depth_m: Array,
                       margin_m: float) -> tuple[Array, dict[str, Array]]:
    """Composite a view of objects (no table) over an RGB-D frame -> (rgb, composed passes).

    rgb: (H, W, 3) uint8. Composed passes: instance / handle only where the object is visible,
    depth_m = the object's depth there and the frame's elsewhere (its holes stay 0), table empty,
    and "occluded" (H, W) bool: object pixels hidden by real geometry. The work is done inside
    the box of the pixels either pass touched.
    """
    rgba, depth = passes["rgba"], passes["depth_m"]
    h, w = depth.shape
    touched = (rgba[:, :, 3] > 0) | (depth > 0)
    x, y, bw, bh = cv2.boundingRect(touched.view(np.uint8))
    box = (slice(y, y + bh), slice(x, x + bw))
    instance, handle = np.zeros((h, w), np.uint8), np.zeros((h, w), bool)
    occluded = np.zeros((h, w), bool)
    composed_depth = frame_depth_m.astype(np.float32, copy=True)
    rgb = frame_rgb.copy()
    if bw and bh:
        d, real = depth[box], frame_depth_m[box]
        visible = in_front_of_frame(d, real, margin_m)
        keep = _coverage_in_front(d, visible, real, margin_m)
        crop = np.ascontiguousarray(rgba[box])
        shown = cv2.bitwise_and(crop, crop, mask=keep.view(np.uint8))
        rgb[box] = over_background(shown, frame_rgb[box])
        instance[box] = np.where(visible, passes["instance"][box], 0)
        handle[box] = passes["handle"][box] & visible
        composed_depth[box] = np.where(visible, d, real)
        occluded[box] = (d > 0) & ~visible
    composed = dict(passes)
    composed.update(instance=instance, handle=handle, depth_m=composed_depth,
                    table=np.zeros((h, w), bool), occluded=occluded)
    return rgb, composed
