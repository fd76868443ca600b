"""RGB-D background frames (real captures) for the mixed-reality mode: finding, reading, analysing.

Layouts (found anywhere under the folder, sorted by path):
- NOCS / REAL275: `<capture>/<name>_color.png` beside `<capture>/<name>_depth.png`;
- plain folders: `<capture>/color/<stem>.{png,jpg}` with `<capture>/depth/<stem>.png`.
A capture is the folder holding the frames (REAL275's `scene_<n>`): the views of one scene are
drawn from one capture. Depth is a uint16 PNG (or CAMERA's 3-channel form) in units of
`depth_unit_mm` millimetres, 0 = hole. The intrinsics of the folder come from
nocs.dataset_io.dataset_intrinsics (explicit text, the manifest, `intrinsics.txt`, the layout rule)
at the frames' size; frames are resized to the render size with them (nocs.resize; depth:
nearest with pixel centres aligned as nocs.cameras.Intrinsics.at_size has them,
cv2.INTER_NEAREST_EXACT).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from datagen.rgbd.photo_lighting import PhotoLighting, estimate_photo_lighting
from datagen.rgbd.plane_fit import frame_support_plane, plane_frame_cam2world, plane_surface
from nocs.cameras import Intrinsics
from nocs.dataset_io import (dataset_intrinsics, image_size, paired_depth_path, read_color, read_depth_m,
                             walk_folders)
from nocs.errors import DataError
from nocs.load_cache import LoadCache
from nocs.plane import Plane
from nocs.pose import backproject_pixels
from nocs.resize import resize_image, resize_nearest
from nocs.type_aliases import Array, StrPath

LIGHTING_STEP_PX = 3  # the plane frame's origin and the lighting estimate use every 3rd pixel


@dataclass(frozen=True)
class FrameEntry:
    color_path: str
    depth_path: str
    capture: str      # the capture's folder, relative to the root ('.' for the root itself)


@dataclass(frozen=True)
class FrameAnalysis:
    """One frame at the render size, ready to composite onto (arrays are read-only by contract)."""

    entry: FrameEntry
    rgb: np.ndarray          # (H, W, 3) uint8
    depth_m: np.ndarray      # (H, W) float32, 0 = hole
    plane: Plane             # nocs.plane.Plane (camera frame)
    region: np.ndarray       # (H, W) bool: the plane's visible pixels (valid depth on the plane)
    region_pixels: np.ndarray  # (N,) flat indices of the region's pixels
    surface: np.ndarray      # (H, W) bool: where the plane shows, sensor holes included (shadows)
    cam2world: np.ndarray    # (4, 4) camera pose in the plane frame (world +y = plane normal)
    lighting: PhotoLighting  # datagen.rgbd.photo_lighting.PhotoLighting


def find_rgbd_frames(root: StrPath) -> list[FrameEntry]:
    """Sorted FrameEntry list of the colour + depth pairs under `root` (both layouts; the pairing
    rule is nocs.dataset_io.paired_depth_path)."""
    root = os.fspath(root)
    entries = []
    for folder, dirs, files in walk_folders(root):  # no folder twice (symlink loops)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in files:
            depth = paired_depth_path(os.path.join(folder, name))
            if depth is None or not os.path.isfile(depth):
                continue
            capture = folder if name.endswith("_color.png") else os.path.dirname(folder)
            entries.append(FrameEntry(os.path.join(folder, name), depth, os.path.relpath(capture, root)))
    return sorted(entries, key=lambda e: e.color_path)


def is_rgbd_folder(root: StrPath) -> bool:
    """True when `root` holds at least one colour + depth pair."""
    return os.path.isdir(root) and bool(find_rgbd_frames(root))


@dataclass(frozen=True)
class FrameFolder:
    """The RGB-D frames of a folder, found once (plain data: a run resolves it in its main process
    and hands it to its workers): the pairs, their size and the intrinsics at the render size."""

    root: str
    entries: tuple[FrameEntry, ...]   # FrameEntry per frame, sorted by path
    native_size: tuple[int, int]      # (width, height) px of the frames (all of them: checked when read)
    width: int                        # the render size, px
    height: int
    intrinsics: Intrinsics            # at the render size


def find_frame_folder(root: StrPath, width: int, height: int, intrinsics: str | None = None) -> FrameFolder:
    """The FrameFolder of `root` at the render size width x height; `intrinsics`: 'camera' |
    'real' | 'fx,fy,cx,cy' at the frames' size, or None (nocs.dataset_io.dataset_intrinsics:
    the manifest, intrinsics.txt, the layout rule). DataError for a missing folder or none."""
    root = os.fspath(root)
    if not os.path.isdir(root):
        raise DataError(root, "background folder not found")
    entries = tuple(find_rgbd_frames(root))
    if not entries:
        raise DataError(root, "no RGB-D frames (<name>_color.png + <name>_depth.png, or "
                              "color/ + depth/ folders)")
    native_size = cast("tuple[int, int]", image_size(entries[0].color_path, strict=True))  # strict: never None
    native = dataset_intrinsics(root, intrinsics, native_size)
    return FrameFolder(root, entries, native_size, int(width), int(height),
                       native.at_size(*native_size).at_size(int(width), int(height)))


class RGBDFrameSource:
    """The frames of a FrameFolder at its render size, analysed on first use and kept (LRU).

    A frame is unusable when it has no support plane (datagen.rgbd.plane_fit); such a frame is
    reported once (a nocs.errors.SkippedInput warning naming it: one line in a command) and never
    drawn again. cfg_rgbd: the config's rgbd section (depth unit, plane fit).
    """

    def __init__(self, folder: FrameFolder, cfg_rgbd: Mapping[str, Any], cache_size: int = 24) -> None:
        self.root, self.entries, self.native_size = folder.root, folder.entries, folder.native_size
        self.width, self.height, self.intrinsics = folder.width, folder.height, folder.intrinsics
        self.cfg = cfg_rgbd
        captures = sorted({e.capture for e in self.entries})
        self.captures = [[i for i, e in enumerate(self.entries) if e.capture == c] for c in captures]
        self._cache = LoadCache(cache_size)   # index -> FrameAnalysis; .skipped: index -> problem

    def read(self, index: int) -> tuple[Array, Array]:
        """(rgb (H, W, 3) uint8, depth_m (H, W) float32) of frame `index` at the render size."""
        entry = self.entries[index]
        rgb = read_color(entry.color_path)
        if (rgb.shape[1], rgb.shape[0]) != self.native_size:
            raise DataError(entry.color_path, f"frame is {rgb.shape[1]}x{rgb.shape[0]}, the folder's "
                                              f"first is {self.native_size[0]}x{self.native_size[1]}")
        depth = read_depth_m(entry.depth_path, self.native_size, self.cfg["depth_unit_mm"])
        size = (self.width, self.height)
        # centred: INTER_NEAREST would take source pixel floor(u / s), half an output pixel up-left
        return resize_image(rgb, size), resize_nearest(depth, size, centred=True)

    def analyse(self, index: int) -> FrameAnalysis | None:
        """FrameAnalysis of frame `index`, or None when it has no usable plane (reported once)."""
        if index in self._cache.skipped:
            return None
        if index in self._cache:
            return self._cache.get(index)
        rgb, depth = self.read(index)
        K = self.intrinsics.K
        fit = frame_support_plane(depth, K, self.cfg)
        if fit[0] is None:
            self._cache.skip(index, fit[1], f"skipping RGB-D frame {self.entries[index].color_path}: "
                                            f"{fit[1]}")
            return None
        plane, region = fit
        sparse = np.zeros_like(region)
        sparse[::LIGHTING_STEP_PX, ::LIGHTING_STEP_PX] = region[::LIGHTING_STEP_PX, ::LIGHTING_STEP_PX]
        v, u = np.nonzero(sparse)
        points = backproject_pixels(K, u.astype(np.float64), v.astype(np.float64),
                                    depth[v, u].astype(np.float64))
        cam2world = plane_frame_cam2world(plane, points)
        points_world = points @ cam2world[:3, :3].T + cam2world[:3, 3]
        surface = plane_surface(region, plane, depth, K, self.cfg["plane_inlier_m"])
        analysis = FrameAnalysis(self.entries[index], rgb, depth, plane, region,
                                 np.flatnonzero(region), surface, cam2world,
                                 estimate_photo_lighting(rgb, sparse, points_world))
        return self._cache.put(index, analysis)

    def pick_views(self, rng: np.random.Generator, n_views: int) -> list[FrameAnalysis]:
        """FrameAnalysis list for the `n_views` views of one scene: distinct frames of one capture
        (repeated only when the capture has fewer usable frames), drawn with `rng`."""
        untried = list(range(len(self.captures)))
        while untried:
            capture = self.captures[untried.pop(int(rng.integers(len(untried))))]
            usable = []
            for k in rng.permutation(len(capture)):
                analysis = self.analyse(capture[int(k)])
                if analysis is not None:
                    usable.append(analysis)
                    if len(usable) == n_views:
                        break
            if usable:
                return [usable[i % len(usable)] for i in range(n_views)]
        raise DataError(self.root, f"no RGB-D frame with a usable support plane "
                                   f"({len(self.entries)} frames tried)")
