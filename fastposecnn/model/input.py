"""Network input: uint8 RGB images -> ImageNet-normalised float tensors."""

import numpy as np
import torch

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def images_to_tensor(images_rgb, device="cpu"):
    """(B, H, W, 3) uint8 RGB (array or list of same-size arrays) -> (B, 3, H, W) float32 tensor,
    (x / 255 - mean) / std per channel, on `device`."""
    arr = np.ascontiguousarray(np.stack(list(images_rgb)) if isinstance(images_rgb, (list, tuple))
                               else images_rgb)
    x = torch.from_numpy(arr).to(device).permute(0, 3, 1, 2).float().div_(255.0)
    mean = torch.tensor(IMAGENET_MEAN, device=x.device).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD, device=x.device).view(1, 3, 1, 1)
    return (x - mean) / std
