"""The packaged ImageNet MobileNetV2 weights are torchvision's real ones, and are checked."""

import shutil

import cv2
import numpy as np
import pytest
import skimage.data
import torch

from nocs.errors import DataError
from fastposecnn.model import FastPoseCNN, MobileNetV2Encoder, build_model, load_backbone_file
from fastposecnn.model.backbones import imagenet_classifier
from fastposecnn.model.pretrained import packaged_weights
from fastposecnn.preprocess import network_input

# ImageNet class ids
EGYPTIAN_CAT, TIGER_CAT, TABBY, ESPRESSO, CUP, COFFEE_MUG = 285, 282, 281, 967, 968, 504


def center_crop(rgb, side=224):
    """Shorter side to 256, centre crop of `side` (ImageNet evaluation preprocessing)."""
    h, w = rgb.shape[:2]
    s = 256 / min(h, w)
    rgb = cv2.resize(rgb, (round(w * s), round(h * s)), interpolation=cv2.INTER_AREA)
    h, w = rgb.shape[:2]
    y, x = (h - side) // 2, (w - side) // 2
    return rgb[y:y + side, x:x + side]


@pytest.fixture(scope="module")
def classifier():
    torch.manual_seed(0)
    return imagenet_classifier("mobilenet_v2")


@pytest.mark.parametrize("photo, accepted", [("chelsea", {EGYPTIAN_CAT, TIGER_CAT, TABBY}),
                                             ("coffee", {ESPRESSO, CUP, COFFEE_MUG})])
def test_packaged_weights_classify_real_photos(classifier, photo, accepted):
    rgb = center_crop(getattr(skimage.data, photo)())
    with torch.no_grad():
        probs = classifier(network_input(rgb[None])).softmax(1)[0]
    top = int(probs.argmax())
    assert top in accepted and float(probs[top]) > 0.5, (photo, top, float(probs[top]))


def test_random_weights_do_not_classify(classifier):
    """Control: the same network with its encoder at random init does not find the cat."""
    classifier = imagenet_classifier("mobilenet_v2")
    classifier.encoder.load_state_dict(MobileNetV2Encoder().state_dict())
    with torch.no_grad():
        top = int(classifier(network_input(center_crop(skimage.data.chelsea())[None])).argmax())
    assert top not in {EGYPTIAN_CAT, TIGER_CAT, TABBY}


def test_imagenet_start_is_recorded_with_its_hash():
    model = build_model({"backbone": "mobilenet_v2"}, "imagenet")
    path, sha = packaged_weights("mobilenet_v2")
    assert model.backbone_start == {"file": "mobilenet_v2-b0353104.pth", "sha256": sha}
    sd = torch.load(path, weights_only=True)
    assert torch.equal(model.encoder.features[5].conv[1][0].weight, sd["features.5.conv.1.0.weight"])


def test_a_file_with_another_hash_is_refused(tmp_path):
    path, _ = packaged_weights("mobilenet_v2")
    sd = torch.load(path, weights_only=True)
    sd["features.0.0.weight"] = sd["features.0.0.weight"] + 1e-3
    forged = tmp_path / "mobilenet_v2-b0353104.pth"           # torchvision's name, other bytes
    torch.save(sd, forged)
    with pytest.raises(DataError, match="does not match the b0353104"):
        load_backbone_file(MobileNetV2Encoder(), str(forged))
    renamed = tmp_path / "mnv2.pth"                           # no hash in the name: loads
    shutil.copy(path, renamed)
    assert load_backbone_file(MobileNetV2Encoder(), str(renamed))["sha256"].startswith("b0353104")


def test_resnet_weights_into_mobilenet_are_refused(tmp_path):
    from fastposecnn.model import ResNetEncoder
    path = tmp_path / "r18.pth"
    torch.save(ResNetEncoder("resnet18").state_dict(), path)
    with pytest.raises(DataError, match="not a torchvision mobilenet_v2 state dict"):
        load_backbone_file(MobileNetV2Encoder(), str(path))


def test_mobilenet_taps_strides_and_channels():
    feats = MobileNetV2Encoder()(torch.zeros(1, 3, 64, 96))
    assert [tuple(f.shape[1:]) for f in feats] == [(24, 16, 24), (32, 8, 12), (96, 4, 6), (1280, 2, 3)]


def test_canonical_depth_follows_the_focal_length():
    """The same pixels seen with a focal length twice as long: the object is twice as far."""
    torch.manual_seed(0)
    model = FastPoseCNN(backbone="mobilenet_v2", depth="canonical", canonical_focal_px=150.0).eval()
    x = torch.randn(1, 3, 64, 96)
    K = torch.tensor([[150.0, 0, 47.5], [0, 150.0, 31.5], [0, 0, 1]])
    with torch.no_grad():
        a = model(x, K=K)["log_z"]
        b = model(x, K=K * torch.tensor([[2.0], [2.0], [1.0]]))["log_z"]
    np.testing.assert_allclose((b - a).numpy(), np.log(2.0), atol=1e-5)
    with pytest.raises(ValueError, match="needs the intrinsics"):
        model(x)
    metric = FastPoseCNN(backbone="mobilenet_v2").eval()
    metric.load_state_dict(model.state_dict())
    with torch.no_grad():
        assert torch.equal(metric(x)["log_z"], metric(x, K=2 * K)["log_z"])
