"""The FastPoseCNN network: shared ResNet encoder, four decoupled FPN decoders, 1x1 heads.

`FastPoseCNN(config)(images)` with images (B, 3, H, W) ImageNet-normalised float, any H, W
(padded inside to a multiple of 32 and cropped back) -> dict of raw dense outputs at H x W:
  "mask" (B, C, H, W) class logits, "quaternion" (B, 4K, H, W) (w, x, y, z) per class,
  "xy" (B, 2K, H, W) direction (du, dv) to the projected centroid, "z" (B, K, H, W) log t_z
  (log metres), "scales" (B, 3K, H, W) metric box size in metres;
C classes incl. background, K = C - 1; class k in 1..K uses channels [n(k-1), nk) of a head.
"""

import copy

import torch
import torch.nn.functional as F
from torch import nn

from nocs import categories
from fastposecnn.model.fpn import FPNDecoder
from fastposecnn.model.resnet import ResNetEncoder, load_torchvision_file

DEFAULT_CONFIG = {
    "backbone": "resnet18",
    "num_classes": categories.NUM_CLASSES_WITH_BG,
    "pyramid_channels": 64,
    "segmentation_channels": 32,
    "separable": True,
    "dropout": 0.2,
    "pad_multiple": 32,
}

# decoder name -> [(output name, channels per object class or "C" for all classes)]
DECODERS = {
    "mask": (("mask", None),),
    "rotation": (("quaternion", 4),),
    "translation": (("xy", 2), ("z", 1)),
    "size": (("scales", 3),),
}
OUTPUT_NAMES = ("mask", "quaternion", "xy", "z", "scales")


def model_config(overrides=None):
    """DEFAULT_CONFIG updated by `overrides` (unknown keys raise KeyError)."""
    cfg = copy.deepcopy(DEFAULT_CONFIG)
    for k, v in (overrides or {}).items():
        if k not in cfg:
            raise KeyError(f"unknown model config key {k!r} (known: {', '.join(cfg)})")
        cfg[k] = v
    return cfg


def output_channels(num_classes):
    """{output name: channels} for C = num_classes (incl. background)."""
    k = num_classes - 1
    return {name: (num_classes if per is None else per * k)
            for heads in DECODERS.values() for name, per in heads}


def build_model(config=None, backbone_weights=None):
    """FastPoseCNN from a config (keys of DEFAULT_CONFIG); `backbone_weights` is an optional
    path to a torchvision ResNet state dict (e.g. resnet18-f37072fd.pth) loaded into the encoder."""
    model = FastPoseCNN(config)
    if backbone_weights:
        load_torchvision_file(model.encoder, backbone_weights)
    return model


class FastPoseCNN(nn.Module):
    """Encoder + four decoders + heads; `config` as DEFAULT_CONFIG (kept in `self.config`)."""

    def __init__(self, config=None):
        super().__init__()
        self.config = model_config(config)
        cfg = self.config
        self.encoder = ResNetEncoder(cfg["backbone"])
        channels = output_channels(cfg["num_classes"])
        self.decoders = nn.ModuleDict()
        self.heads = nn.ModuleDict()
        for name, outs in DECODERS.items():
            self.decoders[name] = FPNDecoder(self.encoder.out_channels, cfg["pyramid_channels"],
                                             cfg["segmentation_channels"], cfg["dropout"],
                                             cfg["separable"])
            n_out = sum(channels[o] for o, _ in outs)
            self.heads[name] = nn.Conv2d(cfg["segmentation_channels"], n_out, 1)
        self._split = [(o, channels[o]) for outs in DECODERS.values() for o, _ in outs]

    def pad(self, images):
        """(B, 3, H, W) -> zero-padded (right, bottom) to multiples of pad_multiple."""
        m = self.config["pad_multiple"]
        h, w = images.shape[-2:]
        ph, pw = (-h) % m, (-w) % m
        return F.pad(images, (0, pw, 0, ph)) if ph or pw else images

    def decode(self, feats, height, width, full_resolution=True):
        """Encoder maps -> raw outputs dict cropped to height x width (see module docstring).

        With full_resolution=False only "mask" is upsampled to height x width; the other maps
        stay at stride 4 of the padded input (B, n, ceil(H/32)*8, ceil(W/32)*8) and the dict
        gets "stride": 4, for post-processing that samples them only where it needs them
        (fastposecnn.postprocess.class_compression reads both forms; same numbers).
        """
        low = torch.cat([self.heads[n](self.decoders[n](feats)) for n in DECODERS], dim=1)
        size = (feats[0].shape[-2] * 4, feats[0].shape[-1] * 4)
        out, start = {}, 0
        if full_resolution:
            full = F.interpolate(low, size=size, mode="bilinear", align_corners=False)
            full = full[:, :, :height, :width]
            for name, n in self._split:
                out[name] = full[:, start:start + n]
                start += n
            return out
        for name, n in self._split:
            part = low[:, start:start + n]
            if name == "mask":
                part = F.interpolate(part, size=size, mode="bilinear",
                                     align_corners=False)[:, :, :height, :width]
            out[name] = part
            start += n
        out["stride"] = 4
        return out

    def forward(self, images, full_resolution=True):
        """(B, 3, H, W) normalised images -> raw outputs dict (see `decode`)."""
        h, w = images.shape[-2:]
        return self.decode(self.encoder(self.pad(images)), h, w, full_resolution)
