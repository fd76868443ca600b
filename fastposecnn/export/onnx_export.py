"""The ONNX export of a FastPoseCNN checkpoint (`fpc-export`) and the metadata the file carries.

The graph is the checkpoint's network with BatchNorm folded (model.fuse), exported by
torch.onnx's dynamo exporter: inputs `images` (B, 3, H, W) float32, ImageNet-normalised RGB
(fastposecnn.preprocess), and `K` (B, 3, 3) float32, their intrinsics at H x W (canonical depth
adds log(f / f_c) of each image); B, H and W are dynamic (the network pads to its pad_multiple
inside). Outputs are the raw-output contract's fields (fastposecnn.model.outputs) in its stride
form: `mask` (B, C, H, W) logits, the pose fields at stride STRIDE of the padded input.
Its Resize ops upsample by constant factors and only the input's shape is read (the network's
exact halves, fastposecnn.model.fpn), so ONNX Runtime keeps the maps in its NCHWc layout; the
mask's crop to H x W is one Slice (merge_slice_chains). Measured and not kept (no faster in ONNX
Runtime 1.32 at the shipped size, batch 8): the TorchScript exporter at opset 17, a static-shape
graph or free_dimension_override of B, H and W, and the four decoders merged into one of grouped
convolutions (5 % slower: grouped 1x1 convs and an NCHW Resize of the mask).

metadata_props (strings; the JSON ones parse with any JSON reader):
  fastposecnn.format / .version    FORMAT / VERSION: what fpc-infer recognises
  fastposecnn.checkpoint           JSON: what fpc-infer reads of the checkpoint (model_config,
                                   class_names, categories, extra: min_score, training size and
                                   data, val.min_instance_area)
  fastposecnn.class_names          JSON list, background first
  fastposecnn.decode               JSON: the decode settings fpc-infer uses with it by default
  fastposecnn.min_score            the shipped detection threshold (empty: none)
  fastposecnn.train_size_wh        JSON [W, H] it was trained at (null: not recorded)
  fastposecnn.stride, .inputs, .outputs, .normalisation, .source_sha256
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import warnings
from collections.abc import Iterator, Mapping
from typing import Any

import torch
from torch import nn

from nocs.atomic import atomic_write_bytes
from nocs.errors import CommandFailed, DataError
from fastposecnn.checkpoint import load_checkpoint
from fastposecnn.config import checkpoint_decode, decode_config
from fastposecnn.model import outputs as contract
from fastposecnn.model.fastposecnn import HEAD_STRIDE, FastPoseCNN
from fastposecnn.model.fuse import prepare_for_inference
from fastposecnn.preprocess import IMAGENET_MEAN, IMAGENET_STD
from fastposecnn.torch_files import read_file_bytes
from nocs.type_aliases import StrPath

FORMAT = "fastposecnn-onnx"
VERSION = 1
OPSET = 18
INPUTS = ("images", "K")
OUTPUTS = contract.NAMES
STRIDE = HEAD_STRIDE
KEY = "fastposecnn."
EXAMPLE_SIZE_HW = (120, 160)      # the example input traced (any size; B, H, W stay dynamic)


class StrideOutputs(nn.Module):
    """(images (B, 3, H, W), K (B, 3, 3)) -> the contract's fields in the stride form, as a tuple
    in OUTPUTS order (ONNX outputs are positional; the constant `stride` goes to the metadata)."""

    def __init__(self, model: FastPoseCNN) -> None:
        super().__init__()
        self.model = model

    def forward(self, images: torch.Tensor, K: torch.Tensor) -> tuple[torch.Tensor, ...]:
        out = self.model(images, full_resolution=False, K=K)
        return tuple(out[name] for name in OUTPUTS)


def checkpoint_summary(ckpt: Mapping[str, Any]) -> dict[str, Any]:
    """The part of a checkpoint dict that fpc-infer reads besides the weights, in the
    checkpoint's own layout (so fastposecnn.checkpoint / config read it unchanged)."""
    extra = ckpt.get("extra") or {}
    train = extra.get("train_config") or {}
    summary = {"model_config": dict(ckpt["model_config"]), "class_names": list(ckpt["class_names"]),
               "extra": {"min_score": extra.get("min_score"), "training_data": extra.get("training_data"),
                         "train_config": {"data": {k: (train.get("data") or {}).get(k) for k in ("size", "train")},
                                          "val": {"min_instance_area":
                                                  (train.get("val") or {}).get("min_instance_area")}}}}
    if ckpt.get("categories") is not None:
        summary["categories"] = ckpt["categories"]
    return summary


def metadata(ckpt: Mapping[str, Any], source_sha256: str) -> dict[str, str]:
    """{key: string} metadata_props of the export of checkpoint dict `ckpt` (file sha256 given)."""
    summary = checkpoint_summary(ckpt)
    min_score = summary["extra"]["min_score"]
    props = {"format": FORMAT, "version": str(VERSION),
             "checkpoint": json.dumps(summary, sort_keys=True),
             "class_names": json.dumps(summary["class_names"]),
             "decode": json.dumps(checkpoint_decode(decode_config(), ckpt), sort_keys=True),
             "min_score": "" if min_score is None else repr(float(min_score)),
             "train_size_wh": json.dumps(summary["extra"]["train_config"]["data"]["size"]),
             "stride": str(STRIDE),
             "inputs": "images (B, 3, H, W) float32 ImageNet-normalised RGB; K (B, 3, 3) float32 "
                       "intrinsics at H x W",
             "outputs": f"{', '.join(OUTPUTS)}: fastposecnn.model.outputs in stride form (mask at "
                        f"H x W, the pose fields at stride {STRIDE} of the input padded to "
                        f"{ckpt['model_config'].get('pad_multiple')})",
             "normalisation": json.dumps({"mean": IMAGENET_MEAN, "std": IMAGENET_STD}),
             "source_sha256": source_sha256}
    return {KEY + k: v for k, v in props.items()}


@contextlib.contextmanager
def _quiet_exporter() -> Iterator[None]:
    """The exporter's progress prints, warnings and torchvision notices held back."""
    logger = logging.getLogger("torch.onnx")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def merge_slice_chains(graph: Any) -> int:
    """Each Slice of a Slice's output on other (constant) axes, the inner Slice read by nothing
    else, made one Slice of the inner one's input (starts, ends, axes and steps concatenated), in
    place in onnx GraphProto `graph` -> how many were merged. The same numbers, one copy fewer:
    the exporter writes the mask's crop to H x W (`[:, :, :h, :w]`) as two Slices, each copying
    the (B, C, H, W) mask, ~1 % of ONNX Runtime's time at the shipped size."""
    from onnx import helper, numpy_helper

    producer = {out: node for node in graph.node for out in node.output}
    readers: dict[str, int] = {}
    for node in graph.node:
        for name in node.input:
            readers[name] = readers.get(name, 0) + 1
    constants = {t.name: t for t in graph.initializer}
    graph_outputs = {o.name for o in graph.output}

    def axes_of(node: Any) -> set[int] | None:
        tensor = constants.get(node.input[3]) if len(node.input) == 5 else None
        return None if tensor is None else {int(v) for v in numpy_helper.to_array(tensor).ravel()}

    dropped, concats = set(), {}
    for outer in graph.node:
        inner = producer.get(outer.input[0]) if outer.op_type == "Slice" else None
        if (inner is None or inner.op_type != "Slice" or readers[inner.output[0]] != 1
                or inner.output[0] in graph_outputs):
            continue
        axes_in, axes_out = axes_of(inner), axes_of(outer)
        if axes_in is None or axes_out is None or axes_in & axes_out:
            continue
        names = [f"{outer.name}_merged_{role}" for role in ("starts", "ends", "axes", "steps")]
        concats[id(outer)] = [helper.make_node("Concat", [inner.input[k], outer.input[k]], [name], name=name, axis=0)
                              for k, name in enumerate(names, start=1)]
        outer.input[:] = [inner.input[0], *names]
        dropped.add(id(inner))
    # the Concats just before their Slice: the order stays topological
    nodes = [new for node in graph.node if id(node) not in dropped
             for new in (*concats.get(id(node), ()), node)]
    del graph.node[:]
    graph.node.extend(nodes)
    return len(concats)


def onnx_bytes(model: FastPoseCNN, props: Mapping[str, str], opset: int = OPSET) -> bytes:
    """The serialized ONNX model of FastPoseCNN `model` (BatchNorm folded, eval) with metadata
    `props`; B, H and W dynamic. CommandFailed when the exporter fails."""
    h, w = EXAMPLE_SIZE_HW
    images = torch.zeros(2, 3, h, w)
    K = torch.tensor([[150.0, 0.0, w / 2], [0.0, 150.0, h / 2], [0.0, 0.0, 1.0]]).expand(2, 3, 3).contiguous()
    dims = {"batch": torch.export.Dim("batch", min=1, max=4096),
            "height": torch.export.Dim("height", min=1, max=16384),
            "width": torch.export.Dim("width", min=1, max=16384)}
    try:
        with _quiet_exporter():
            program = torch.onnx.export(
                StrideOutputs(model).eval(), (images, K), dynamo=True, opset_version=opset, verbose=False,
                input_names=list(INPUTS), output_names=list(OUTPUTS),
                dynamic_shapes={"images": {0: dims["batch"], 2: dims["height"], 3: dims["width"]},
                                "K": {0: dims["batch"]}})
    except Exception as err:  # the exporter raises many types
        line = (str(err).strip().splitlines() or [type(err).__name__])[0][:200]
        raise CommandFailed(f"the ONNX export failed ({type(err).__name__}: {line})", code=1) from None
    proto = program.model_proto
    merge_slice_chains(proto.graph)
    del proto.metadata_props[:]
    for key, value in props.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    return proto.SerializeToString()


def export_onnx(checkpoint_path: StrPath, out_path: StrPath, opset: int = OPSET) -> dict[str, str]:
    """Write the ONNX export of the checkpoint at `checkpoint_path` to `out_path` (atomically)
    -> its metadata dict. DataError for an unreadable checkpoint."""
    data = read_file_bytes(checkpoint_path, "checkpoint file", missing="checkpoint not found")
    model, ckpt = load_checkpoint(checkpoint_path, "cpu", data=data)
    if model.config["nocs_head"]:
        raise DataError(checkpoint_path, "a checkpoint with a NOCS head (model.nocs_head): fpc-export "
                                         f"writes the {', '.join(OUTPUTS)} outputs only; run it with fpc-infer")
    props = metadata(ckpt, hashlib.sha256(data).hexdigest())
    model = prepare_for_inference(model, channels_last=False, inplace=True)
    atomic_write_bytes(out_path, onnx_bytes(model, props, opset))
    return props
