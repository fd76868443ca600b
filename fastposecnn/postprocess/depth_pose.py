"""RGB-D decoding: an instance's translation (and optionally metric size) from measured depth.

Pure numpy functions. The network's pose gives the ray to the object's centre (the voted
centroid), its rotation and size; the depth pixels under its predicted mask give how far away the
visible surface is. The surface lies in front of the box centre, so the centre's depth is the
surface's robust depth plus an offset that the predicted rotation and size give:

- "none": no offset (the centre at the surface's median depth);
- "half-extent": half the box's extent along the viewing ray (the support function of the box,
  sum_i |d_i| s_i / 2 with d = R^T ray): the nearest corner's depth, an upper bound;
- "visible-box": the median camera-z offset of the box's visible faces, weighted by the image
  area each covers (the predicted pose's visible-surface model; orthographic along the ray);
- "category" (the default): visible-box x the category's factor (SURFACE_FACTORS, 1 for a
  category without one): real shapes are not boxes (a bottle's shoulders, a can's round side lie
  nearer the centre; a bowl's inside and a laptop's screen lie behind it, a negative factor).

SURFACE_FACTORS were fitted by `python benchmarks/bench_rgbd.py --fit` (the median per category of
(true centre depth - surface depth) / visible-box offset, with the oracle's exact masks, rotations
and sizes, on 40 default renders of seed 4242, not a held-out seed): with them the oracle's
median |centre depth error| per category is 2-19 mm, against 10-53 mm with no offset.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from nocs.type_aliases import Array, ArrayLike

DEPTH_OFFSETS = ("category", "visible-box", "half-extent", "none")
SURFACE_FACTORS = {"bottle": 0.56, "bowl": -0.87, "camera": 0.84, "can": 1.08, "laptop": -0.58,
                   "mug": 0.26}
DEPTH_SIZES = ("predicted", "scaled")
MAD_TO_SIGMA = 1.4826          # MAD of a normal distribution x this = its standard deviation
MAX_SAMPLES = 2048             # depths per instance that its robust statistics use
_FACE_GRID = 8                 # samples per side of each box face (visible-box)


@dataclass(frozen=True)
class DepthSettings:
    """How depth replaces the predicted translation (fpc-infer --depth).

    offset: DEPTH_OFFSETS; size: "predicted" (keep the network's metric size) or "scaled" (scale
    it with the depth correction: a monocular network's size and depth err together);
    erode_px: mask erosion in processed pixels (mixed pixels and mask-edge error), at least 1
    input pixel; min_pixels: fewer valid pixels after erosion falls back to the uneroded mask,
    fewer than that keeps the RGB translation; reject_sigmas, min_window_m, window_frac: depth
    inliers lie within max(reject_sigmas x sigma_MAD, min_window_m + window_frac x median)
    of the median (real things in front, background bleeding through the mask edge);
    factors: the "category" offset's factor per class id (index 0: background, unused)."""

    offset: str = "category"
    size: str = "predicted"
    erode_px: float = 1.0
    min_pixels: int = 12
    reject_sigmas: float = 3.0
    min_window_m: float = 0.01
    window_frac: float = 0.02
    factors: tuple[float, ...] = ()

    @staticmethod
    def factors_of(class_names: Sequence[str]) -> tuple[float, ...]:
        """The factors tuple of a category table's class_names (background first)."""
        return tuple(float(SURFACE_FACTORS.get(name, 1.0)) for name in class_names)

    def factor(self, class_id: int) -> float:
        """The offset's factor for class_id: its category's for "category", else 1."""
        if self.offset != "category":
            return 1.0
        return self.factors[class_id] if class_id < len(self.factors) else 1.0

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def eroded_mask(mask: Array, radius_px: int) -> Array:
    """(H, W) bool mask eroded by a disc of radius radius_px pixels (> 0; outside counts as off)."""
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_px + 1, 2 * radius_px + 1))
    return cv2.erode(mask.astype(np.uint8), kernel, borderValue=0).astype(bool)


def mask_depths(depth_m: Array, mask: Array, erode_px: float, min_pixels: int) -> Array:
    """Valid (> 0) depths under `mask`, eroded by a disc of radius erode_px input pixels (the
    uneroded mask when erosion leaves fewer than min_pixels valid pixels).

    depth_m (H, W) float metres, 0 = hole; mask (H, W) bool -> (N,) float64 metres."""
    r = int(round(erode_px))
    if r > 0:
        values = depth_m[eroded_mask(mask, r)]
        values = values[values > 0]
        if values.size >= min_pixels:
            return values.astype(np.float64)
    values = depth_m[mask]
    return values[values > 0].astype(np.float64)


def robust_surface_depth(depths: Array, reject_sigmas: float = 3.0, min_window_m: float = 0.01,
                         window_frac: float = 0.02, max_samples: int = MAX_SAMPLES) -> tuple[float, int]:
    """(N,) depths (metres) of one instance's pixels -> (median of the inliers, inlier count).

    Inliers lie within max(reject_sigmas x 1.4826 MAD, min_window_m + window_frac x median) of
    the median: occluders in front and background behind the mask edge are rejected; sensor
    noise averages out in the median. Of more than max_samples depths, an evenly strided
    max_samples are used (the medians cost O(N)). NaN, 0 for no depths."""
    if depths.size == 0:
        return float("nan"), 0
    if depths.size > max_samples:
        depths = depths[:: -(-depths.size // max_samples)]
    med = float(np.median(depths))
    mad = float(np.median(np.abs(depths - med)))
    window = max(reject_sigmas * MAD_TO_SIGMA * mad, min_window_m + window_frac * med)
    inliers = depths[np.abs(depths - med) <= window]
    return float(np.median(inliers)), int(inliers.size)


def _box_face_samples() -> tuple[Array, Array]:
    """Unit-box face samples: points (6 G^2, 3) in [-0.5, 0.5]^3 and their outward normals."""
    g = (np.arange(_FACE_GRID) + 0.5) / _FACE_GRID - 0.5
    a, b = (x.ravel() for x in np.meshgrid(g, g))
    points, normals = [], []
    for axis in range(3):
        others = [k for k in range(3) if k != axis]
        for sign in (-0.5, 0.5):
            p = np.zeros((a.size, 3))
            p[:, axis], p[:, others[0]], p[:, others[1]] = sign, a, b
            n = np.zeros((a.size, 3))
            n[:, axis] = np.sign(sign)
            points.append(p)
            normals.append(n)
    return np.concatenate(points), np.concatenate(normals)


_BOX_POINTS, _BOX_NORMALS = _box_face_samples()


def _weighted_median(values: Array, weights: Array) -> float:
    order = np.argsort(values)
    cum = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cum, 0.5 * cum[-1])])


def surface_to_centre(rotation: ArrayLike, size_m: ArrayLike, ray: Array, method: str) -> float:
    """Camera-z distance (metres, >= 0) from the visible surface's median depth to the box centre.

    rotation (3, 3) R_obj2cam; size_m (3,) metric box size; ray (3,) unit direction from the
    camera to the centre; method: DEPTH_OFFSETS (see the module docstring)."""
    if method == "none":
        return 0.0
    size_m = np.asarray(size_m, np.float64)
    R = np.asarray(rotation, np.float64)
    if method == "half-extent":
        d = R.T @ ray
        return float(0.5 * np.sum(np.abs(d) * size_m) * ray[2])
    if method not in ("visible-box", "category"):
        raise ValueError(f"unknown depth offset {method!r}: expected one of {', '.join(DEPTH_OFFSETS)}")
    points = (_BOX_POINTS * size_m) @ R.T                   # face samples, camera frame, centred
    facing = -(_BOX_NORMALS @ R.T) @ ray                     # cos between the normal and -ray
    face_area = np.prod(size_m) / size_m[np.argmax(np.abs(_BOX_NORMALS), axis=1)]
    weights = np.where(facing > 0, facing * face_area, 0.0)
    if weights.sum() <= 0:
        return 0.0
    return max(0.0, -_weighted_median(points[:, 2], weights))


def depth_pose(translation: ArrayLike, rotation: ArrayLike, size_m: ArrayLike, surface_depth_m: float,
               settings: DepthSettings, factor: float = 1.0) -> tuple[Array, Array]:
    """One instance's translation (and size) from its surface depth.

    translation (3,) the RGB prediction (its direction is the ray to the centre, kept); rotation
    (3, 3); size_m (3,) predicted metric size; surface_depth_m: robust_surface_depth's
    factor: the offset's (DepthSettings.factor) -> (translation (3,), size_m (3,)). With
    settings.size "scaled" the size is scaled by z_new / z_pred, and so is the offset:
    z = z_surface / (1 - offset / z_pred)."""
    t = np.asarray(translation, np.float64)
    ray = t / np.linalg.norm(t)
    offset = factor * surface_to_centre(rotation, size_m, ray, settings.offset)
    z_pred = t[2]
    if settings.size == "scaled":
        z = surface_depth_m / max(1.0 - offset / z_pred, 0.1)
        return t * (z / z_pred), np.asarray(size_m, np.float64) * (z / z_pred)
    z = surface_depth_m + offset
    return t * (z / z_pred), np.asarray(size_m, np.float64)


def upsampled_mask(mask: Array, input_wh: Sequence[int],
                   pad_px: int) -> tuple[tuple[int, int, int, int], Array] | None:
    """A processed-size mask at the input size, cropped to its box: (h, w) bool -> (window
    (y1, x1, y2, x2) input pixels, (y2 - y1, x2 - x1) bool). Each input pixel takes the processed
    pixel whose area holds its centre (pixel centres aligned, as Intrinsics.at_size); the window
    is the mask's box grown by pad_px (clipped to the image). None for an empty mask."""
    h, w = mask.shape
    W, H = input_wh
    rows, cols = np.nonzero(mask.any(1))[0], np.nonzero(mask.any(0))[0]
    if rows.size == 0:
        return None
    sy, sx = H / h, W / w
    y1, y2 = max(0, int(rows[0] * sy) - pad_px), min(H, int(np.ceil((rows[-1] + 1) * sy)) + pad_px)
    x1, x2 = max(0, int(cols[0] * sx) - pad_px), min(W, int(np.ceil((cols[-1] + 1) * sx)) + pad_px)
    src_y = np.minimum(((np.arange(y1, y2) + 0.5) / sy).astype(np.int64), h - 1)
    src_x = np.minimum(((np.arange(x1, x2) + 0.5) / sx).astype(np.int64), w - 1)
    return (y1, x1, y2, x2), mask[src_y[:, None], src_x[None, :]]


def refine_with_depth(det: Mapping[str, Array], masks: Array, depth_m: Array,
                      settings: DepthSettings) -> dict[str, Array]:
    """Detections of one image with translations (and sizes) from its depth.

    det: numpy detections (fastposecnn.postprocess.decode.Detections.numpy, input pixels; RTs,
    translations, rotations, sizes_m, extents (M, ...)); masks (M, h, w) bool at the processed
    size; depth_m (H, W) float metres at the input size, 0 = hole; settings: DepthSettings
    -> a new dict with translations, RTs, sizes_m replaced and depth_pixels (M,) int: the inlier
    depth pixels each used (0: too few valid pixels, the RGB pose kept). No masks key."""
    out = {k: v for k, v in det.items() if k != "masks"}
    M = len(det["class_ids"])
    t_all, size_all = det["translations"].copy(), det["sizes_m"].copy()
    used = np.zeros(M, np.int64)
    H, W = depth_m.shape
    scale = W / masks.shape[2] if M else 1.0
    erode = max(1.0, settings.erode_px * scale)
    for i in range(M):
        window = upsampled_mask(masks[i], (W, H), int(np.ceil(erode)) + 1)
        if window is None:
            continue
        (y1, x1, y2, x2), mask = window
        depths = mask_depths(depth_m[y1:y2, x1:x2], mask, erode, settings.min_pixels)
        if depths.size < settings.min_pixels:
            continue
        surface, used[i] = robust_surface_depth(depths, settings.reject_sigmas, settings.min_window_m,
                                                settings.window_frac)
        t_all[i], size_all[i] = depth_pose(det["translations"][i], det["rotations"][i], det["sizes_m"][i],
                                           surface, settings, settings.factor(int(det["class_ids"][i])))
    RTs = det["RTs"].copy()
    done = used > 0
    RTs[done, :3, :3] = det["rotations"][done] * np.linalg.norm(size_all[done], axis=1)[:, None, None]
    RTs[done, :3, 3] = t_all[done]
    out.update(translations=t_all, sizes_m=size_all, RTs=RTs, depth_pixels=used)
    return out
