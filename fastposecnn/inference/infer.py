"""Inference over images or a NOCS-layout dataset, in three stages: batch (read, resize,
normalise), decode (raw outputs -> detections in input-image pixels), write (result pickles,
detections.json, overlays), published as one output folder (nocs.atomic.publish_folder).

The source of raw outputs is a callable `source(batch) -> outputs dict` (the model's format);
`network_source` wraps a FastPoseCNN, and another source (e.g. the oracle built from labels)
can replace it. A batch is a dict: images (B, 3, H, W) normalised float tensor on the device,
K (B, 3, 3) float64 numpy intrinsics at the processed size, sizes_wh [(W, H)] processed sizes,
prefixes [view prefix or None], paths [image path].
"""

import contextlib
import json
import os
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from nocs import categories
from nocs.atomic import publish_folder
from nocs.cameras import CAMERA, Intrinsics, parse_intrinsics
from nocs.dataset_io import dataset_intrinsics, encode_color, read_color
from nocs.errors import DataError
from nocs.label_io import load_label
from nocs.results_io import gt_fields_from_label, no_gt_fields, result_record, save_result
from fastposecnn.inference.overlay import draw_detections
from fastposecnn.postprocess.decode import decode, make_generator
from fastposecnn.preprocess import network_input, resize_image


COMMAND = "fpc-infer"
LEGACY_RUN_FILES = ("detections.json", "infer_config.json")   # a run made before run markers


@dataclass(frozen=True)
class Geometry:
    """Sizes and intrinsics of a run: the input images' and those the network sees."""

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
        same = size_wh is None or tuple(size_wh) == self.input_wh
        return Geometry(intr, intr if same else intr.resized(*size_wh))


def run_geometry(first_image_path, intrinsics_text=None, dataset=None, size_wh=None):
    """Geometry of a run from its first image: intrinsics from the --intrinsics text, else a
    --dataset's (nocs.dataset_io.dataset_intrinsics: manifest, intrinsics file, layout), else
    CAMERA's for 640 x 480 images; processed at size_wh (None: the input size)."""
    first = read_color(first_image_path)
    h, w = first.shape[:2]
    if intrinsics_text is not None:
        try:
            intr = parse_intrinsics(intrinsics_text, w, h)
        except ValueError as err:
            raise DataError("--intrinsics", str(err)) from None
    elif dataset is not None:
        intr = dataset_intrinsics(dataset, None, (w, h))
    elif (w, h) == (CAMERA.width, CAMERA.height):
        intr = CAMERA
    else:
        raise DataError(first_image_path, f"image is {w}x{h}, not CAMERA's 640x480: give --intrinsics "
                                          "fx,fy,cx,cy (or camera / real to rescale those)")
    return Geometry(intr, intr).processed_at(size_wh)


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
            return model(images, full_resolution=full_resolution)

    return source


def batches(items, geometry, batch_size, device):
    """Stage 1: -> (items, input-size colour images, batch dict) per chunk of `batch_size`."""
    in_wh, proc_wh = geometry.input_wh, geometry.processed_wh
    for start in range(0, len(items), batch_size):
        chunk = items[start:start + batch_size]
        colors = [read_color(it.path, in_wh) for it in chunk]
        batch = {"images": network_input([resize_image(c, proc_wh) for c in colors], device),
                 "K": np.stack([geometry.processed_intrinsics.K] * len(chunk)),
                 "sizes_wh": [proc_wh] * len(chunk),
                 "prefixes": [it.prefix for it in chunk], "paths": [it.path for it in chunk]}
        yield chunk, colors, batch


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


def decode_batch(source, batch, geometry, decode_kwargs, generator):
    """Stage 2: raw outputs of the batch -> detections (numpy dicts) in input-image pixels."""
    outputs = source(batch)
    dets = decode(outputs, torch.as_tensor(batch["K"], dtype=torch.float32),
                  **{**decode_kwargs, "masks": False}, generator=generator)
    return [to_input_frame(d.numpy(), geometry) for d in dets]


def detections_json(item, det, intr):
    """JSON-ready dict of one image's detections."""
    dets = []
    for i in range(len(det["class_ids"])):
        cid = int(det["class_ids"][i])
        dets.append({"class_id": cid, "class_name": categories.CLASS_NAMES[cid],
                     "score": round(float(det["scores"][i]), 5),
                     "RT": np.round(det["RTs"][i], 6).tolist(),
                     "extents": np.round(det["extents"][i], 6).tolist(),
                     "size_m": np.round(det["sizes_m"][i], 6).tolist(),
                     "bbox_y1x1y2x2": [int(v) for v in det["bboxes"][i]],
                     "centroid_px": np.round(det["centroids"][i], 3).tolist()})
    return {"image_id": item.image_id, "image_path": item.path,
            "intrinsics": [intr.fx, intr.fy, intr.cx, intr.cy], "detections": dets}


def _write(folder, rel, data):
    path = os.path.join(folder, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)


def write_item(folder, item, color, det, geometry, with_gt, overlays):
    """Stage 3 for one image: its result pickle (GT from `<prefix>_label.pkl` when with_gt) and
    overlay PNG under `folder` -> its detections.json entry."""
    gt = no_gt_fields()
    if with_gt:
        label_path = item.prefix + "_label.pkl"
        gt = gt_fields_from_label(load_label(label_path), label_path)
    save_result(os.path.join(folder, item.name + ".pkl"),
                result_record(item.image_id, item.path, gt, det))
    intr = geometry.input_intrinsics
    if overlays:
        image = draw_detections(color, intr.K, det)
        _write(folder, os.path.join("overlays", item.name[len("results_"):] + ".png"), encode_color(image))
    return detections_json(item, det, intr)


def run_inference(items, source, out_dir, geometry, *, decode_kwargs, batch_size=1, device="cpu",
                  with_gt=False, overlays=True, run_info=None, force=False, inputs=(), progress=None):
    """Process `items` and publish out_dir: one `<name>.pkl` result per image (nocs.results_io
    format), `detections.json`, `overlays/<name>.png` and `infer_config.json` (run_info +
    resolved settings). Every input must have the input size of `geometry`. out_dir follows
    nocs.atomic's folder policy (force replaces an earlier fpc-infer run as a whole; `inputs` may not
    overlap it); nothing appears there unless the whole run succeeds. Returns the JSON dict."""
    generator = make_generator(device, decode_kwargs.get("seed", 0))

    def build(tmp):
        report = {"run": dict(run_info or {}), "images": []}
        show = progress if progress is not None else len(items) > 1
        with tqdm(total=len(items), desc="fpc-infer", unit="img", disable=not show) as bar:
            for chunk, colors, batch in batches(items, geometry, batch_size, device):
                dets = decode_batch(source, batch, geometry, decode_kwargs, generator)
                for item, color, det in zip(chunk, colors, dets):
                    report["images"].append(write_item(tmp, item, color, det, geometry, with_gt, overlays))
                bar.update(len(chunk))
        report["run"].update({"device": str(device), "batch": batch_size,
                              "input_size_wh": list(geometry.input_wh),
                              "processed_size_wh": list(geometry.processed_wh),
                              "intrinsics": geometry.input_intrinsics.as_dict(),
                              "decode": dict(decode_kwargs), "with_gt": with_gt})
        _write(tmp, "detections.json", json.dumps(report, indent=1).encode())
        _write(tmp, "infer_config.json", json.dumps(report["run"], indent=1).encode())
        return report

    return publish_folder(out_dir, build, force, inputs, COMMAND, LEGACY_RUN_FILES)
