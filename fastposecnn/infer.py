"""Inference over images or a NOCS-layout dataset: result pickles, a detections JSON, overlays.

The source of raw outputs is a callable `source(batch) -> outputs dict` (the model's format);
`network_source` wraps a FastPoseCNN, and another source (e.g. an oracle built from labels) can
replace it. A batch is a dict: images (B, 3, H, W) normalised float tensor on the device,
K (B, 3, 3) float64 numpy intrinsics at the processed size, sizes_wh [(W, H)] processed sizes,
prefixes [view prefix or None], paths [image path].
"""

import contextlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass

import cv2
import numpy as np
import torch
from tqdm import tqdm

from nocs import categories
from nocs.cameras import CAMERA, parse_intrinsics
from nocs.dataset_io import find_views, read_color
from nocs.errors import DataError
from nocs.label_io import load_label
from nocs.results_io import gt_fields_from_label, save_result
from fastposecnn.model.input import images_to_tensor
from fastposecnn.overlay import draw_detections
from fastposecnn.postprocess.decode import decode, decode_config, make_generator

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp")
_NOT_COLOR = ("_mask.png", "_coord.png", "_depth.png")


@dataclass(frozen=True)
class InputItem:
    """One image to process: its path, its view prefix (dataset input) or None, its id and the
    stem of its output files."""

    path: str
    prefix: str
    image_id: str
    name: str


def collect_inputs(images=None, dataset=None):
    """--images paths (files or folders, a folder's images sorted, `_color.png` files only when it
    holds any) or a --dataset root (every view's `_color.png`) -> list[InputItem]."""
    items = []
    if dataset is not None:
        root = os.fspath(dataset)
        for prefix in find_views(root):
            rel = os.path.relpath(prefix, root)
            items.append(InputItem(prefix + "_color.png", prefix, rel, "results_" + rel.replace(os.sep, "_")))
        if not items:
            raise DataError(root, "no *_color.png views found")
        return items
    for p in images or ():
        p = os.fspath(p)
        if os.path.isdir(p):
            names = sorted(f for f in os.listdir(p) if f.lower().endswith(IMAGE_EXTENSIONS)
                           and not f.endswith(_NOT_COLOR))
            if any(f.endswith("_color.png") for f in names):
                names = [f for f in names if f.endswith("_color.png")]
            if not names:
                raise DataError(p, "folder holds no images")
            files = [os.path.join(p, f) for f in names]
        elif os.path.isfile(p):
            files = [p]
        else:
            raise DataError(p, "no such file or folder")
        for f in files:
            stem = os.path.splitext(os.path.basename(f))[0]
            stem = stem[: -len("_color")] if stem.endswith("_color") else stem
            items.append(InputItem(f, None, stem, "results_" + stem))
    if not items:
        raise DataError("--images", "no input images given")
    names = [it.name for it in items]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise DataError(dup, "two inputs would write the same output name; pass them in separate runs")
    return items


def resolve_intrinsics(text, width, height, path):
    """Intrinsics of the input images (W x H): `text` 'camera' | 'real' (rescaled to W x H) |
    'fx,fy,cx,cy'; None means CAMERA and is only accepted for 640 x 480 images."""
    if text is None:
        if (width, height) != (CAMERA.width, CAMERA.height):
            raise DataError(path, f"image is {width}x{height}, not CAMERA's 640x480: give --intrinsics "
                                  f"fx,fy,cx,cy (or camera / real to rescale those)")
        return CAMERA
    try:
        return parse_intrinsics(text, width, height)
    except ValueError as err:
        raise DataError("--intrinsics", str(err)) from None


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


def result_for(item, det, gt_label_path=None):
    """Detections (numpy dict) of one item -> a NOCS result dict (GT from the label if given)."""
    n = len(det["class_ids"])
    result = {"image_id": item.image_id, "image_path": item.path,
              "gt_class_ids": np.zeros(0, np.int64), "gt_bboxes": np.zeros((0, 4)),
              "gt_RTs": np.zeros((0, 4, 4)), "gt_scales": np.zeros((0, 3)),
              "gt_handle_visibility": np.zeros(0, np.int64),
              "pred_class_ids": det["class_ids"].astype(np.int64),
              "pred_bboxes": det["bboxes"].astype(np.float64).reshape(n, 4),
              "pred_RTs": det["RTs"].reshape(n, 4, 4), "pred_scores": det["scores"].reshape(n),
              "pred_scales": det["extents"].reshape(n, 3)}
    if gt_label_path is not None:
        result.update(gt_fields_from_label(load_label(gt_label_path), gt_label_path))
    return result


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


def _to_input_frame(det, scale_x, scale_y, width, height):
    """Detections at the processed size -> boxes and centroids in input-image pixels."""
    out = dict(det)
    if scale_x == 1 and scale_y == 1:
        return out
    b = det["bboxes"].astype(np.float64)       # pixel edges: [y1, y2) scale with the image
    y = np.clip(np.rint(b[:, [0, 2]] * scale_y), 0, height)
    x = np.clip(np.rint(b[:, [1, 3]] * scale_x), 0, width)
    out["bboxes"] = np.stack([y[:, 0], x[:, 0], y[:, 1], x[:, 1]], 1).astype(np.int64)
    out["centroids"] = (det["centroids"] + 0.5) * [scale_x, scale_y] - 0.5
    return out


def _write(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)


def run_inference(items, source, out_dir, intrinsics=None, device="cpu", batch_size=1,
                  size_wh=None, decode_cfg=None, with_gt=False, overlays=True, run_info=None,
                  progress=None):
    """Process `items` in batches and write, under out_dir: one `<name>.pkl` result per image
    (nocs.results_io format, GT from `<prefix>_label.pkl` when with_gt), `detections.json`,
    `overlays/<name>.png` and `infer_config.json` (run_info + resolved settings).

    intrinsics: --intrinsics text or None (see resolve_intrinsics); size_wh: (W, H) to resize the
    images to before the network (K rescaled with them) or None. Every input must have the size
    of the first one. Nothing appears in out_dir unless the whole run succeeds (files are written
    to a temporary folder inside it and moved in at the end). Returns the JSON dict.
    """
    cfg = decode_config(decode_cfg)
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    first = read_color(items[0].path)
    in_h, in_w = first.shape[:2]
    intr = resolve_intrinsics(intrinsics, in_w, in_h, items[0].path)
    proc_w, proc_h = size_wh or (in_w, in_h)
    proc_intr = intr if (proc_w, proc_h) == (in_w, in_h) else intr.resized(proc_w, proc_h)
    generator = make_generator(device, cfg["seed"])
    tmp = tempfile.mkdtemp(prefix=".tmp-infer-", dir=out_dir)
    report = {"run": dict(run_info or {}), "images": []}
    written = []
    try:
        show = progress if progress is not None else len(items) > 1
        bar = tqdm(total=len(items), desc="fpc-infer", unit="img", disable=not show)
        for start in range(0, len(items), batch_size):
            chunk = items[start:start + batch_size]
            colors = [first if (start == 0 and i == 0) else read_color(it.path, (in_w, in_h))
                      for i, it in enumerate(chunk)]
            proc = [c if (proc_w, proc_h) == (in_w, in_h) else
                    cv2.resize(c, (proc_w, proc_h), interpolation=cv2.INTER_AREA) for c in colors]
            batch = {"images": images_to_tensor(proc, device),
                     "K": np.stack([proc_intr.K] * len(chunk)),
                     "sizes_wh": [(proc_w, proc_h)] * len(chunk),
                     "prefixes": [it.prefix for it in chunk], "paths": [it.path for it in chunk]}
            outputs = source(batch)
            dets = decode(outputs, torch.as_tensor(batch["K"], dtype=torch.float32),
                          {**cfg, "masks": False}, generator)
            for item, color, det in zip(chunk, colors, dets):
                d = _to_input_frame(det.numpy(), in_w / proc_w, in_h / proc_h, in_w, in_h)
                label = item.prefix + "_label.pkl" if with_gt else None
                result = result_for(item, d, label)
                save_result(os.path.join(tmp, item.name + ".pkl"), result)
                written.append(item.name + ".pkl")
                if overlays:
                    img = draw_detections(color, intr.K, d)
                    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img[:, :, ::-1]))
                    rel = os.path.join("overlays", item.name[len("results_"):] + ".png")
                    _write(os.path.join(tmp, rel), buf.tobytes())
                    written.append(rel)
                report["images"].append(detections_json(item, d, intr))
            bar.update(len(chunk))
        bar.close()
        report["run"].update({"device": str(device), "batch": batch_size,
                              "input_size_wh": [in_w, in_h], "processed_size_wh": [proc_w, proc_h],
                              "intrinsics": intr.as_dict(), "decode": cfg, "with_gt": with_gt})
        _write(os.path.join(tmp, "detections.json"), json.dumps(report, indent=1).encode())
        _write(os.path.join(tmp, "infer_config.json"), json.dumps(report["run"], indent=1).encode())
        for rel in written + ["detections.json", "infer_config.json"]:
            dst = os.path.join(out_dir, rel)
            os.makedirs(os.path.dirname(dst), exist_ok=True)
            os.replace(os.path.join(tmp, rel), dst)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return report
