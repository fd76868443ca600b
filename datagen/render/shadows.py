"""Soft contact shadows on the support surface under each object (ambient occlusion, baked in 2-D).

Each object gets a "stamp" once per scene: its silhouette seen from above (the convex hull of its
vertices projected on its base plane), grown by the blur's sigma and blurred (sigma = softness x
its footprint radius), as occlusion in [0, strength] on a square of the plane around it, in the
object's own frame. A view warps each stamp into the image with the
homography of the plane y = 0 (datagen.render.shadows.stamp_to_image) and darkens every surface pixel by
1 - prod(1 - occlusion).
Objects and labels are untouched: only surface pixels change, in the synthetic-table mode (the
table) and the RGB-D mode (the real plane's visible pixels), and for any shading.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import cv2
import numpy as np

from datagen.scene.description import SceneObject
from nocs.type_aliases import Array

if TYPE_CHECKING:
    import trimesh

STAMP_PX = 64  # stamp resolution across its square


@dataclass(frozen=True)
class ShadowStamp:
    """Occlusion (STAMP_PX, STAMP_PX) float32 over [-half_m, half_m]^2 of the object's (x, z)."""

    half_m: float
    occlusion: np.ndarray


def shadow_stamp(parts: Iterable[tuple[str, trimesh.Trimesh]], scale_m: float, strength: float,
                 softness: float) -> ShadowStamp:
    """The ShadowStamp of an object from its parts (normalised frame) and scale s (metres)."""
    points = np.concatenate([np.asarray(m.vertices)[:, [0, 2]] for _, m in parts]) * scale_m
    radius = float(np.max(np.linalg.norm(points, axis=1)))
    sigma_m = max(softness * radius, 0.004)
    half = radius + 4 * sigma_m
    cell = 2 * half / STAMP_PX
    hull = cv2.convexHull(np.round(((points + half) / cell - 0.5) * 16).astype(np.int32))
    mask = np.zeros((STAMP_PX, STAMP_PX), np.float32)
    cv2.fillConvexPoly(mask, hull, 1.0, lineType=cv2.LINE_AA, shift=4)
    # grown by one sigma before the blur, so the contact line itself gets ~84 % of the strength
    grow = max(int(round(sigma_m / cell)), 1)
    mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * grow + 1, 2 * grow + 1)))
    blurred = cv2.GaussianBlur(mask, (0, 0), sigma_m / cell)
    return ShadowStamp(half, (strength * np.clip(blurred / max(float(blurred.max()), 1e-6), 0, 1)
                              ).astype(np.float32))


def stamp_to_image(stamp: ShadowStamp, obj: SceneObject, world2cam: Array, K: Array) -> Array:
    """(3, 3) homography from stamp pixels (column, row; centres at integers) to image pixels.

    stamp px -> object-local (x, z) on the plane -> world (x, 0, z) -> camera -> K: the plane
    y = 0 maps to the image by K [r1 r3 t] (columns 1 and 3 of world2cam's rotation, its
    translation), a homography; composed with the stamp's affine grid.
    """
    cell = 2 * stamp.half_m / STAMP_PX
    grid = np.array([[cell, 0.0, 0.5 * cell - stamp.half_m],      # stamp px -> local (x, z)
                     [0.0, cell, 0.5 * cell - stamp.half_m],
                     [0.0, 0.0, 1.0]])
    R = obj.R_obj2world
    local_to_world = np.array([[R[0, 0], R[0, 2], obj.t_obj2world_m[0]],  # (x, z) -> world (x, z)
                               [R[2, 0], R[2, 2], obj.t_obj2world_m[2]],
                               [0.0, 0.0, 1.0]])
    plane_to_cam = np.stack([world2cam[:3, 0], world2cam[:3, 2], world2cam[:3, 3]], axis=1)
    return np.asarray(K) @ plane_to_cam @ local_to_world @ grid


def _stamp_box_px(stamp: ShadowStamp, obj: SceneObject, world2cam: Array, K: Array, width: int,
                  height: int) -> tuple[int, int, int, int] | None:
    """Image-space (x0, y0, x1, y1) bounding the stamp's square, or None when the square is not
    wholly in front of the camera (then it is skipped: a surface under the camera is not seen)."""
    c = np.array([[sx, 0.0, sz] for sx in (-1, 1) for sz in (-1, 1)]) * stamp.half_m
    corners = c @ obj.R_obj2world.T + obj.t_obj2world_m * [1, 0, 1]
    cam = corners @ world2cam[:3, :3].T + world2cam[:3, 3]
    if np.any(cam[:, 2] <= 1e-3):
        return None
    uv = cam @ np.asarray(K).T
    uv = uv[:, :2] / uv[:, 2:]
    x0, y0 = np.floor(uv.min(0)).astype(int)
    x1, y1 = np.ceil(uv.max(0)).astype(int) + 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
    return (x0, y0, x1, y1) if x0 < x1 and y0 < y1 else None


def shadow_occlusion_box(stamps: Sequence[ShadowStamp], objects: Sequence[SceneObject], cam2world: Array, K: Array,
                         width: int, height: int) -> tuple[Array | None, tuple[int, int, int, int] | None]:
    """(occlusion, box): occlusion (y1 - y0, x1 - x0) float32 in [0, 1) of the world plane y = 0
    over the image box (x0, y0, x1, y1) that the stamps of `objects` reach (equal lengths), or
    (None, None) when none does. Each stamp is warped into the image by its homography
    (cv2.warpPerspective); overlapping stamps combine as 1 - prod(1 - occlusion)."""
    world2cam = np.linalg.inv(np.asarray(cam2world, dtype=np.float64))
    boxes = [(stamp, obj, _stamp_box_px(stamp, obj, world2cam, K, width, height))
             for stamp, obj in zip(stamps, objects)]
    boxes = [(stamp, obj, box) for stamp, obj, box in boxes if box is not None]
    if not boxes:
        return None, None
    ux0, uy0 = min(b[2][0] for b in boxes), min(b[2][1] for b in boxes)
    ux1, uy1 = max(b[2][2] for b in boxes), max(b[2][3] for b in boxes)
    light = np.ones((uy1 - uy0, ux1 - ux0), np.float32)
    for stamp, obj, (x0, y0, x1, y1) in boxes:
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        warped = cv2.warpPerspective(stamp.occlusion, shift @ stamp_to_image(stamp, obj, world2cam, K),
                                     (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                                     borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
        light[y0 - uy0:y1 - uy0, x0 - ux0:x1 - ux0] *= 1.0 - warped
    return 1.0 - light, (ux0, uy0, ux1, uy1)


def shadow_occlusion(stamps: Sequence[ShadowStamp], objects: Sequence[SceneObject], cam2world: Array, K: Array,
                     width: int, height: int) -> Array:
    """(H, W) float32 occlusion in [0, 1) of the world plane y = 0 seen by the camera (0 where no
    stamp reaches): shadow_occlusion_box pasted into a full image."""
    full = np.zeros((height, width), np.float32)
    occlusion, box = shadow_occlusion_box(stamps, objects, cam2world, K, width, height)
    if box is not None:
        full[box[1]:box[3], box[0]:box[2]] = occlusion
    return full


def apply_contact_shadows(rgb: Array, occlusion: Array, surface: Array,
                          box: tuple[int, int, int, int] | None = None) -> Array:
    """Darken `rgb` (H, W, 3) uint8 by `occlusion` on the `surface` (H, W) bool pixels -> new rgb.

    occlusion is (H, W), or the crop of the image box (x0, y0, x1, y1) when `box` is given.
    """
    out = rgb.copy()
    x0, y0, x1, y1 = box if box is not None else (0, 0, rgb.shape[1], rgb.shape[0])
    factor = np.where(surface[y0:y1, x0:x1], 1.0 - occlusion, 1.0).astype(np.float32)
    out[y0:y1, x0:x1] = cv2.multiply(np.ascontiguousarray(rgb[y0:y1, x0:x1]),
                                     cv2.merge((factor, factor, factor)), dtype=cv2.CV_8U)
    return out
