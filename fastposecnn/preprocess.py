"""The one preprocessing path of training and inference: resize, then normalise on the device.

Views are resized with nocs.resize (the project's one resize rule: `resize_image`, masks
`resize_nearest`) and batched as uint8 RGB; `network_input` turns such a batch into the
network's ImageNet-normalised float input, on whatever device it runs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from nocs.type_aliases import Array

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def network_input(images: torch.Tensor | Array | Sequence[Array], device: torch.device | str = "cpu") -> torch.Tensor:
    """(B, H, W, 3) uint8 RGB (tensor, array, or list of same-size arrays) -> (B, 3, H, W)
    float32 on `device`: (x / 255 - mean) / std per channel (ImageNet statistics)."""
    if isinstance(images, (list, tuple)):
        images = np.stack(images)
    x = torch.as_tensor(images).to(device, non_blocking=True)
    x = x.permute(0, 3, 1, 2).float().div_(255.0)
    mean = torch.tensor(IMAGENET_MEAN, device=x.device).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD, device=x.device).view(1, 3, 1, 1)
    return (x - mean) / std
