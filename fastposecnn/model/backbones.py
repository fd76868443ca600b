"""Encoders by name, and loading torchvision ImageNet weights into them.

    build_encoder("resnet18" | "resnet34" | "mobilenet_v2") -> encoder (random init)
    load_backbone_file(encoder, "imagenet" | PATH) -> {"file", "sha256"} of what was loaded

Every encoder keeps torchvision's parameter names, so a torchvision state dict loads strictly
(its classifier dropped). "imagenet" is the ImageNet file that a package installed by the set-up
ships (fastposecnn.model.pretrained); a torchvision-style file name `<arch>-<hex>.pth` must
match the sha256 prefix it carries, as torch.hub checks it.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping
from typing import Any
import re

import torch
from torch import nn

from nocs.errors import DataError
from fastposecnn.model.mobilenet import MobileNetV2Encoder
from fastposecnn.model.pretrained import packaged_weights
from fastposecnn.model.resnet import ResNetEncoder
from fastposecnn.torch_files import load_torch_bytes, read_file_bytes
from nocs.type_aliases import StrPath

ENCODERS = {"resnet18": lambda: ResNetEncoder("resnet18"), "resnet34": lambda: ResNetEncoder("resnet34"),
            "mobilenet_v2": MobileNetV2Encoder}
_HASH_IN_NAME = re.compile(r"-([0-9a-f]{8,64})\.pth?$")


def build_encoder(name: str) -> nn.Module:
    """Encoder `name` (ENCODERS) with random weights."""
    if name not in ENCODERS:
        raise ValueError(f"unknown backbone {name!r} (known: {', '.join(ENCODERS)})")
    return ENCODERS[name]()


def file_sha256(path: StrPath) -> str:
    """Hex sha256 of the file at `path`."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def load_torchvision_weights(encoder: nn.Module, state_dict: Mapping[str, Any], path: StrPath = "<state dict>") -> None:
    """Load a torchvision state dict of the encoder's architecture into `encoder` (strict; the
    classifier's keys dropped; a `module.` prefix or a {"state_dict": ...} wrapper accepted)."""
    if isinstance(state_dict, dict) and isinstance(state_dict.get("state_dict"), dict):
        state_dict = state_dict["state_dict"]
    if not isinstance(state_dict, dict):
        raise DataError(path, "backbone weights must be a state dict (name -> tensor)")
    sd = {k[len("module."):] if k.startswith("module.") else k: v for k, v in state_dict.items()}
    sd = {k: v for k, v in sd.items() if not k.startswith(encoder.head_prefix)}
    own = encoder.state_dict()
    missing = sorted(set(own) - set(sd))
    unexpected = sorted(set(sd) - set(own))
    if missing or unexpected:
        parts = []
        if missing:
            parts.append(f"{len(missing)} missing key(s) (first {missing[0]})")
        if unexpected:
            parts.append(f"{len(unexpected)} unexpected key(s) (first {unexpected[0]})")
        raise DataError(path, f"not a torchvision {encoder.name} state dict: " + ", ".join(parts))
    for k, v in sd.items():
        if not torch.is_tensor(v) or tuple(v.shape) != tuple(own[k].shape):
            shape = tuple(v.shape) if torch.is_tensor(v) else type(v).__name__
            raise DataError(path, f"{k} has shape {shape}, {encoder.name} needs {tuple(own[k].shape)}")
    encoder.load_state_dict(sd, strict=True)


def read_weights_file(path: StrPath, expected_sha256: str | None = None) -> tuple[Any, str]:
    """torch-load a weights file (weights only) after checking its hash -> (object, sha256 hex).

    expected_sha256: the full hash it must have; else a `-<hex>.pth` name must match its prefix."""
    data = read_file_bytes(path, "weights file")
    sha = hashlib.sha256(data).hexdigest()
    named = _HASH_IN_NAME.search(os.path.basename(path))
    if expected_sha256 is not None and sha != expected_sha256:
        raise DataError(path, f"sha256 {sha[:16]}... is not the expected {expected_sha256[:16]}...")
    if named and not sha.startswith(named.group(1)):
        raise DataError(path, f"sha256 {sha[:16]}... does not match the {named.group(1)} in its name")
    return load_torch_bytes(data, path, "weights file"), sha


def _resolve(source: StrPath, backbone: str) -> tuple[StrPath, str | None]:
    """(path, expected sha256 or None) of a weights source: "imagenet" or a path."""
    return packaged_weights(backbone) if source == "imagenet" else (source, None)


def load_backbone_file(encoder: nn.Module, source: StrPath) -> dict[str, str]:
    """Load `source` ("imagenet": the packaged ImageNet file of the encoder's architecture; or a
    path) into `encoder` -> {"file": its base name, "sha256": hex}."""
    path, expected = _resolve(source, encoder.name)
    sd, sha = read_weights_file(path, expected)
    load_torchvision_weights(encoder, sd, path)
    return {"file": os.path.basename(path), "sha256": sha}


def imagenet_classifier(backbone: str = "mobilenet_v2", source: StrPath = "imagenet") -> nn.Module:
    """The encoder with its ImageNet head, loaded from `source` (read once) -> eval-mode module
    mapping (B, 3, H, W) ImageNet-normalised images to (B, 1000) logits."""
    encoder = build_encoder(backbone)
    path, expected = _resolve(source, backbone)
    sd, _ = read_weights_file(path, expected)
    load_torchvision_weights(encoder, sd, path)
    prefix = encoder.head_prefix
    weight = sd.get(f"{prefix}1.weight", sd.get(f"{prefix}weight"))
    bias = sd.get(f"{prefix}1.bias", sd.get(f"{prefix}bias"))
    if weight is None or bias is None:
        raise DataError(path, "has no ImageNet classifier weights")
    head = nn.Linear(weight.shape[1], weight.shape[0])
    head.load_state_dict({"weight": weight, "bias": bias})
    return _Classifier(encoder, head).eval()


class _Classifier(nn.Module):
    def __init__(self, encoder: nn.Module, head: nn.Module) -> None:
        super().__init__()
        self.encoder, self.head = encoder, head

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        feats = self.encoder(images)[-1]
        return self.head(torch.flatten(nn.functional.adaptive_avg_pool2d(feats, 1), 1))
