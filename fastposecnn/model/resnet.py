"""ResNet18/34 encoder with torchvision's parameter names (so its ImageNet state dict loads).

The encoder returns the feature maps at strides 4, 8, 16, 32 (after layer1..layer4); the stem's
stride-2 map is not used by the decoders. `out_channels` lists the channels of those maps.
"""

import torch
from torch import nn

from nocs.errors import DataError

LAYERS = {"resnet18": (2, 2, 2, 2), "resnet34": (3, 4, 6, 3)}
WIDTHS = (64, 128, 256, 512)


class BasicBlock(nn.Module):
    """Two 3x3 convs with a residual (torchvision names: conv1 bn1 conv2 bn2 downsample)."""

    def __init__(self, in_ch, out_ch, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_ch)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_ch)
        self.downsample = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride, bias=False),
                                            nn.BatchNorm2d(out_ch))

    def forward(self, x):
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNetEncoder(nn.Module):
    """ResNet18/34 trunk without the classifier.

    forward: (B, 3, H, W), H and W multiples of 32 -> list of 4 maps
    (B, 64, H/4, W/4), (B, 128, H/8, W/8), (B, 256, H/16, W/16), (B, 512, H/32, W/32).
    """

    def __init__(self, name="resnet18"):
        super().__init__()
        if name not in LAYERS:
            raise ValueError(f"unknown backbone {name!r} (known: {', '.join(LAYERS)})")
        self.name = name
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        in_ch = 64
        for i, (n_blocks, width) in enumerate(zip(LAYERS[name], WIDTHS)):
            stride = 1 if i == 0 else 2
            blocks = [BasicBlock(in_ch, width, stride)]
            blocks += [BasicBlock(width, width, 1) for _ in range(n_blocks - 1)]
            setattr(self, f"layer{i + 1}", nn.Sequential(*blocks))
            in_ch = width
        self.out_channels = WIDTHS
        self.out_strides = (4, 8, 16, 32)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x):
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        feats = []
        for layer in (self.layer1, self.layer2, self.layer3, self.layer4):
            x = layer(x)
            feats.append(x)
        return feats


def load_torchvision_weights(encoder, state_dict, path="<state dict>"):
    """Load a torchvision ResNet state dict into `encoder` (strict, the classifier `fc.*` dropped).

    Raises DataError(path, ...) naming missing/unexpected keys or a shape mismatch.
    """
    if isinstance(state_dict, dict) and "state_dict" in state_dict and not any(
            k.startswith("conv1") for k in state_dict):
        state_dict = state_dict["state_dict"]
    if not isinstance(state_dict, dict):
        raise DataError(path, "backbone weights must be a state dict (name -> tensor)")
    sd = {k[len("module."):] if k.startswith("module.") else k: v for k, v in state_dict.items()}
    sd = {k: v for k, v in sd.items() if not k.startswith("fc.")}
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
        if tuple(v.shape) != tuple(own[k].shape):
            raise DataError(path, f"{k} has shape {tuple(v.shape)}, {encoder.name} needs "
                                  f"{tuple(own[k].shape)}")
    encoder.load_state_dict(sd, strict=True)


def load_torchvision_file(encoder, path):
    """Read a torchvision ResNet weights file (e.g. resnet18-f37072fd.pth) into `encoder`."""
    try:
        sd = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise DataError(path, "file not found") from None
    except Exception as err:  # torch raises many types for a corrupt file
        raise DataError(path, f"unreadable weights file ({type(err).__name__})") from None
    load_torchvision_weights(encoder, sd, path)
