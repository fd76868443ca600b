"""FastPoseCNN network: ResNet encoder (torchvision names), thin FPN decoders, heads."""

from fastposecnn.model.fastposecnn import (DEFAULT_CONFIG, OUTPUT_NAMES, FastPoseCNN, build_model,
                                          model_config, output_channels)
from fastposecnn.model.resnet import ResNetEncoder, load_torchvision_file, load_torchvision_weights
from fastposecnn.model.fuse import fuse_batchnorm, prepare_for_inference
from fastposecnn.model.input import IMAGENET_MEAN, IMAGENET_STD, images_to_tensor

__all__ = ["DEFAULT_CONFIG", "OUTPUT_NAMES", "FastPoseCNN", "build_model", "model_config", "output_channels",
           "ResNetEncoder", "load_torchvision_file", "load_torchvision_weights",
           "fuse_batchnorm", "prepare_for_inference", "IMAGENET_MEAN", "IMAGENET_STD", "images_to_tensor"]
