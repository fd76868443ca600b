"""Inference preparation: BatchNorm folded into the preceding convolutions, channels_last."""

from __future__ import annotations

import copy

import torch
from torch import nn

from fastposecnn.model.resnet import BasicBlock, ResNetEncoder


def fold_batchnorm(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> None:
    """Fold an eval-mode BatchNorm2d into the Conv2d before it, in place (conv gets a bias)."""
    with torch.no_grad():
        scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
        conv.weight.mul_(scale.view(-1, 1, 1, 1))
        bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
        new_bias = (bias - bn.running_mean) * scale + bn.bias
        conv.bias = nn.Parameter(new_bias)


def fuse_batchnorm(model: nn.Module, inplace: bool = False) -> nn.Module:
    """Return a copy of `model` (a FastPoseCNN, eval mode) with every BatchNorm folded away
    (`model` itself, changed, when inplace).

    The result computes the same outputs (to float rounding) and is for inference only: its
    parameter names differ from the original, so save checkpoints from the original.
    """
    fused = (model if inplace else copy.deepcopy(model)).eval()
    for m in list(fused.modules()):
        if isinstance(m, (ResNetEncoder, BasicBlock)):
            fold_batchnorm(m.conv1, m.bn1)
            m.bn1 = nn.Identity()
        if isinstance(m, BasicBlock):
            fold_batchnorm(m.conv2, m.bn2)
            m.bn2 = nn.Identity()
        if isinstance(m, nn.Sequential):      # conv -> BN pairs: decoders, downsample, MobileNetV2
            for i in range(1, len(m)):
                if isinstance(m[i], nn.BatchNorm2d) and isinstance(m[i - 1], nn.Conv2d):
                    fold_batchnorm(m[i - 1], m[i])
                    m[i] = nn.Identity()
    return fused


def prepare_for_inference(model: nn.Module, fuse: bool = True, channels_last: bool = True,
                          inplace: bool = False) -> nn.Module:
    """Eval-mode copy of `model` (`model` itself, changed, when inplace: a model loaded for
    inference only) for fast inference: BatchNorm folded, channels_last weights."""
    out = (model if inplace else copy.deepcopy(model)).eval()
    if fuse:
        fuse_batchnorm(out, inplace=True)
    if channels_last:
        out = out.to(memory_format=torch.channels_last)
    return out
