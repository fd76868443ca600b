"""MobileNetV2 encoder with torchvision's parameter names (so its ImageNet state dict loads).

The trunk is torchvision's `features` (19 blocks, width 1.0). The encoder returns the maps after
blocks 3, 6, 13 and 18: strides 4, 8, 16, 32 with 24, 32, 96 and 1280 channels. The ImageNet
classifier (`classifier.1`, 1280 -> 1000) is not part of the encoder (fastposecnn.model.pretrained
builds it for checking a weights file).
"""

from __future__ import annotations

from torch import nn
import torch

# (expansion t, output channels c, repeats n, first stride s) of the inverted residual stages
STAGES = ((1, 16, 1, 1), (6, 24, 2, 2), (6, 32, 3, 2), (6, 64, 4, 2), (6, 96, 3, 1),
          (6, 160, 3, 2), (6, 320, 1, 1))
STEM_CHANNELS = 32
LAST_CHANNELS = 1280
TAPS = (3, 6, 13, 18)            # indices into `features` whose outputs the decoders read


class ConvBNReLU6(nn.Sequential):
    """k x k conv (groups for depthwise) + BatchNorm + ReLU6; torchvision's names 0, 1, 2."""

    def __init__(self, in_ch: int, out_ch: int, kernel: int = 3, stride: int = 1, groups: int = 1) -> None:
        super().__init__(nn.Conv2d(in_ch, out_ch, kernel, stride, (kernel - 1) // 2, groups=groups,
                                   bias=False),
                         nn.BatchNorm2d(out_ch), nn.ReLU6(inplace=True))


class InvertedResidual(nn.Module):
    """1x1 expansion (t > 1), 3x3 depthwise at `stride`, linear 1x1 projection, residual when the
    shape is kept (torchvision's `conv` Sequential)."""

    def __init__(self, in_ch: int, out_ch: int, stride: int, expansion: int) -> None:
        super().__init__()
        hidden = int(round(in_ch * expansion))
        self.use_residual = stride == 1 and in_ch == out_ch
        layers = [ConvBNReLU6(in_ch, hidden, kernel=1)] if expansion != 1 else []
        layers += [ConvBNReLU6(hidden, hidden, stride=stride, groups=hidden),
                   nn.Conv2d(hidden, out_ch, 1, bias=False), nn.BatchNorm2d(out_ch)]
        self.conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv(x) if self.use_residual else self.conv(x)


class MobileNetV2Encoder(nn.Module):
    """MobileNetV2 trunk without the classifier.

    forward: (B, 3, H, W), H and W multiples of 32 -> list of 4 maps (B, 24, H/4, W/4),
    (B, 32, H/8, W/8), (B, 96, H/16, W/16), (B, 1280, H/32, W/32).
    """

    name = "mobilenet_v2"
    head_prefix = "classifier."

    def __init__(self) -> None:
        super().__init__()
        blocks = [ConvBNReLU6(3, STEM_CHANNELS, stride=2)]
        in_ch = STEM_CHANNELS
        for expansion, out_ch, repeats, stride in STAGES:
            for i in range(repeats):
                blocks.append(InvertedResidual(in_ch, out_ch, stride if i == 0 else 1, expansion))
                in_ch = out_ch
        blocks.append(ConvBNReLU6(in_ch, LAST_CHANNELS, kernel=1))
        self.features = nn.Sequential(*blocks)
        self.out_channels = tuple(self._channels(i) for i in TAPS)
        self.out_strides = (4, 8, 16, 32)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out")

    def _channels(self, index: int) -> int:
        block = self.features[index]
        return block[1].num_features if isinstance(block, ConvBNReLU6) else block.conv[-1].num_features

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        feats = []
        for i, block in enumerate(self.features):
            x = block(x)
            if i in TAPS:
                feats.append(x)
        return feats
