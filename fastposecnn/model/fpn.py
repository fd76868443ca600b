"""A thin FPN decoder: one per output group, so the four decoders share nothing but the encoder.

Design (for CPU speed): pyramid channels P (default 64) instead of the original 256,
segmentation channels S (default 32) instead of 128; each pyramid level is smoothed by one
3x3 conv (depthwise-separable by default) + BN + ReLU at its own resolution, and the levels are
merged by addition coarse to fine (out = smooth(P_i) + up2(out)), so that upsampling runs on
the smaller maps instead of every level being upsampled to stride 4. The output stays at
stride 4; the heads upsample once, after their 1x1 convs.

Each level is upsampled to the size of the next finer one; where every map is exactly twice
the next coarser (inputs padded to a multiple of the coarsest stride, `exact_halves`), by a
constant factor 2 instead: the same numbers, and an ONNX export whose Resize ops have constant
scales (ONNX Runtime then keeps them in its blocked NCHWc layout and computes no shapes).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch.nn.functional as F
from torch import nn
import torch

COARSEST_STRIDE = 32       # of the encoder maps the decoder reads (strides 4, 8, 16, 32)


class ConvBNReLU(nn.Sequential):
    """3x3 conv (or depthwise 3x3 + pointwise 1x1 when `separable`) + BatchNorm + ReLU."""

    def __init__(self, in_ch: int, out_ch: int, separable: bool = False) -> None:
        if separable:
            layers = [nn.Conv2d(in_ch, in_ch, 3, 1, 1, groups=in_ch, bias=False),
                      nn.Conv2d(in_ch, out_ch, 1, bias=False)]
        else:
            layers = [nn.Conv2d(in_ch, out_ch, 3, 1, 1, bias=False)]
        super().__init__(*layers, nn.BatchNorm2d(out_ch), nn.ReLU(inplace=True))


class FPNDecoder(nn.Module):
    """Feature pyramid decoder.

    forward: encoder maps [(B, c_i, H/s_i, W/s_i)] for strides (4, 8, 16, 32) ->
    (B, segmentation_channels, H/4, W/4). exact_halves: the maps are always exactly halves of
    the next finer one (H and W multiples of 32), so levels upsample by factor 2.
    """

    def __init__(self, in_channels: Sequence[int], pyramid_channels: int = 64, segmentation_channels: int = 32,
                 dropout: float = 0.2, separable: bool = False, exact_halves: bool = False) -> None:
        super().__init__()
        self.exact_halves = bool(exact_halves)
        self.lateral = nn.ModuleList(nn.Conv2d(c, pyramid_channels, 1) for c in in_channels)
        self.smooth = nn.ModuleList(ConvBNReLU(pyramid_channels, segmentation_channels, separable)
                                    for _ in in_channels)
        self.dropout = nn.Dropout2d(dropout) if dropout > 0 else nn.Identity()
        self.out_channels = segmentation_channels

    def upsample(self, x: torch.Tensor, like: torch.Tensor, mode: str) -> torch.Tensor:
        """x (B, c, h, w) -> (B, c, H, W), the size of map `like`, by `mode` (nearest | bilinear)."""
        corners = {} if mode == "nearest" else {"align_corners": False}
        if self.exact_halves:
            return F.interpolate(x, scale_factor=2, mode=mode, **corners)
        return F.interpolate(x, size=like.shape[-2:], mode=mode, **corners)

    def forward(self, feats: Sequence[torch.Tensor]) -> torch.Tensor:
        p = self.lateral[-1](feats[-1])
        pyramid = [p]
        for i in range(len(feats) - 2, -1, -1):
            p = self.lateral[i](feats[i]) + self.upsample(p, feats[i], "nearest")
            pyramid.insert(0, p)
        out = self.smooth[-1](pyramid[-1])
        for i in range(len(pyramid) - 2, -1, -1):
            out = self.smooth[i](pyramid[i]) + self.upsample(out, pyramid[i], "bilinear")
        return self.dropout(out)
