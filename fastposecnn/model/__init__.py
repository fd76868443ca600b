"""FastPoseCNN network: encoders with torchvision's names (ResNet, MobileNetV2), thin FPN
decoders, heads, and the raw-output contract (fastposecnn.model.outputs)."""

from fastposecnn.model.backbones import build_encoder, load_backbone_file, load_torchvision_weights
from fastposecnn.model.fastposecnn import FastPoseCNN, build_model
from fastposecnn.model.fuse import fuse_batchnorm, prepare_for_inference
from fastposecnn.model.mobilenet import MobileNetV2Encoder
from fastposecnn.model.resnet import ResNetEncoder

__all__ = ["FastPoseCNN", "build_model", "build_encoder", "ResNetEncoder", "MobileNetV2Encoder",
           "load_backbone_file", "load_torchvision_weights",
           "fuse_batchnorm", "prepare_for_inference"]
