import numpy as np
import pytest
import torch

from nocs import categories
from nocs.errors import DataError
from fastposecnn.model import (FastPoseCNN, ResNetEncoder, build_model, fuse_batchnorm,
                               load_torchvision_weights, prepare_for_inference)
from fastposecnn.model.outputs import sample_pixels
from fastposecnn.preprocess import network_input
from fastposecnn.postprocess import class_compression

TINY = {"pyramid_channels": 8, "segmentation_channels": 8}


def torchvision_resnet_shapes(blocks):
    """Key -> shape of torchvision.models.resnet18/34().state_dict(), written out independently."""
    shapes = {"conv1.weight": (64, 3, 7, 7)}

    def bn(prefix, c):
        for name in ("weight", "bias", "running_mean", "running_var"):
            shapes[f"{prefix}.{name}"] = (c,)
        shapes[f"{prefix}.num_batches_tracked"] = ()

    bn("bn1", 64)
    inplanes = 64
    for layer, (n, planes) in enumerate(zip(blocks, (64, 128, 256, 512)), start=1):
        for i in range(n):
            p = f"layer{layer}.{i}"
            cin = inplanes if i == 0 else planes
            shapes[f"{p}.conv1.weight"] = (planes, cin, 3, 3)
            bn(f"{p}.bn1", planes)
            shapes[f"{p}.conv2.weight"] = (planes, planes, 3, 3)
            bn(f"{p}.bn2", planes)
            if i == 0 and layer > 1:
                shapes[f"{p}.downsample.0.weight"] = (planes, cin, 1, 1)
                bn(f"{p}.downsample.1", planes)
        inplanes = planes
    shapes["fc.weight"] = (1000, 512)
    shapes["fc.bias"] = (1000,)
    return shapes


def _state_dict(shapes, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {k: (torch.tensor(7) if s == () else torch.rand(s, generator=g) + 0.5) for k, s in shapes.items()}


@pytest.mark.parametrize("name,blocks,n_keys", [("resnet18", (2, 2, 2, 2), 122),
                                                ("resnet34", (3, 4, 6, 3), 218)])
def test_torchvision_state_dict_loads_strict(name, blocks, n_keys, tmp_path):
    shapes = torchvision_resnet_shapes(blocks)
    assert len(shapes) == n_keys                 # torchvision's state dict sizes
    sd = _state_dict(shapes)
    enc = ResNetEncoder(name)
    load_torchvision_weights(enc, sd)
    own = enc.state_dict()
    assert set(own) == set(shapes) - {"fc.weight", "fc.bias"}
    for k in own:
        assert torch.equal(own[k], sd[k])
    path = tmp_path / f"{name}.pth"
    torch.save(sd, path)
    model = build_model({"backbone": name, **TINY}, backbone_weights=str(path))
    assert torch.equal(model.encoder.layer4[0].conv2.weight, sd["layer4.0.conv2.weight"])


def test_bad_backbone_weights_are_data_errors(tmp_path):
    shapes = torchvision_resnet_shapes((2, 2, 2, 2))
    enc = ResNetEncoder("resnet18")
    sd = _state_dict(shapes)
    del sd["layer2.0.downsample.0.weight"]
    with pytest.raises(DataError, match="missing key"):
        load_torchvision_weights(enc, sd, "w.pth")
    sd34 = _state_dict(torchvision_resnet_shapes((3, 4, 6, 3)))
    with pytest.raises(DataError, match="unexpected key"):
        load_torchvision_weights(enc, sd34, "w.pth")
    sd = _state_dict(shapes)
    sd["conv1.weight"] = torch.zeros(32, 3, 7, 7)
    with pytest.raises(DataError, match="conv1.weight has shape"):
        load_torchvision_weights(enc, sd, "w.pth")
    bad = tmp_path / "junk.pth"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(DataError, match="junk.pth: unreadable"):
        build_model(TINY, backbone_weights=str(bad))


def test_encoder_maps_and_channels():
    enc = ResNetEncoder("resnet34").eval()
    feats = enc(torch.zeros(1, 3, 64, 96))
    assert [f.shape[1] for f in feats] == list(enc.out_channels) == [64, 128, 256, 512]
    assert [f.shape[-2:] for f in feats] == [(16, 24), (8, 12), (4, 6), (2, 3)]
    assert len(enc.layer3) == 6


@pytest.mark.parametrize("H,W", [(40, 56), (64, 64)])
def test_outputs_at_input_resolution_with_per_class_channels(H, W):
    model = FastPoseCNN(**TINY).eval()
    C, K = categories.NUM_CLASSES_WITH_BG, categories.NUM_CLASSES
    with torch.no_grad():
        out = model(torch.randn(2, 3, H, W))
    assert {k: tuple(v.shape) for k, v in out.items()} == {
        "mask": (2, C, H, W), "quaternion": (2, 4 * K, H, W), "xy": (2, 2 * K, H, W),
        "log_z": (2, K, H, W), "sizes_m": (2, 3 * K, H, W)}


def test_padding_does_not_change_the_visible_outputs_shape_and_stride_form_agrees():
    torch.manual_seed(0)
    model = FastPoseCNN(**TINY).eval()
    x = torch.randn(1, 3, 40, 56)
    with torch.no_grad():
        full = model(x)
        low = model(x, full_resolution=False)
    assert low["stride"] == 4 and low["quaternion"].shape[-2:] == (16, 16)  # padded 64 x 64 / 4
    assert torch.allclose(low["mask"], full["mask"], atol=1e-6)
    a, b = class_compression(full), class_compression(low)
    for k in a:
        assert torch.allclose(a[k], b[k], atol=1e-5), k


@pytest.mark.parametrize("pad_multiple, halves", [(32, True), (64, True), (8, False)])
def test_decoders_upsample_by_factor_two_only_where_exact_and_to_the_same_numbers(pad_multiple, halves):
    torch.manual_seed(2)
    model = FastPoseCNN(**{**TINY, "pad_multiple": pad_multiple}).eval()
    assert all(d.exact_halves is halves for d in model.decoders.values())
    x = torch.randn(2, 3, 37, 75)                # padded: each encoder map half the finer (or not)
    with torch.no_grad():
        out = model(x)
        for d in model.decoders.values():        # the size-matching upsampling, every padding
            d.exact_halves = False
        ref = model(x)
    for k in ref:
        assert torch.equal(out[k], ref[k]), k


def test_fused_batchnorm_and_channels_last_give_the_same_outputs():
    torch.manual_seed(1)
    model = FastPoseCNN(**TINY)
    for m in model.modules():                    # non-trivial BatchNorm statistics
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.2, 0.2)
            m.running_var.uniform_(0.5, 2.0)
            m.weight.data.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.1, 0.1)
    model.eval()
    x = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        ref = model(x)
        fused = fuse_batchnorm(model)
        assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.modules())
        fast = prepare_for_inference(model)
        for out in (fused(x), fast(x.contiguous(memory_format=torch.channels_last))):
            for k in ref:
                assert torch.allclose(out[k], ref[k], atol=1e-4, rtol=1e-4), k
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())  # original kept
    same = prepare_for_inference(model, inplace=True)       # inference-only: no copy
    assert same is model and not any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
    with torch.no_grad():
        out = same(x.contiguous(memory_format=torch.channels_last))
    assert all(torch.allclose(out[k], ref[k], atol=1e-4, rtol=1e-4) for k in ref)


def test_network_input_normalises():
    img = np.full((2, 4, 5, 3), 255, np.uint8)
    x = network_input(img)
    assert x.shape == (2, 3, 4, 5)
    assert torch.allclose(x[0, :, 0, 0], torch.tensor([(1 - 0.485) / 0.229, (1 - 0.456) / 0.224,
                                                       (1 - 0.406) / 0.225]))


def test_unknown_config_key_and_backbone():
    with pytest.raises(TypeError):
        FastPoseCNN(pyramid=3)
    with pytest.raises(ValueError):
        FastPoseCNN(backbone="resnet50")


def test_a_subset_of_outputs_runs_only_their_decoders():
    model = FastPoseCNN(**TINY).eval()
    ran = []
    for name, dec in model.decoders.items():
        dec.register_forward_hook(lambda m, i, o, name=name: ran.append(name))
    x = torch.randn(1, 3, 32, 32)
    with torch.no_grad():
        sub = model(x, outputs=("log_z",))
        full = model(x)
    assert list(sub) == ["log_z"] and ran[0] == "translation" and len(ran) == 1 + 4
    assert torch.equal(sub["log_z"], full["log_z"])
    with pytest.raises(KeyError, match="unknown output"):
        model(x, outputs=("depth",))


def test_sample_pixels_equals_upsampling_then_reading():
    torch.manual_seed(3)
    low = {"quaternion": torch.randn(2, 24, 5, 7), "xy": torch.randn(2, 12, 5, 7),
           "log_z": torch.randn(2, 6, 5, 7), "sizes_m": torch.randn(2, 18, 5, 7)}
    full = {k: torch.nn.functional.interpolate(v, size=(20, 28), mode="bilinear", align_corners=False)
            for k, v in low.items()}
    b = torch.tensor([0, 1, 1, 0, 1]); y = torch.tensor([0, 19, 7, 3, 10]); x = torch.tensor([0, 27, 13, 26, 1])
    k = torch.tensor([1, 6, 3, 2, 5])
    a = sample_pixels({**low, "stride": 4}, b, y, x, k)
    ref = sample_pixels(full, b, y, x, k)
    for name in a:
        assert a[name].shape == (5, {"quaternion": 4, "xy": 2, "log_z": 1, "sizes_m": 3}[name])
        assert torch.allclose(a[name], ref[name], atol=1e-6), name
    # and the same gradients with respect to the stride-form maps (the losses train through it)
    grads = []
    for form in ("stride", "full"):
        leaves = {n: v.clone().requires_grad_() for n, v in low.items()}
        maps = ({**leaves, "stride": 4} if form == "stride" else
                {n: torch.nn.functional.interpolate(v, size=(20, 28), mode="bilinear", align_corners=False)
                 for n, v in leaves.items()})
        sum(v.square().sum() for v in sample_pixels(maps, b, y, x, k).values()).backward()
        grads.append({n: v.grad for n, v in leaves.items()})
    for name in low:
        assert torch.allclose(grads[0][name], grads[1][name], atol=1e-5), name
    assert sample_pixels({**low, "stride": 4}, b[:0], y[:0], x[:0], k[:0])["sizes_m"].shape == (0, 3)


def test_bf16_autocast_outputs_decode_in_float32():
    from fastposecnn.postprocess import decode
    torch.manual_seed(2)
    model = prepare_for_inference(FastPoseCNN(**TINY).eval())
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        out = model(torch.randn(1, 3, 64, 64).contiguous(memory_format=torch.channels_last),
                    full_resolution=False)
    assert out["quaternion"].dtype == torch.bfloat16
    comp = class_compression(out)
    assert comp["quaternion"].dtype == torch.float32 and comp["prob"].dtype == torch.float32
    K = torch.tensor([[50.0, 0, 31.5], [0, 50.0, 31.5], [0, 0, 1]])
    dets = decode(out, K, min_area=1)
    assert len(dets) == 1 and torch.isfinite(dets[0].RTs).all()
