"""Inference over images or a NOCS-layout dataset, in three stages: batch (read, resize,
normalise), decode (raw outputs -> detections in input-image pixels), write (result pickles,
detections.json, overlays), published as one output folder (nocs.atomic.publish_folder). The
stages overlap: the next batch is read and the previous results are written on two threads
while the network runs (image decoding, resizing, drawing and PNG deflate release the GIL).

The source of raw outputs is a callable `source(batch) -> outputs dict` (the model's format);
`network_source` wraps a FastPoseCNN, and another source (e.g. the oracle built from labels)
can replace it. A batch is a dict: images (B, 3, H, W) normalised float tensor on the device,
K (B, 3, 3) float64 numpy intrinsics at the processed size, sizes_wh [(W, H)] processed sizes,
prefixes [view prefix or None], paths [image path].
"""

import collections
import contextlib
import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from nocs import categories
from nocs.atomic import publish_folder
from nocs.cameras import NAMED as NAMED_INTRINSICS, Intrinsics, parse_intrinsics
from nocs.dataset_io import dataset_intrinsics, encode_color, read_color
from nocs.errors import DataError
from nocs.label_io import load_view_label
from nocs.resize import resize_image
from nocs.results_io import gt_fields_from_label, no_gt_fields, result_record, save_result
from fastposecnn.inference.overlay import draw_detections
from fastposecnn.postprocess.decode import decode, image_generator
from fastposecnn.preprocess import network_input


COMMAND = "fpc-infer"
LEGACY_RUN_FILES = ("detections.json", "infer_config.json")   # a run made before run markers


@dataclass(frozen=True)
class Geometry:
    """Sizes and intrinsics of one input image: the input's and those the network sees."""

    input_intrinsics: Intrinsics
    processed_intrinsics: Intrinsics

    @property
    def input_wh(self):
        return self.input_intrinsics.width, self.input_intrinsics.height

    @property
    def processed_wh(self):
        return self.processed_intrinsics.width, self.processed_intrinsics.height

    def processed_at(self, size_wh):
        """The same input, processed at size_wh = (W, H) (intrinsics rescaled)."""
        intr = self.input_intrinsics
        return Geometry(intr, intr if size_wh is None else intr.at_size(*size_wh))


def fitted_size(trained_wh, input_wh, multiple=2):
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
    """The geometry of each input image, from its size.

    Intrinsics: a preset (`camera`, `real`) or, without --intrinsics and --dataset, CAMERA's,
    scaled to each image's size; a --dataset's own (nocs.dataset_io.dataset_intrinsics); explicit
    `fx,fy,cx,cy` numbers describe the first image's size and are rescaled to other sizes of the
    same aspect ratio (another aspect ratio is refused: those numbers cannot describe it).
    processed_size(input_wh) -> the (W, H) the network sees (None: the input's size);
    check(w, h), when given, is called with each new processed size (e.g. a memory check).
    """

    def __init__(self, intrinsics_text=None, dataset=None, processed_size=None, check=None):
        self.intrinsics_text = intrinsics_text
        self.dataset = dataset
        self.processed_size = processed_size or (lambda wh: wh)
        self.check = check
        self.explicit = None            # explicit numbers, at the first image's size
        self.cache = {}

    def describe(self):
        """One sentence: what intrinsics apply to the run's images."""
        text = self.intrinsics_text
        if self.explicit is not None:
            e = self.explicit
            return (f"--intrinsics {text} for {e.width}x{e.height} images, rescaled to other sizes "
                    "of that aspect ratio")
        if text is None and self.dataset is not None:
            return "the dataset's intrinsics"
        return f"{(text or 'camera').strip().lower()} intrinsics scaled to each image's size"

    def intrinsics(self, path, w, h):
        text = self.intrinsics_text
        try:
            if text is None and self.dataset is not None:
                return dataset_intrinsics(self.dataset, None, (w, h))
            if text is not None and text.strip().lower() not in NAMED_INTRINSICS:
                if self.explicit is None:
                    self.explicit = parse_intrinsics(text, w, h)
                e = self.explicit
                if w * e.height != h * e.width:
                    raise DataError(path, f"image is {w}x{h}: --intrinsics {text} are for the first "
                                          f"image's {e.width}x{e.height}, another aspect ratio; run it "
                                          "separately or give a preset (camera | real)")
                return e.at_size(w, h)
            return parse_intrinsics(text or "camera", w, h)
        except ValueError as err:
            raise DataError("--intrinsics", str(err)) from None

    def __call__(self, path, w, h):
        """Geometry of the image at `path`, w x h pixels (one per size, cached)."""
        if (w, h) not in self.cache:
            intr = self.intrinsics(path, w, h)
            geometry = Geometry(intr, intr).processed_at(self.processed_size((w, h)))
            if self.check is not None:
                self.check(*geometry.processed_wh)
            self.cache[(w, h)] = geometry
        return self.cache[(w, h)]


def run_geometry(intrinsics_text=None, dataset=None, size_wh=None, check=None, fit=True):
    """The GeometryRule of a run processed at size_wh (None: each input's own size; else
    fitted_size of it, or exactly size_wh when not `fit`)."""
    if size_wh is None:
        processed = None
    elif fit:
        processed = lambda wh: fitted_size(size_wh, wh)       # noqa: E731
    else:
        processed = lambda wh: tuple(size_wh)                 # noqa: E731
    return GeometryRule(intrinsics_text, dataset, processed, check)


def network_source(model, device, amp=None, full_resolution=False):
    """Source calling `model` under inference_mode, with autocast to `amp` (torch.float16 /
    torch.bfloat16 / None) on the model's device type (bf16 on a CPU with AMX or AVX512-BF16 runs
    the network ~3x faster). Returns the stride form unless full_resolution."""
    dev = torch.device(device)

    def source(batch):
        ctx = (torch.autocast(dev.type, dtype=amp) if amp is not None
               else contextlib.nullcontext())
        with torch.inference_mode(), ctx:
            images = batch["images"].contiguous(memory_format=torch.channels_last)
            return model(images, full_resolution=full_resolution,
                         K=torch.as_tensor(batch["K"], dtype=torch.float32, device=images.device))

    return source


def batches(items, geometry_of, batch_size, device):
    """Stage 1: -> (items, input-size colour images, geometries, batch dict) per chunk of at
    most `batch_size` consecutive images processed at one size."""
    def batch(chunk):
        items, colors, geoms = zip(*chunk)
        return list(items), list(colors), list(geoms), {
            "images": network_input([resize_image(c, g.processed_wh) for c, g in zip(colors, geoms)], device),
            "K": np.stack([g.processed_intrinsics.K for g in geoms]),
            "sizes_wh": [g.processed_wh for g in geoms],
            "prefixes": [it.prefix for it in items], "paths": [it.path for it in items]}

    chunk = []
    for item in items:
        color = read_color(item.path)
        geometry = geometry_of(item.path, color.shape[1], color.shape[0])
        if chunk and (len(chunk) == batch_size or chunk[0][2].processed_wh != geometry.processed_wh):
            yield batch(chunk)
            chunk = []
        chunk.append((item, color, geometry))
    if chunk:
        yield batch(chunk)


def to_input_frame(det, geometry):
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


def decode_batch(source, batch, items, geometries, decode_kwargs, device="cpu"):
    """Stage 2: raw outputs of the batch of `items` -> detections (numpy dicts) in input-image
    pixels. Each image votes with its own generator (decode.image_generator of the seed and its
    output name), so its detections depend neither on the batch size nor on the other inputs."""
    outputs = source(batch)
    seed = decode_kwargs.get("seed", 0)
    generators = [image_generator(device, seed, item.name) for item in items]
    dets = decode(outputs, torch.as_tensor(batch["K"], dtype=torch.float32),
                  **{**decode_kwargs, "masks": False}, generator=generators)
    return [to_input_frame(d.numpy(), g) for d, g in zip(dets, geometries)]


def detections_json(item, det, intr, table=categories.NOCS):
    """JSON-ready dict of one image's detections (class names from `table`)."""
    dets = []
    for i in range(len(det["class_ids"])):
        cid = int(det["class_ids"][i])
        dets.append({"class_id": cid, "class_name": table.class_names[cid],
                     "score": round(float(det["scores"][i]), 5),
                     "RT": np.round(det["RTs"][i], 6).tolist(),
                     "extents": np.round(det["extents"][i], 6).tolist(),
                     "size_m": np.round(det["sizes_m"][i], 6).tolist(),
                     "bbox_y1x1y2x2": [int(v) for v in det["bboxes"][i]],
                     "centroid_px": np.round(det["centroids"][i], 3).tolist()})
    return {"image_id": item.image_id, "image_path": item.path,
            "intrinsics": [intr.fx, intr.fy, intr.cx, intr.cy], "detections": dets}


def strict_json(obj, path):
    """obj -> JSON bytes (RFC 8259: no NaN or Infinity); DataError naming `path` otherwise."""
    try:
        return json.dumps(obj, indent=1, allow_nan=False).encode()
    except ValueError as err:
        raise DataError(path, f"not written: {err}") from None


def _write(folder, rel, data):
    path = os.path.join(folder, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)


def write_item(folder, item, color, det, geometry, with_gt, overlays, table=categories.NOCS):
    """Stage 3 for one image: its result pickle (GT from `<prefix>_label.pkl` when with_gt; the
    category table `table` carried) and overlay PNG under `folder` -> its detections.json entry."""
    gt = no_gt_fields()
    if with_gt:   # the label reader training uses: sizes from the NOCS map where a label has none
        gt = gt_fields_from_label(load_view_label(item.prefix, table=table), item.prefix + "_label.pkl")
    save_result(os.path.join(folder, item.name + ".pkl"),
                result_record(item.image_id, item.path, gt, det, table))
    intr = geometry.input_intrinsics
    if overlays:
        image = draw_detections(color, intr.K, det, table)
        _write(folder, os.path.join("overlays", item.name[len("results_"):] + ".png"), encode_color(image))
    return detections_json(item, det, intr, table)


def run_inference(items, source, out_dir, geometry_of, *, decode_kwargs, batch_size=1, device="cpu",
                  with_gt=False, overlays=True, run_info=None, force=False, inputs=(), progress=None,
                  timings=None, table=categories.NOCS):
    """Process `items` and publish out_dir: one `<name>.pkl` result per image (nocs.results_io
    format), `detections.json`, `overlays/<name>.png` and `infer_config.json` (run_info +
    resolved settings). geometry_of(path, w, h) -> each image's Geometry (a GeometryRule).
    out_dir follows nocs.atomic's folder policy (force replaces an earlier fpc-infer run as a
    whole; `inputs` may not overlap it); nothing appears there unless the whole run succeeds.
    Returns the JSON dict. timings: a dict that gets the seconds each stage was busy ("read",
    "infer", "write"; they overlap, so their sum exceeds the wall time) added. table: the
    category table of the class ids (the checkpoint's)."""
    timings = {} if timings is None else timings

    @contextlib.contextmanager
    def timed(stage):
        t0 = time.perf_counter()
        yield
        timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - t0

    def read_next(stream):
        with timed("read"):
            return next(stream, (None,) * 4)

    def write_chunk(tmp, chunk, colors, dets, geoms):
        with timed("write"):
            return [write_item(tmp, item, color, det, geometry, with_gt, overlays, table)
                    for item, color, det, geometry in zip(chunk, colors, dets, geoms)]

    def build(tmp):
        report = {"run": dict(run_info or {}), "images": []}
        sizes = {}                       # Geometry -> images processed with it
        show = progress if progress is not None else len(items) > 1
        reader = ThreadPoolExecutor(1, thread_name_prefix="fpc-infer-read")
        writer = ThreadPoolExecutor(1, thread_name_prefix="fpc-infer-write")
        written = collections.deque()    # write futures, in input order (at most 3 batches held)
        try:
            with tqdm(total=len(items), desc="fpc-infer", unit="img", disable=not show) as bar:
                def collect_oldest():
                    done = written.popleft().result()
                    report["images"].extend(done)
                    bar.update(len(done))

                stream = batches(items, geometry_of, batch_size, device)
                ahead = reader.submit(read_next, stream)   # one batch in flight: next() is serial
                while True:
                    chunk, colors, geoms, batch = ahead.result()
                    if chunk is None:
                        break
                    ahead = reader.submit(read_next, stream)
                    with timed("infer"):
                        dets = decode_batch(source, batch, chunk, geoms, decode_kwargs, device)
                    for geometry in geoms:
                        sizes[geometry] = sizes.get(geometry, 0) + 1
                    written.append(writer.submit(write_chunk, tmp, chunk, colors, dets, geoms))
                    while written and (len(written) > 2 or written[0].done()):
                        collect_oldest()
                while written:
                    collect_oldest()
        finally:                         # an error or Ctrl-C: finish the write in progress, drop the rest
            reader.shutdown(wait=True, cancel_futures=True)
            writer.shutdown(wait=True, cancel_futures=True)
        first = next(iter(sizes))
        report["run"].update({"device": str(device), "batch": batch_size,
                              "input_size_wh": list(first.input_wh),
                              "processed_size_wh": list(first.processed_wh),
                              "intrinsics": first.input_intrinsics.as_dict(),
                              "sizes": [{"input_size_wh": list(g.input_wh), "processed_size_wh":
                                         list(g.processed_wh), "intrinsics": g.input_intrinsics.as_dict(),
                                         "images": n} for g, n in sizes.items()],
                              "decode": dict(decode_kwargs), "with_gt": with_gt})
        report["run"]["intrinsics_rule"] = geometry_of.describe()
        _write(tmp, "detections.json", strict_json(report, os.path.join(out_dir, "detections.json")))
        _write(tmp, "infer_config.json", strict_json(report["run"], os.path.join(out_dir, "infer_config.json")))
        return report

    return publish_folder(out_dir, build, force, inputs, COMMAND, LEGACY_RUN_FILES)
