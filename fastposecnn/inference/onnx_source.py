"""ONNX Runtime as fpc-infer's source of raw outputs: an fpc-export file (fastposecnn.export.
onnx_export) run by onnxruntime, giving the dict network_source gives (the stride form of
fastposecnn.model.outputs), so the same post-processing decodes it."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import torch

from nocs.errors import DataError, UsageError
from fastposecnn.export.onnx_export import FORMAT, INPUTS, KEY, OUTPUTS, STRIDE, VERSION
from fastposecnn.torch_files import read_file_bytes
from nocs.type_aliases import Array, ArrayLike, StrPath

SUFFIX = ".onnx"
CPU_PROVIDER = "CPUExecutionProvider"
CUDA_PROVIDER = "CUDAExecutionProvider"


def is_onnx_path(path: StrPath) -> bool:
    """Whether `path` names an ONNX file (by its suffix: fpc-export writes FILE.onnx)."""
    return os.fspath(path).lower().endswith(SUFFIX)


def providers_for(device: torch.device) -> list[Any]:
    """ONNX Runtime execution providers for a torch.device (cpu | cuda:N); UsageError where this
    onnxruntime build has no CUDA provider."""
    import onnxruntime

    if device.type == "cpu":
        return [CPU_PROVIDER]
    if CUDA_PROVIDER not in onnxruntime.get_available_providers():
        raise UsageError(f"--device {device} with --backend onnxruntime: this onnxruntime has no "
                         f"{CUDA_PROVIDER} (install onnxruntime-gpu)")
    return [(CUDA_PROVIDER, {"device_id": device.index or 0}), CPU_PROVIDER]


def onnx_session(data: bytes, path: StrPath, providers: Iterable[Any] = (CPU_PROVIDER,),
                 threads: int | None = None) -> Any:
    """An onnxruntime.InferenceSession of the model bytes `data` (read from `path`, named in the
    errors); threads: intra-op threads (None: ONNX Runtime's default, one per core).

    ONNX Runtime's defaults otherwise (all graph optimisations, NCHWc layout, spinning threads):
    on a quiet 2 cores at batch 8, one 2-thread call beat a batch cut in two one-thread calls on
    two threads (2.5-2.6 against 2.6-3.7 ms per image; those were faster only while other
    processes shared the cores), and neither a static-shape session (free dimension overrides),
    spinning off, denormals as zero nor dynamic_block_base made it faster."""
    import onnxruntime

    options = onnxruntime.SessionOptions()
    options.log_severity_level = 3                  # its warnings are not ours to print
    options.inter_op_num_threads = 1
    if threads is not None:
        options.intra_op_num_threads = int(threads)
    try:
        return onnxruntime.InferenceSession(data, options, providers=list(providers))
    except Exception as err:  # onnxruntime raises its own pybind types for a foreign or broken file
        msg = (str(err).strip().splitlines() or [""])[0]
        msg = msg.split("] ", 1)[-1][:200]
        raise DataError(path, f"not a readable ONNX model ({type(err).__name__}: {msg})") from None


def session_summary(session: Any, path: StrPath) -> dict[str, Any]:
    """The checkpoint summary an fpc-export file carries (its `fastposecnn.checkpoint`); DataError
    for an ONNX model without the project's metadata or of other inputs and outputs."""
    props = session.get_modelmeta().custom_metadata_map
    if props.get(KEY + "format") != FORMAT:
        raise DataError(path, f"an ONNX model without {FORMAT} metadata (not made by fpc-export)")
    if props.get(KEY + "version") != str(VERSION):
        raise DataError(path, f"{FORMAT} version {props.get(KEY + 'version')}, this build reads {VERSION}")
    inputs = tuple(i.name for i in session.get_inputs())
    outputs = tuple(o.name for o in session.get_outputs())
    if inputs != INPUTS or outputs != OUTPUTS:
        raise DataError(path, f"model of inputs {inputs} and outputs {outputs}; fpc-export writes "
                              f"{INPUTS} and {OUTPUTS}")
    try:
        summary = json.loads(props[KEY + "checkpoint"])
        if not isinstance(summary, dict) or not isinstance(summary.get("model_config"), dict):
            raise ValueError("no model_config")
    except (KeyError, ValueError) as err:
        raise DataError(path, f"bad {KEY}checkpoint metadata ({err})") from None
    return summary


class OnnxModel:
    """An fpc-export file opened in ONNX Runtime: `session`, `summary` (the checkpoint's part
    fpc-infer reads: model_config, class_names, categories, extra), `path` and its bytes `data`.
    providers: ONNX Runtime's execution providers (default: providers_for(device))."""

    def __init__(self, path: StrPath, device: torch.device | str = torch.device("cpu"), threads: int | None = None,
                 providers: Iterable[Any] | None = None) -> None:
        self.path = path
        self.data = read_file_bytes(path, "ONNX file", missing="ONNX file not found")
        providers = providers_for(torch.device(device)) if providers is None else providers
        self.session = onnx_session(self.data, path, providers, threads)
        self.summary = session_summary(self.session, path)

    def run(self, images: ArrayLike, K: ArrayLike) -> dict[str, Array]:
        """images (B, 3, H, W) float32, K (B, 3, 3) -> {field: numpy array} in OUTPUTS order."""
        feeds = {"images": np.ascontiguousarray(images, dtype=np.float32),
                 "K": np.ascontiguousarray(K, dtype=np.float32)}
        return dict(zip(OUTPUTS, self.session.run(list(OUTPUTS), feeds)))


def onnx_source(model: OnnxModel,
                device: torch.device | str = "cpu") -> Callable[[dict[str, Any]], dict[str, Any]]:
    """Source (fastposecnn.inference.infer) running OnnxModel `model`: batch -> the raw-output
    dict of network_source(..., full_resolution=False), torch tensors on `device`."""
    dev = torch.device(device)

    def source(batch: dict[str, Any]) -> dict[str, Any]:
        images = batch["images"].detach().to("cpu", torch.float32).numpy()
        out = {name: torch.from_numpy(value).to(dev) for name, value in model.run(images, batch["K"]).items()}
        out["stride"] = STRIDE
        return out

    return source
