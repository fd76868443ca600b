"""The FastPoseCNN network: shared encoder, four decoupled FPN decoders, 1x1 heads (and, with
`nocs_head`, a fifth decoder for the NOCS map, NOCS's coordinates per pixel, sigmoid to [0, 1]).

`FastPoseCNN(**kwargs)(images, K=K)` with images (B, 3, H, W) ImageNet-normalised float, any H, W
(padded inside to a multiple of `pad_multiple` and cropped back), and K (B, 3, 3) their
intrinsics -> dict of raw dense outputs in the layout of fastposecnn.model.outputs (the one
raw-output contract).

Depth (`depth`): "metric" heads predict log t_z directly (one camera learnt: wrong at another
focal length); "canonical" heads predict the depth the object would have in a virtual camera of
focal length `canonical_focal_px` at the network's input, log(t_z f_c / f), and the forward
adds log(f / f_c) of each image (f = sqrt(fx fy)), so `log_z` is always log metres and the
network needs only what it sees in pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from fastposecnn.config import MODEL
from fastposecnn.model import outputs as contract
from fastposecnn.model.fpn import COARSEST_STRIDE, FPNDecoder
from fastposecnn.model.backbones import build_encoder, load_backbone_file
from nocs.type_aliases import StrPath

HEAD_STRIDE = 4


class FastPoseCNN(nn.Module):
    """Encoder + one decoder and 1x1 head per decoder of the contract.

    backbone: 'resnet18' | 'resnet34' | 'mobilenet_v2'; num_classes: C incl. background; pyramid_channels /
    segmentation_channels: FPN widths (the paper: 256 / 128); separable: depthwise-separable 3x3
    convs in the decoders; dropout: Dropout2d before the heads; pad_multiple: input padding.
    Defaults: fastposecnn.config.MODEL. The keyword arguments are kept in `self.config`
    (checkpoints store them).
    """

    def __init__(self, *, backbone: str = MODEL["backbone"], num_classes: int = MODEL["num_classes"],
                 pyramid_channels: int = MODEL["pyramid_channels"],
                 segmentation_channels: int = MODEL["segmentation_channels"], separable: bool = MODEL["separable"],
                 dropout: float = MODEL["dropout"], pad_multiple: int = MODEL["pad_multiple"],
                 depth: str = MODEL["depth"], canonical_focal_px: float = MODEL["canonical_focal_px"],
                 nocs_head: bool = MODEL["nocs_head"]) -> None:
        super().__init__()
        self.config = {"backbone": backbone, "num_classes": int(num_classes),
                       "pyramid_channels": int(pyramid_channels),
                       "segmentation_channels": int(segmentation_channels),
                       "separable": bool(separable), "dropout": float(dropout),
                       "pad_multiple": int(pad_multiple), "depth": str(depth),
                       "canonical_focal_px": float(canonical_focal_px), "nocs_head": bool(nocs_head)}
        if depth not in ("metric", "canonical"):
            raise ValueError(f"depth must be 'metric' or 'canonical', not {depth!r}")
        self.num_classes = int(num_classes)
        self.pad_multiple = int(pad_multiple)
        self.fields = contract.model_fields(bool(nocs_head))
        self.encoder = build_encoder(backbone)
        self.decoders = nn.ModuleDict()
        self.heads = nn.ModuleDict()
        for name in contract.decoders_for(self.fields):
            self.decoders[name] = FPNDecoder(self.encoder.out_channels, pyramid_channels,
                                             segmentation_channels, dropout, separable,
                                             exact_halves=self.pad_multiple % COARSEST_STRIDE == 0)
            width = sum(contract.channels(f, self.num_classes) for f in contract.decoder_fields(name))
            self.heads[name] = nn.Conv2d(segmentation_channels, width, 1)

    def pad(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) -> zero-padded (right, bottom) to multiples of pad_multiple."""
        m = self.pad_multiple
        h, w = images.shape[-2:]
        # ceil(h / m) * m - h (= (-h) % m), a form in which torch.export proves each encoder map
        # exactly half the next finer one, for a dynamic-size export with constant-scale Resizes
        ph, pw = (h + m - 1) // m * m - h, (w + m - 1) // m * m - w
        return F.pad(images, (0, pw, 0, ph)) if ph or pw else images

    def heads_forward(self, feats: list[torch.Tensor], names: Sequence[str]) -> dict[str, torch.Tensor]:
        """Encoder maps -> {field: (B, channels, H', W')} at the heads' stride, for `names`."""
        missing = [n for n in names if n in contract.BY_NAME and n not in self.fields]
        if missing:
            raise KeyError(f"output field(s) {', '.join(map(repr, missing))}: this model has no such head "
                           f"(it makes {', '.join(self.fields)})")
        out = {}
        for decoder in contract.decoders_for(names):
            low = self.heads[decoder](self.decoders[decoder](feats))
            start = 0
            for field in contract.decoder_fields(decoder):
                n = contract.channels(field, self.num_classes)
                if field in names:
                    value = low[:, start:start + n]
                    out[field] = torch.sigmoid(value) if field in contract.SIGMOID_FIELDS else value
                start += n
        return out

    def depth_offset(self, K: torch.Tensor | None, batch: int) -> torch.Tensor | None:
        """(B, 1, 1, 1) log(f / f_c) to add to the canonical head (zeros for metric depth)."""
        if self.config["depth"] == "metric":
            return None
        if K is None:
            raise ValueError("a canonical-depth FastPoseCNN needs the intrinsics K (B, 3, 3)")
        K = torch.as_tensor(K, dtype=torch.float32)
        K = K.expand(batch, 3, 3) if K.ndim == 2 else K
        focal = torch.sqrt(K[:, 0, 0] * K[:, 1, 1])
        return torch.log(focal / self.config["canonical_focal_px"]).view(-1, 1, 1, 1)

    def forward(self, images: torch.Tensor, outputs: Sequence[str] | None = None, full_resolution: bool = True,
                K: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """(B, 3, H, W) normalised images (+ K (B, 3, 3) or (3, 3) intrinsics at this size, needed
        for canonical depth) -> raw outputs dict of the fields `outputs` (None: all of the model's
        `fields`; only their decoders run).

        full_resolution=True: every map at H x W. False: the stride form ("mask" at H x W, the
        pose fields at stride 4 of the padded input, outputs["stride"] = 4) for code that samples
        the maps only where it needs them (model.outputs.sample_pixels; same numbers).
        """
        h, w = images.shape[-2:]
        feats = self.encoder(self.pad(images))
        low = self.heads_forward(feats, self.fields if outputs is None else tuple(outputs))
        if "log_z" in low:
            offset = self.depth_offset(K, images.shape[0])
            if offset is not None:
                low["log_z"] = low["log_z"] + offset.to(low["log_z"])
        out = {}
        for name, value in low.items():
            if full_resolution or name == "mask":    # a constant factor: a constant-scale ONNX Resize
                value = F.interpolate(value, scale_factor=HEAD_STRIDE, mode="bilinear",
                                      align_corners=False)[:, :, :h, :w]
            out[name] = value
        if not full_resolution:
            out["stride"] = HEAD_STRIDE
        return out


def build_model(model_kwargs: dict[str, Any] | None = None, backbone_weights: StrPath | None = None) -> FastPoseCNN:
    """FastPoseCNN(**model_kwargs). backbone_weights: None (random), "imagenet" (the packaged
    file) or a path to a torchvision state dict of the backbone (e.g. resnet18-f37072fd.pth);
    `model.backbone_start` records what the encoder started from (None or {"file", "sha256"})."""
    model = FastPoseCNN(**(model_kwargs or {}))
    model.backbone_start = load_backbone_file(model.encoder, backbone_weights) if backbone_weights else None
    return model
