"""Inference over images or a NOCS-layout dataset, in three stages: batch (read, resize,
normalise), decode (raw outputs -> detections in input-image pixels), write (result pickles,
detections.json, overlays), published as one output folder (nocs.output_folder.publish_folder). The
stages overlap: the next batch is read and the previous results are written on two threads
while the network runs (image decoding, resizing, drawing and PNG deflate release the GIL).

The source of raw outputs is a callable `source(batch) -> outputs dict` (the model's format);
`network_source` wraps a FastPoseCNN, and another source (e.g. the oracle built from labels)
can replace it. A batch is a dict: images (B, 3, H, W) normalised float tensor on the device,
K (B, 3, 3) float64 numpy intrinsics at the processed size, sizes_wh [(W, H)] processed sizes,
prefixes [view prefix or None], paths [image path].
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import sys
import time
import zlib
from collections.abc import Callable, Generator, Iterable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import torch
from tqdm import tqdm

from nocs import categories
from nocs.cameras import (NAMED as NAMED_INTRINSICS, Intrinsics, check_principal_point, intrinsics_size,
                          parse_intrinsics, same_camera)
from nocs.output_folder import publish_folder
from nocs.dataset_io import camera_folder, dataset_intrinsics, encode_color, read_color
from nocs.errors import DataError
from nocs.label_io import load_view_label
from nocs.resize import resize_image
from nocs.results_io import gt_fields_from_label, no_gt_fields, result_record, save_result
from fastposecnn.config import AFTER_DECODE
from fastposecnn.data.view_cameras import STATED_BY_FILE
from fastposecnn.inference.depth_input import MODALITY_RGB, MODALITY_RGBD, DepthInput
from fastposecnn.inference.inputs import InputItem
from fastposecnn.inference.overlay import draw_detections
from fastposecnn.postprocess.decode import decode, image_generator
from fastposecnn.postprocess.nocs_pose import poses_from_nocs
from fastposecnn.postprocess.screen_yaw import apply_screen_yaw
from fastposecnn.postprocess.support_plane import (SUPPORT_STATES, SupportPlaneSettings, apply_support_plane,
                                                   support_record)
from fastposecnn.preprocess import network_input
from nocs.type_aliases import Array, StrPath


COMMAND = "fpc-infer"


@dataclass(frozen=True)
class Geometry:
    """Sizes and intrinsics of one input image: the input's and those the network sees; `source`
    says where the input intrinsics came from (GeometryRule)."""

    input_intrinsics: Intrinsics
    processed_intrinsics: Intrinsics
    source: str = ""

    @property
    def input_wh(self) -> tuple[int, int]:
        return self.input_intrinsics.width, self.input_intrinsics.height

    @property
    def processed_wh(self) -> tuple[int, int]:
        return self.processed_intrinsics.width, self.processed_intrinsics.height

    def processed_at(self, size_wh: Sequence[int] | None) -> Geometry:
        """The same input, processed at size_wh = (W, H) (intrinsics rescaled)."""
        intr = self.input_intrinsics
        return Geometry(intr, intr if size_wh is None else intr.at_size(*size_wh), self.source)


def fitted_size(trained_wh: Sequence[int], input_wh: Sequence[int], multiple: int = 2) -> tuple[int, int]:
    """The size an input of input_wh is processed at by a network trained at trained_wh: that
    size when the aspect ratios agree, else the input scaled to the same pixel count (its aspect
    ratio kept, sides rounded to `multiple`)."""
    (tw, th), (w, h) = trained_wh, input_wh
    if tw * h == th * w:
        return int(tw), int(th)
    scale = (tw * th / (w * h)) ** 0.5
    return (max(multiple, int(round(w * scale / multiple)) * multiple),
            max(multiple, int(round(h * scale / multiple)) * multiple))


class GeometryRule:
    """The geometry of each input image, from its size (and, with a --dataset, its folder).

    Intrinsics, and where they came from (Geometry.source):
    - a --dataset without --intrinsics: the camera the view's render folder states (its nearest
      manifest.json or intrinsics.txt: nocs.dataset_io.camera_folder), else the layout rule per view;
    - a preset (`camera`, `real`; CAMERA's without --intrinsics or --dataset): fitted to each
      image's size (nocs.cameras.preset_at_size: square pixels at another aspect ratio);
    - `fx,fy,cx,cy@WxH`: those of WxH images, rescaled exactly to images of that aspect ratio
      (another aspect ratio is refused);
    - bare `fx,fy,cx,cy`: those of the first image's size; an image of another size is refused.
    Every image's principal point must lie inside it (nocs.cameras.check_principal_point). An
    --intrinsics that overrides a camera a --dataset folder states is announced once per folder
    as a `warning:` line. processed_size(input_wh) -> the (W, H) the network sees (None: the
    input's size); check(w, h), when given, is called with each new processed size.
    """

    def __init__(self, intrinsics_text: str | None = None, dataset: StrPath | None = None,
                 processed_size: Callable[[tuple[int, int]], Sequence[int] | None] | None = None,
                 check: Callable[[int, int], object] | None = None) -> None:
        self.intrinsics_text = intrinsics_text
        self.dataset = dataset
        self.processed_size = processed_size or (lambda wh: wh)
        self.check = check
        self.first: tuple[str, int, int] | None = None  # (path, w, h) of the first image (bare numbers)
        self.cache: dict[tuple[str | None, int, int], Geometry] = {}

    @property
    def numbers(self) -> bool:
        """Whether --intrinsics gives numbers (not a preset, not the dataset's own)."""
        text = self.intrinsics_text
        return text is not None and text.strip().lower() not in NAMED_INTRINSICS

    def describe(self) -> str:
        """One sentence: what intrinsics apply to the run's images."""
        text = self.intrinsics_text
        if self.numbers and intrinsics_size(cast(str, text)) is not None:
            return f"--intrinsics {text}, rescaled to images of other sizes of that aspect ratio"
        if self.numbers:
            return f"--intrinsics {text} for the images' one size"
        if text is None and self.dataset is not None:
            return "each view's render folder's intrinsics (manifest.json, intrinsics.txt, layout)"
        return f"{(text or 'camera').strip().lower()} intrinsics fitted to each image's size (square pixels)"

    def folder_camera(self, folder: str, w: int, h: int) -> tuple[Intrinsics, str]:
        """(Intrinsics, source) a --dataset folder states or its layout gives, for w x h views."""
        intr, rule = dataset_intrinsics(folder, None, (w, h), with_source=True)
        return intr, (os.path.join(folder, rule) if rule in STATED_BY_FILE else f"{rule} for {folder}")

    def intrinsics(self, path: str, w: int, h: int, folder: str | None = None) -> tuple[Intrinsics, str]:
        """(Intrinsics of the w x h image at `path`, their source); DataError when they cannot be."""
        text = self.intrinsics_text
        try:
            if text is None and folder is not None:
                return self.folder_camera(folder, w, h)
            if self.numbers and intrinsics_size(cast(str, text)) is None:
                if self.first is None:
                    self.first = (path, w, h)
                first, fw, fh = self.first
                if (w, h) != (fw, fh):
                    raise DataError(path, f"image is {w}x{h}, the first image, {first}, is {fw}x{fh}: "
                                          f"--intrinsics {text} state no image size; give fx,fy,cx,cy@WxH "
                                          "(rescaled to other sizes of its aspect ratio) or run each size "
                                          "separately")
            intr = parse_intrinsics(text or "camera", w, h)
            source = f"--intrinsics {text}" if text is not None else "camera (default)"
            if folder is not None:
                stated, by = self.folder_camera(folder, w, h)
                if by.endswith(STATED_BY_FILE) and not same_camera(stated, intr):
                    tqdm.write(f"warning: {source} overrides the camera that {by} states ({stated.text()} "
                               f"at {w}x{h}): its views are read with {intr.text()}", file=sys.stderr)
            return intr, source
        except ValueError as err:
            raise DataError(path, str(err)) from None

    def __call__(self, path: str, w: int, h: int) -> Geometry:
        """Geometry of the image at `path`, w x h pixels (one per size and --dataset folder, cached)."""
        folder = camera_folder(path, self.dataset) if self.dataset is not None else None
        if (folder, w, h) not in self.cache:
            intr, source = self.intrinsics(path, w, h, folder)
            try:
                check_principal_point(intr, "--intrinsics" if self.intrinsics_text is not None else source)
            except ValueError as err:
                raise DataError(path, str(err)) from None
            geometry = Geometry(intr, intr, source).processed_at(self.processed_size((w, h)))
            if self.check is not None:
                self.check(*geometry.processed_wh)
            self.cache[(folder, w, h)] = geometry
        return self.cache[(folder, w, h)]


def run_geometry(intrinsics_text: str | None = None, dataset: StrPath | None = None,
                 size_wh: Sequence[int] | None = None, check: Callable[[int, int], object] | None = None,
                 fit: bool = True) -> GeometryRule:
    """The GeometryRule of a run processed at size_wh (None: each input's own size; else
    fitted_size of it, or exactly size_wh when not `fit`)."""
    if size_wh is None:
        processed = None
    elif fit:
        processed = lambda wh: fitted_size(size_wh, wh)       # noqa: E731
    else:
        processed = lambda wh: tuple(size_wh)                 # noqa: E731
    return GeometryRule(intrinsics_text, dataset, processed, check)


def intrinsics_summary(run: dict[str, Any]) -> str:
    """One line of a run's record (detections.json "run"): the input intrinsics its images were
    processed with, where they came from, and how many images each."""
    counts: dict[tuple[Intrinsics, str], int] = {}
    for entry in run["sizes"]:
        k = entry["intrinsics"]
        key = (Intrinsics(k["fx"], k["fy"], k["cx"], k["cy"], k["width"], k["height"]), entry["intrinsics_source"])
        counts[key] = counts.get(key, 0) + entry["images"]
    return "fpc-infer: intrinsics " + "; ".join(
        f"{k.text()} at {k.width}x{k.height} ({source}) for {n} image(s)" for (k, source), n in counts.items())


def network_source(model: torch.nn.Module, device: torch.device | str, amp: torch.dtype | None = None,
                   full_resolution: bool = False) -> Callable[[dict[str, Any]], dict[str, torch.Tensor]]:
    """Source calling `model` under inference_mode, with autocast to `amp` (torch.float16 /
    torch.bfloat16 / None) on the model's device type (bf16 on a CPU with AMX or AVX512-BF16 runs
    the network ~3x faster). Returns the stride form unless full_resolution."""
    dev = torch.device(device)

    def source(batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        ctx = (torch.autocast(dev.type, dtype=amp) if amp is not None
               else contextlib.nullcontext())
        with torch.inference_mode(), ctx:
            images = batch["images"].contiguous(memory_format=torch.channels_last)
            return model(images, full_resolution=full_resolution,
                         K=torch.as_tensor(batch["K"], dtype=torch.float32, device=images.device))

    return source


def batches(items: Iterable[InputItem], geometry_of: Callable[[str, int, int], Geometry], batch_size: int,
            device: torch.device | str, depth: DepthInput | None = None
            ) -> Iterator[tuple[list[InputItem], list[Array], list[Geometry], dict[str, Any]]]:
    """Stage 1: -> (items, input-size colour images, geometries, batch dict) per chunk of at
    most `batch_size` consecutive images processed at one size. depth: a DepthInput (RGB-D
    mode): the batch dict also holds depths_m, each image's depth (metres) at its input size."""
    return frame_batches(((item, read_color(item.path)) for item in items), geometry_of, batch_size,
                         device, depth)


def frame_batches(frames: Iterable[tuple[InputItem, Array]], geometry_of: Callable[[str, int, int], Geometry],
                  batch_size: int, device: torch.device | str, depth: DepthInput | None = None
                  ) -> Iterator[tuple[list[InputItem], list[Array], list[Geometry], dict[str, Any]]]:
    """Stage 1 over (item, (H, W, 3) uint8 RGB image) pairs (image files read, a video's frames):
    -> (items, images, geometries, batch dict) per chunk of at most `batch_size` consecutive
    images processed at one size (depth: as in `batches`)."""
    def batch(chunk: list[tuple[InputItem, Array, Geometry]]
              ) -> tuple[list[InputItem], list[Array], list[Geometry], dict[str, Any]]:
        items, colors, geoms = zip(*chunk)
        extra = {} if depth is None else {"depths_m": [depth.read(it, g.input_wh) for it, g in zip(items, geoms)]}
        return list(items), list(colors), list(geoms), {**extra, 
            "images": network_input([resize_image(c, g.processed_wh) for c, g in zip(colors, geoms)], device),
            "K": np.stack([g.processed_intrinsics.K for g in geoms]),
            "sizes_wh": [g.processed_wh for g in geoms],
            "prefixes": [it.prefix for it in items], "paths": [it.path for it in items]}

    chunk: list[tuple[InputItem, Array, Geometry]] = []
    for item, color in frames:
        geometry = geometry_of(item.path, color.shape[1], color.shape[0])
        if chunk and (len(chunk) == batch_size or chunk[0][2].processed_wh != geometry.processed_wh):
            yield batch(chunk)
            chunk = []
        chunk.append((item, color, geometry))
    if chunk:
        yield batch(chunk)


def to_input_frame(det: dict[str, Array], geometry: Geometry) -> dict[str, Array]:
    """Detections (numpy dict) at the processed size -> boxes and centroids in input pixels."""
    (in_w, in_h), (w, h) = geometry.input_wh, geometry.processed_wh
    sx, sy = in_w / w, in_h / h
    out = dict(det)
    if sx == 1 and sy == 1:
        return out
    b = det["bboxes"].astype(np.float64)       # pixel edges: [y1, y2) scale with the image
    y = np.clip(np.rint(b[:, [0, 2]] * sy), 0, in_h)
    x = np.clip(np.rint(b[:, [1, 3]] * sx), 0, in_w)
    out["bboxes"] = np.stack([y[:, 0], x[:, 0], y[:, 1], x[:, 1]], 1).astype(np.int64)
    out["centroids"] = (det["centroids"] + 0.5) * [sx, sy] - 0.5
    return out


def fit_generator(seed: int, item: InputItem, *stream: int) -> np.random.Generator:
    """The random draws of one image's geometric fits after decoding (NOCS fit: no stream; support
    plane: stream 1; laptop screen: stream 2), from the decode seed and the image's name, so they
    depend neither on the batch nor on the other images."""
    return np.random.default_rng([int(seed), zlib.crc32(item.name.encode()), *stream])


def decode_batch(source: Callable[[dict[str, Any]], dict[str, torch.Tensor]], batch: dict[str, Any],
                 items: Sequence[InputItem], geometries: Sequence[Geometry], decode_kwargs: dict[str, Any],
                 device: torch.device | str = "cpu", depth: DepthInput | None = None,
                 table: categories.CategoryTable = categories.NOCS) -> list[dict[str, Array]]:
    """Stage 2: raw outputs of the batch of `items` -> detections (numpy dicts) in input-image
    pixels. Each image votes with its own generator (decode.image_generator of the seed and its
    output name), so its detections depend neither on the batch size nor on the other inputs.
    depth: a DepthInput (RGB-D mode): translations from batch["depths_m"] (DepthInput.refine).
    decode_kwargs["pose_from"] "nocs": then poses fitted to the NOCS map where the fit succeeds
    (postprocess.nocs_pose; its RANSAC seeded per image as the voting). decode_kwargs
    ["support_plane"] snap: then the support-plane prior (postprocess.support_plane;
    the plane from the depth in RGB-D mode), each image's normal and its source kept in
    support_normal / support_source; ["laptop_yaw"] screen (RGB-D, after the snap): each snapped
    laptop's yaw from its screen (postprocess.screen_yaw; laptops: `table`'s classes so named)."""
    outputs = source(batch)
    kwargs = {k: v for k, v in decode_kwargs.items() if k not in AFTER_DECODE}
    from_nocs = decode_kwargs.get("pose_from") == "nocs"
    seed = kwargs.get("seed", 0)
    generators = [image_generator(device, seed, item.name) for item in items]
    dets = decode(outputs, torch.as_tensor(batch["K"], dtype=torch.float32),
                  **{**kwargs, "masks": depth is not None or from_nocs}, generator=generators)
    raw = [to_input_frame(d.numpy(), g) for d, g in zip(dets, geometries)]
    depths = batch["depths_m"] if depth is not None else [None] * len(raw)
    dets = [depth.refine(d, z) for d, z in zip(raw, depths)] if depth is not None else raw
    if from_nocs:
        dets = [poses_from_nocs(d, r["masks"], r["nocs_map"], g.input_intrinsics.K, g.input_wh, z,
                                fit_generator(seed, item))
                for d, r, g, z, item in zip(dets, raw, geometries, depths, items)]
    prior = SupportPlaneSettings.of(decode_kwargs)
    if prior.mode != "none":
        dets = [apply_support_plane(d, prior, g.input_intrinsics.K, z, r["masks"] if z is not None else None,
                                    fit_generator(seed, item, 1))
                for d, r, g, z, item in zip(dets, raw, geometries, depths, items)]
    if decode_kwargs.get("laptop_yaw") == "screen" and depth is not None and prior.mode != "none":
        laptops = [i for i, name in enumerate(table.class_names) if name == "laptop"]
        dets = [apply_screen_yaw(d, r["masks"], z, g.input_intrinsics.K, laptops, fit_generator(seed, item, 2))
                for d, r, g, z, item in zip(dets, raw, geometries, depths, items)]
    return dets


def detection_list(det: dict[str, Array], table: categories.CategoryTable = categories.NOCS) -> list[dict[str, Any]]:
    """JSON-ready list of one image's detections (numpy dict in input pixels; class names from
    `table`): class, score, pose RT (4, 4), NOCS extents, size in metres, box, centroid."""
    dets = []
    for i in range(len(det["class_ids"])):
        cid = int(det["class_ids"][i])
        dets.append({"class_id": cid, "class_name": table.class_names[cid],
                     "score": round(float(det["scores"][i]), 5),
                     "RT": np.round(det["RTs"][i], 6).tolist(),
                     "extents": np.round(det["extents"][i], 6).tolist(),
                     "size_m": np.round(det["sizes_m"][i], 6).tolist(),
                     "bbox_y1x1y2x2": [int(v) for v in det["bboxes"][i]],
                     "centroid_px": np.round(det["centroids"][i], 3).tolist(),
                     **({"depth_pixels": int(det["depth_pixels"][i])} if "depth_pixels" in det else {}),
                     **({"pose_from": "nocs" if det["nocs_pose"][i] else "heads"} if "nocs_pose" in det else {}),
                     **({"support": SUPPORT_STATES[int(det["support"][i])]} if "support" in det else {}),
                     **({"yaw_from": "screen" if det["screen_yaw"][i] else "network"} if "screen_yaw" in det else {})})
    return dets


def detections_json(item: InputItem, det: dict[str, Array], intr: Intrinsics,
                    table: categories.CategoryTable = categories.NOCS,
                    intrinsics_source: str | None = None) -> dict[str, Any]:
    """JSON-ready dict of one image's detections (class names from `table`), with the input
    intrinsics `intr` and where they came from."""
    return {"image_id": item.image_id, "image_path": item.path,
            "intrinsics": [intr.fx, intr.fy, intr.cx, intr.cy], "intrinsics_source": intrinsics_source,
            **({"support_plane": support_record(det)} if "support_source" in det else {}),
            "detections": detection_list(det, table)}


def strict_json(obj: Any, path: StrPath) -> bytes:
    """obj -> JSON bytes (RFC 8259: no NaN or Infinity); DataError naming `path` otherwise."""
    try:
        return json.dumps(obj, indent=1, allow_nan=False).encode()
    except ValueError as err:
        raise DataError(path, f"not written: {err}") from None


def _write(folder: str, rel: str, data: bytes) -> None:
    path = os.path.join(folder, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)


def write_item(folder: str, item: InputItem, color: Array, det: dict[str, Array], geometry: Geometry, with_gt: bool,
               overlays: bool, table: categories.CategoryTable = categories.NOCS,
               modality: str = MODALITY_RGB) -> dict[str, Any]:
    """Stage 3 for one image: its result pickle (GT from `<prefix>_label.pkl` when with_gt; the
    category table `table` and the `modality` carried) and overlay PNG under `folder` -> its
    detections.json entry."""
    gt = no_gt_fields()
    if with_gt:   # the label reader training uses: sizes from the NOCS map where a label has none
        assert item.prefix is not None, "with_gt: --dataset views only"
        gt = gt_fields_from_label(load_view_label(item.prefix, table=table), item.prefix + "_label.pkl")
    save_result(os.path.join(folder, item.name + ".pkl"),
                result_record(item.image_id, item.path, gt, det, table, modality))
    intr = geometry.input_intrinsics
    if overlays:
        image = draw_detections(color, intr.K, det, table)
        _write(folder, os.path.join("overlays", item.name[len("results_"):] + ".png"), encode_color(image))
    return detections_json(item, det, intr, table, geometry.source)


def overlapped(stream: Iterator[Any], infer: Callable[[Any], Any], write: Callable[[Any, Any], Any],
               timings: dict[str, float] | None = None) -> Generator[Any, None, None]:
    """The stage loop of fpc-infer: stage 1 (next(stream), on a reader thread, one batch ahead),
    infer(batch) on this thread, write(batch, infer's value) on a writer thread (at most 3
    batches held). Yields write's values in stream order. timings: a dict that gets the seconds
    each stage was busy ("read", "infer", "write") added. On an error or Ctrl-C the write in
    progress finishes, those queued are dropped: what was written is a prefix of the stream."""
    timings = {} if timings is None else timings

    @contextlib.contextmanager
    def timed(stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - t0

    def read_next() -> Any:
        with timed("read"):
            return next(stream, None)

    def timed_write(got: Any, value: Any) -> Any:
        with timed("write"):
            return write(got, value)

    reader = ThreadPoolExecutor(1, thread_name_prefix="fpc-infer-read")
    writer = ThreadPoolExecutor(1, thread_name_prefix="fpc-infer-write")
    written: collections.deque[Future[Any]] = collections.deque()  # write futures, in stream order
    try:
        ahead = reader.submit(read_next)     # one batch in flight: next() is serial
        while True:
            got = ahead.result()
            if got is None:
                break
            ahead = reader.submit(read_next)
            with timed("infer"):
                value = infer(got)
            written.append(writer.submit(timed_write, got, value))
            while written and (len(written) > 2 or written[0].done()):
                yield written.popleft().result()
        while written:
            yield written.popleft().result()
    finally:
        reader.shutdown(wait=True, cancel_futures=True)
        writer.shutdown(wait=True, cancel_futures=True)


def run_inference(items: Sequence[InputItem], source: Callable[[dict[str, Any]], dict[str, torch.Tensor]],
                  out_dir: StrPath, geometry_of: GeometryRule, *, decode_kwargs: dict[str, Any], batch_size: int = 1,
                  device: torch.device | str = "cpu", with_gt: bool = False, overlays: bool = True,
                  run_info: dict[str, Any] | None = None, force: bool = False, inputs: Iterable[StrPath] = (),
                  progress: bool | None = None, timings: dict[str, float] | None = None,
                  table: categories.CategoryTable = categories.NOCS,
                  depth: DepthInput | None = None) -> dict[str, Any]:
    """Process `items` and publish out_dir: one `<name>.pkl` result per image (nocs.results_io
    format), `detections.json`, `overlays/<name>.png` and `infer_config.json` (run_info +
    resolved settings). geometry_of(path, w, h) -> each image's Geometry (a GeometryRule).
    out_dir follows nocs.output_folder's policy (force replaces an earlier fpc-infer run as a
    whole; `inputs` may not overlap it); nothing appears there unless the whole run succeeds.
    Returns the JSON dict. timings: a dict that gets the seconds each stage was busy ("read",
    "infer", "write"; they overlap, so their sum exceeds the wall time) added. table: the
    category table of the class ids (the checkpoint's). depth: a DepthInput for the RGB-D mode
    (fastposecnn.inference.depth_input), None for RGB; the results record the modality."""
    modality = MODALITY_RGB if depth is None else MODALITY_RGBD

    def infer(got: tuple[list[InputItem], list[Array], list[Geometry], dict[str, Any]]) -> list[dict[str, Array]]:
        chunk, _, geoms, batch = got
        dets = decode_batch(source, batch, chunk, geoms, decode_kwargs, device, depth, table)
        for geometry in geoms:
            sizes[geometry] = sizes.get(geometry, 0) + 1
        return dets

    def write_chunk(tmp: str, got: tuple[list[InputItem], list[Array], list[Geometry], dict[str, Any]],
                    dets: list[dict[str, Array]]) -> list[dict[str, Any]]:
        chunk, colors, geoms, _ = got
        return [write_item(tmp, item, color, det, geometry, with_gt, overlays, table, modality)
                for item, color, det, geometry in zip(chunk, colors, dets, geoms)]

    sizes: dict[Geometry, int] = {}  # Geometry -> images processed with it

    def build(tmp: str) -> dict[str, Any]:
        report: dict[str, Any] = {"run": dict(run_info or {}), "images": []}
        show = progress if progress is not None else len(items) > 1
        with tqdm(total=len(items), desc="fpc-infer", unit="img", disable=not show) as bar:
            stream = batches(items, geometry_of, batch_size, device, depth)
            with contextlib.closing(overlapped(stream, infer, lambda got, dets: write_chunk(tmp, got, dets),
                                               timings)) as stages:   # closed (threads joined) on Ctrl-C too
                for done in stages:
                    report["images"].extend(done)
                    bar.update(len(done))
        first = next(iter(sizes))
        report["run"].update({"device": str(device), "batch": batch_size,
                              "input_size_wh": list(first.input_wh),
                              "processed_size_wh": list(first.processed_wh),
                              "intrinsics": first.input_intrinsics.as_dict(),
                              "sizes": [{"input_size_wh": list(g.input_wh), "processed_size_wh":
                                         list(g.processed_wh), "intrinsics": g.input_intrinsics.as_dict(),
                                         "intrinsics_source": g.source, "images": n} for g, n in sizes.items()],
                              "decode": dict(decode_kwargs), "with_gt": with_gt, "modality": modality})
        if depth is not None:
            report["run"]["depth"] = depth.run_info()
        report["run"]["intrinsics_rule"] = geometry_of.describe()
        _write(tmp, "detections.json", strict_json(report, os.path.join(out_dir, "detections.json")))
        _write(tmp, "infer_config.json", strict_json(report["run"], os.path.join(out_dir, "infer_config.json")))
        return report

    return publish_folder(out_dir, build, force, inputs, COMMAND)
