"""A thin FPN decoder: one per output group, so the four decoders share nothing but the encoder.

Design (for CPU speed): pyramid channels P (default 64) instead of the original 256,
segmentation channels S (default 32) instead of 128; each pyramid level is smoothed by one
3x3 conv (depthwise-separable by default) + BN + ReLU at its own resolution, and the levels are
merged by addition coarse to fine (out = smooth(P_i) + up2(out)), so that upsampling runs on
the smaller maps instead of every level being upsampled to stride 4. The output stays at
stride 4; the heads upsample once, after their 1x1 convs.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch.nn.functional as F
from torch import nn
import torch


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
    (B, segmentation_channels, H/4, W/4).
    """

    def __init__(self, in_channels: Sequence[int], pyramid_channels: int = 64, segmentation_channels: int = 32,
                 dropout: float = 0.2, separable: bool = False) -> None:
        super().__init__()
        self.lateral = nn.ModuleList(nn.Conv2d(c, pyramid_channels, 1) for c in in_channels)
        self.smooth = nn.ModuleList(ConvBNReLU(pyramid_channels, segmentation_channels, separable)
                                    for _ in in_channels)
        self.dropout = nn.Dropout2d(dropout) if dropout > 0 else nn.Identity()
        self.out_channels = segmentation_channels

    def forward(self, feats: Sequence[torch.Tensor]) -> torch.Tensor:
        p = self.lateral[-1](feats[-1])
        pyramid = [p]
        for i in range(len(feats) - 2, -1, -1):
            p = self.lateral[i](feats[i]) + F.interpolate(p, size=feats[i].shape[-2:], mode="nearest")
            pyramid.insert(0, p)
        out = self.smooth[-1](pyramid[-1])
        for i in range(len(pyramid) - 2, -1, -1):
            out = self.smooth[i](pyramid[i]) + F.interpolate(out, size=pyramid[i].shape[-2:],
                                                             mode="bilinear", align_corners=False)
        return self.dropout(out)
