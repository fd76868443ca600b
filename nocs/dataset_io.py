"""Readers and writers of NOCS-layout view files (CAMERA, REAL275 and this project's renders).

A view is addressed by its prefix: `<root>/<split>/<scene>/<view:04d>` to which `_color.png`,
`_mask.png`, `_coord.png`, `_depth.png`, `_meta.txt` and `_label.pkl` are appended.
All readers raise nocs.errors.DataError('<file>: <problem>') on unreadable or malformed files.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import re
from dataclasses import dataclass
from collections.abc import Iterable, Iterator
from typing import Any

import cv2
import numpy as np

from nocs import categories
from nocs.cameras import CAMERA, REAL, Intrinsics, parse_intrinsics, preset_at_size
from nocs.errors import ConfigError, DataError
from nocs.image_header import check_image_bytes
from nocs.input_files import read_bytes, read_text
from nocs.png import encode_png
from nocs.type_aliases import StrPath, Array

BACKGROUND_MASK_VALUE = 255
MANIFEST_NAME = "manifest.json"        # a datagen render's description, at the dataset root
INTRINSICS_FILE_NAME = "intrinsics.txt"  # 'fx fy cx cy' or a 3 x 3 K, for folders without a manifest
DEPTH_HOLE_3CH = 32001                 # CAMERA's 3-channel composed depth marks holes with it
_REAL_SCENE_DIR = re.compile(r"^scene_\d+$")


def view_prefix(root: StrPath, scene_index: int, view_index: int) -> str:
    """CAMERA-style prefix `<root>/<scene:05d>/<view:04d>`."""
    return os.path.join(os.fspath(root), f"{scene_index:05d}", f"{view_index:04d}")


def walk_folders(root: StrPath) -> Iterator[tuple[str, list[str], list[str]]]:
    """os.walk(root, followlinks=True) that enters no folder twice: a symlink to a folder already
    walked (a loop, or two links to one folder) is skipped, so every file is seen once. Yields
    (folder, sorted subfolder names, sorted file names); hidden `.tmp-*` folders (unfinished
    atomic outputs) are not entered."""
    seen = set()
    for folder, dirs, files in os.walk(os.fspath(root), followlinks=True):
        try:
            st = os.stat(folder)
        except OSError:
            dirs[:] = []
            continue
        if (st.st_dev, st.st_ino) in seen:
            dirs[:] = []
            continue
        seen.add((st.st_dev, st.st_ino))
        dirs[:] = sorted(d for d in dirs if not d.startswith(".tmp-"))
        yield folder, dirs, sorted(files)


def find_views(root: StrPath) -> list[str]:
    """Sorted prefixes of every view (a `*_color.png`) under `root`, any depth, either layout;
    symlinked folders are followed but no folder is walked twice (walk_folders)."""
    root = os.fspath(root)
    try:
        is_dir = os.path.isdir(os.path.realpath(root)) and bool(os.stat(root))
    except OSError as err:         # e.g. permission denied on the way
        raise DataError(root, err.strerror or str(err)) from None
    if not is_dir:
        raise DataError(root, "not a directory")
    return sorted(os.path.join(folder, name[: -len("_color.png")])
                  for folder, _, files in walk_folders(root) for name in files
                  if name.endswith("_color.png"))


def read_manifest_intrinsics(root: StrPath) -> Intrinsics | None:
    """Intrinsics recorded in `<root>/manifest.json` (this project's renders), else None."""
    path = os.path.join(os.fspath(root), MANIFEST_NAME)
    if not os.path.isfile(path):
        return None
    try:
        with open(path) as f:
            k = json.load(f)["intrinsics"]
        return Intrinsics(float(k["fx"]), float(k["fy"]), float(k["cx"]), float(k["cy"]),
                          int(k["width"]), int(k["height"]))
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise DataError(path, f"unreadable manifest intrinsics ({type(err).__name__}: {err})") from None


def render_table(folder: StrPath) -> categories.CategoryTable:
    """The category table of one render folder: its manifest's `categories` (this project's
    renders), else the NOCS six (CAMERA, REAL275 and folders without a manifest)."""
    path = os.path.join(os.fspath(folder), MANIFEST_NAME)
    if not os.path.isfile(path):
        return categories.NOCS
    try:
        with open(path) as f:
            entries = json.load(f).get("categories")
    except (OSError, ValueError, AttributeError) as err:
        raise DataError(path, f"unreadable manifest ({type(err).__name__}: {err})") from None
    try:
        return categories.carried_table(entries, path)
    except ConfigError as err:
        raise DataError(path, f"bad category table ({err})") from None


def dataset_table(root: StrPath, prefixes: Iterable[str] | None = None) -> categories.CategoryTable:
    """The one category table of the views under `root` (`prefixes`: those views, default
    find_views(root)): each view's is its own render's (render_table of the nearest folder at or
    above it, up to `root`, that holds a manifest.json), so a pool of linked renders keeps their
    tables; views of different tables in one folder are refused (DataError naming two of them).
    No views: `root`'s own."""
    root = os.fspath(root)
    by_dir: dict[str, str] = {}
    tables: dict[str, categories.CategoryTable] = {}
    first: tuple[str, str] | None = None          # (view, render folder) of the first table
    for prefix in find_views(root) if prefixes is None else prefixes:
        view_dir = os.path.dirname(prefix)
        if view_dir not in by_dir:
            by_dir[view_dir] = describing_folder(prefix, root, (MANIFEST_NAME,))
        folder = by_dir[view_dir]
        if folder not in tables:
            tables[folder] = render_table(folder)
        if first is None:
            first = prefix, folder
        elif tables[folder] != tables[first[1]]:
            raise DataError(root, "views of different category tables in one dataset: "
                                  f"{_table_phrase(first[0], first[1], tables[first[1]])} and "
                                  f"{_table_phrase(prefix, folder, tables[folder])}; use them apart")
    return tables[first[1]] if first is not None else render_table(root)


def _table_phrase(prefix: str, folder: str, table: categories.CategoryTable) -> str:
    """'<view> (<names>, <its manifest> | no manifest)' for dataset_table's refusal."""
    manifest = os.path.join(folder, MANIFEST_NAME)
    source = manifest if os.path.isfile(manifest) else "no manifest: the NOCS six"
    return f"{prefix} ({', '.join(table.names)}; {source})"


def read_intrinsics_file(path: StrPath, width: int = 640, height: int = 480) -> Intrinsics:
    """Intrinsics of a small text file: 'fx fy cx cy' (4 numbers) or a row-major 3 x 3 K (9)."""
    try:
        values = np.loadtxt(path, dtype=np.float64, ndmin=1).ravel()
    except (OSError, ValueError) as err:
        raise DataError(path, f"unreadable intrinsics file ({err})") from None
    if values.size == 9:
        values = values[[0, 4, 2, 5]]
    if values.size != 4 or not np.all(np.isfinite(values)) or values[0] <= 0 or values[1] <= 0:
        raise DataError(path, "expected 'fx fy cx cy' or a 3 x 3 camera matrix with fx, fy > 0")
    fx, fy, cx, cy = (float(v) for v in values)
    return Intrinsics(fx, fy, cx, cy, int(width), int(height))


def looks_like_real_layout(root: StrPath) -> bool:
    """True when `root`, a folder in it or one two levels down is a REAL-style `scene_<n>`
    (`Real/`, `Real/test/`, `Real/test/scene_1/`). A level with more than 64 folders (CAMERA's
    thousands of scenes) is not looked into."""
    root = os.fspath(root)
    if _REAL_SCENE_DIR.match(os.path.basename(os.path.normpath(root))):
        return True
    frontier = [root]
    for _ in range(2):
        if len(frontier) > 64:
            return False
        below = []
        for folder in frontier:
            try:
                entries = [e for e in os.scandir(folder) if e.is_dir()]
            except OSError:
                continue
            if any(_REAL_SCENE_DIR.match(e.name) for e in entries):
                return True
            below += [e.path for e in entries if not e.name.startswith(".")]
        frontier = below
    return False


def dataset_intrinsics(root: StrPath, text: str | None = None, size: tuple[int, int] | None = None,
                       with_source: bool = False) -> Any:
    """The Intrinsics of the views under `root`, from the first that applies:

    1. `text` ('camera' | 'real' | 'fx,fy,cx,cy'), e.g. a command line's --intrinsics;
    2. `<root>/manifest.json` (a datagen render records its own);
    3. `<root>/intrinsics.txt` ('fx fy cx cy' or a 3 x 3 K);
    4. the layout: REAL's (`scene_<n>` folders) -> REAL intrinsics, anything else -> CAMERA's.
    size: (W, H) of the images: named intrinsics (1, 4) are fitted to it (preset_at_size), 3
    takes it as its size (default 640 x 480). with_source: also return a phrase saying which rule applied.
    """
    width, height = size if size is not None else (640, 480)
    if text is not None:
        try:
            found, source = parse_intrinsics(str(text), width, height), f"--intrinsics {text}"
        except ValueError as err:
            raise DataError(os.fspath(root), str(err)) from None
    elif (recorded := read_manifest_intrinsics(root)) is not None:
        found, source = recorded, MANIFEST_NAME
    elif os.path.isfile(path := os.path.join(os.fspath(root), INTRINSICS_FILE_NAME)):
        found, source = read_intrinsics_file(path, width, height), INTRINSICS_FILE_NAME
    else:
        named = "real" if looks_like_real_layout(root) else "camera"
        base = REAL if named == "real" else CAMERA
        found = preset_at_size(base, width, height)
        source = f"{named} (REAL's scene_<n> layout)" if named == "real" else "camera (no manifest)"
    return (found, source) if with_source else found


def describing_folder(prefix: StrPath, root: StrPath,
                      names: tuple[str, ...] = (MANIFEST_NAME, INTRINSICS_FILE_NAME)) -> str:
    """The folder whose manifest.json or intrinsics.txt (`names`) describes the view `prefix`
    under `root`: the nearest one at or above the view's folder, up to `root` (a pool of several
    renders linked under one folder keeps each render's camera and table); `root` where none has
    one."""
    root = os.path.normpath(os.fspath(root))
    folder = os.path.dirname(os.path.normpath(os.fspath(prefix)))
    while folder != root and folder.startswith(root + os.sep):
        if any(os.path.isfile(os.path.join(folder, n)) for n in names):
            return folder
        folder = os.path.dirname(folder)
    return root


def camera_folder(prefix: StrPath, root: StrPath) -> str:
    """The folder whose camera (dataset_intrinsics) the view `prefix` under `root` is read with:
    the nearest one at or above the view's folder whose manifest.json or intrinsics.txt states
    one; where none does, the layout rule per view: the view's nearest `scene_<n>` folder (REAL's
    camera), else `root` (CAMERA's), or, where `root` also holds REAL scenes (a pool of CAMERA and
    REAL views), the view's top folder under `root` (CAMERA's)."""
    root = os.path.normpath(os.fspath(root))
    stated = describing_folder(prefix, root)
    if stated != root or any(os.path.isfile(os.path.join(root, n))
                             for n in (MANIFEST_NAME, INTRINSICS_FILE_NAME)):
        return stated
    folder, path = os.path.dirname(os.path.normpath(os.fspath(prefix))), []
    while folder != root and folder.startswith(root + os.sep):
        if _REAL_SCENE_DIR.match(os.path.basename(folder)):
            return folder
        path.append(folder)
        folder = os.path.dirname(folder)
    return path[-1] if path and _holds_real_scenes(root) else root


@functools.lru_cache(maxsize=64)
def _holds_real_scenes(root: str) -> bool:
    """looks_like_real_layout(root), once per folder and process (camera_folder asks per view)."""
    return looks_like_real_layout(root)


RGBD_COLOR_EXTENSIONS = (".png", ".jpg", ".jpeg")


def paired_depth_path(color_path: StrPath) -> str | None:
    """The depth file that the RGB-D naming pairs with a colour file, or None for a name it
    does not pair: `<stem>_color.png` -> `<stem>_depth.png` beside it (NOCS / REAL275);
    `<capture>/color/<stem>.{png,jpg,jpeg}` -> `<capture>/depth/<stem>.png`. The file may be absent."""
    folder, name = os.path.split(os.fspath(color_path))
    if name.endswith("_color.png"):
        return os.path.join(folder, name[: -len("_color.png")] + "_depth.png")
    stem, ext = os.path.splitext(name)
    if os.path.basename(folder) == "color" and ext.lower() in RGBD_COLOR_EXTENSIONS:
        return os.path.join(os.path.dirname(folder), "depth", stem + ".png")
    return None


@contextlib.contextmanager
def _decoding(path: StrPath) -> Iterator[None]:
    """Decoder failures (OpenCV's errors, running out of memory) -> DataError naming the file."""
    try:
        yield
    except MemoryError:
        raise DataError(path, "unreadable image (not enough memory to decode it)") from None
    except cv2.error as err:
        raise DataError(path, f"unreadable image ({getattr(err, 'err', None) or err})") from None


def read_image(path: StrPath, flags: int = cv2.IMREAD_UNCHANGED) -> Array:
    """The one image reader: decode a regular file (nocs.input_files) with OpenCV `flags`, once
    its header is checked (nocs.image_header: a PNG, JPEG, BMP or WebP file, complete, each side
    at most nocs.limits.MAX_IMAGE_SIDE_PX); DataError naming the file when it is missing, not a
    regular file, refused by that check or not a readable image."""
    with _decoding(path):
        data = read_bytes(path)
        check_image_bytes(path, data)
        img = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if img is None:
        raise DataError(path, "unreadable image")
    return img


def image_size(path: StrPath, strict: bool = False) -> tuple[int, int] | None:
    """(W, H) of an image file (the one way the project reads an image's size); when it cannot
    be read: None, or with strict the DataError of read_image."""
    try:
        img = read_image(path)
    except DataError:
        if strict:
            raise
        return None
    return img.shape[1], img.shape[0]


def _check_size(img: Array, path: StrPath, size: tuple[int, int] | None) -> Array:
    if size is not None and (img.shape[1], img.shape[0]) != tuple(size):
        raise DataError(path, f"image is {img.shape[1]}x{img.shape[0]}, expected {size[0]}x{size[1]}")
    return img


def read_color(path: StrPath, size: tuple[int, int] | None = None) -> Array:
    """-> (H, W, 3) uint8 RGB. `size` (W, H) checks the image size."""
    img = read_image(path, cv2.IMREAD_COLOR)
    with _decoding(path):
        rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)               # ~7x faster than [..., ::-1]
    return _check_size(rgb, path, size)


def read_mask(path: StrPath, size: tuple[int, int] | None = None) -> Array:
    """-> (H, W) uint8 instance ids, 255 = background (channel 2 of a BGR read if 3 channels)."""
    img = read_image(path, cv2.IMREAD_UNCHANGED)
    if img.ndim == 3:
        img = img[:, :, 2]
    if img.dtype != np.uint8:
        raise DataError(path, f"mask must be 8-bit, got {img.dtype}")
    return _check_size(img, path, size)


def read_coord(path: StrPath, size: tuple[int, int] | None = None) -> Array:
    """-> (H, W, 3) float32 NOCS coordinates in [0, 1] (z flipped back); background 0."""
    img = read_image(path, cv2.IMREAD_COLOR)
    coord = img[:, :, ::-1].astype(np.float32) / 255.0
    coord[:, :, 2] = 1.0 - coord[:, :, 2]
    coord[~np.any(img > 0, axis=-1)] = 0.0
    return _check_size(coord, path, size)


def read_depth(path: StrPath, size: tuple[int, int] | None = None) -> Array:
    """-> (H, W) uint16 depth in millimetres, 0 = no depth (a hole).

    uint16 PNG, or CAMERA's 3-channel form with depth = G * 256 + R of the BGR read, where the
    value 32001 marks a hole and is read as 0 (as SPD's loader does).
    """
    img = read_image(path, cv2.IMREAD_UNCHANGED)
    if img.ndim == 3:
        if img.dtype != np.uint8 or img.shape[2] < 3:
            raise DataError(path, f"3-channel depth must be 8-bit BGR, got {img.dtype} x {img.shape[2]}")
        depth = img[:, :, 1].astype(np.uint16) * 256 + img[:, :, 2].astype(np.uint16)
        depth[depth == DEPTH_HOLE_3CH] = 0
    elif img.dtype == np.uint16:
        depth = img
    else:
        raise DataError(path, f"depth must be uint16 or 3-channel 8-bit, got {img.dtype}")
    return _check_size(depth, path, size)


def read_depth_m(path: StrPath, size: tuple[int, int] | None = None, unit_mm: float = 1.0) -> Array:
    """-> (H, W) float32 depth in metres, 0 = hole: read_depth of a file whose values are in
    units of `unit_mm` millimetres (1: millimetres; 0.2: fifths of a millimetre)."""
    depth = read_depth(path, size).astype(np.float32)
    depth *= np.float32(unit_mm / 1000.0)
    return depth


@dataclass(frozen=True)
class MetaLine:
    """One `_meta.txt` line: instance id (= mask value), class id (0 = distractor), model name."""

    inst_id: int
    class_id: int
    model: str


def read_meta(path: StrPath) -> list[MetaLine]:
    """-> list[MetaLine]; CAMERA lines have 4 tokens (synset, model id), REAL lines 3."""
    lines = []
    for n, line in enumerate(read_text(path).splitlines(), 1):
        tokens = line.split()
        if not tokens:
            continue
        if len(tokens) not in (3, 4):
            raise DataError(path, f"line {n}: expected 3 or 4 tokens, got {len(tokens)}")
        try:
            inst_id, class_id = int(tokens[0]), int(tokens[1])
        except ValueError:
            raise DataError(path, f"line {n}: instance and class ids must be integers") from None
        model = tokens[2] if len(tokens) == 3 else f"{tokens[2]}/{tokens[3]}"
        lines.append(MetaLine(inst_id, class_id, model))
    return lines


def encode_color(rgb: Array, level: int = 1) -> bytes:
    """(H, W, 3) uint8 RGB -> PNG bytes (nocs.png; level: ISA-L deflate level 0-3)."""
    return encode_png(rgb, level)


def encode_mask(mask: Array, level: int = 1) -> bytes:
    """(H, W) uint8 instance ids (255 = background) -> single-channel PNG bytes."""
    return encode_png(mask.astype(np.uint8, copy=False), level)


def encode_coord(coord: Array, level: int = 1, foreground: Array | None = None) -> bytes:
    """(H, W, 3) float NOCS in [0, 1] (0 = background) -> PNG bytes holding x, y, 1 - z.

    Background pixels (all zero) are written as 0 in every channel, as CAMERA does.
    foreground: optional (H, W) bool, the only pixels that may hold coordinates (the caller's
    knowledge, to skip scanning the whole float image); the bytes are the same either way.
    """
    if foreground is None:
        foreground = (coord[:, :, 0] > 0) | (coord[:, :, 1] > 0) | (coord[:, :, 2] > 0)
    rows, cols = np.nonzero(foreground)
    values = coord[rows, cols]
    keep = np.any(values > 0, axis=1)
    rows, cols, values = rows[keep], cols[keep], values[keep]
    rgb = np.zeros(coord.shape, np.uint8)
    quantised = np.clip(values * 255.0 + 0.5, 0, 255).astype(np.uint8)  # round half up
    quantised[:, 2] = 255 - quantised[:, 2]
    rgb[rows, cols] = quantised
    return encode_png(rgb, level)


def encode_depth(depth_mm: Array, level: int = 1) -> bytes:
    """(H, W) uint16 millimetres -> uint16 PNG bytes."""
    return encode_png(depth_mm.astype(np.uint16, copy=False), level)


def format_meta(lines: Iterable[Any]) -> str:
    """list[MetaLine] (model 'synset/id' or a name) -> `_meta.txt` text."""
    out = []
    for m in lines:
        model = m.model.replace("/", " ") if "/" in m.model else m.model
        out.append(f"{m.inst_id} {m.class_id} {model}")
    return "\n".join(out) + "\n"
