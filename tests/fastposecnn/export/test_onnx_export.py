"""fpc-export: the ONNX file loads in ONNX Runtime, carries the checkpoint's table and decode
settings, and gives PyTorch's raw outputs (BatchNorm folded, stride form) within TOLERANCE on
random inputs of other batch sizes and image sizes and on a real render."""

import glob
import json
import os

import numpy as np
import onnx
import pytest
import torch

from nocs.dataset_io import read_color
from nocs.errors import CommandFailed
from fastposecnn.checkpoint import checkpoint_table, load_checkpoint
from fastposecnn.export.onnx_export import FORMAT, KEY, OUTPUTS, onnx_bytes
from fastposecnn.inference.onnx_source import OnnxModel
from fastposecnn.model.fuse import prepare_for_inference
from fastposecnn.preprocess import network_input
from tests.clitools import assert_interrupted, assert_one_line_error, declared_entry_argv, signal_at
from tests.fastposecnn.conftest import SHIPPED, run_export

pytestmark = pytest.mark.slow
TOLERANCE = 1e-4     # largest |ONNX Runtime - PyTorch| of any raw output (measured: 2.3e-5)


@pytest.fixture(scope="module")
def torch_model():
    torch.set_num_threads(1)
    model, ckpt = load_checkpoint(SHIPPED)
    return prepare_for_inference(model, channels_last=False), ckpt


def assert_same_outputs(onnx_model, model, images, K):
    with torch.inference_mode():
        ref = model(images, full_resolution=False, K=K)
    got = onnx_model.run(images.numpy(), K.numpy())
    assert tuple(got) == OUTPUTS
    for name in OUTPUTS:
        assert got[name].shape == tuple(ref[name].shape), name
        assert np.abs(got[name] - ref[name].numpy()).max() < TOLERANCE, name


def camera(batch, h, w, focal=150.0):
    K = torch.tensor([[focal, 0.0, w / 2], [0.0, focal, h / 2], [0.0, 0.0, 1.0]])
    return torch.stack([K * torch.tensor([[1 + 0.1 * i], [1 + 0.1 * i], [1.0]]) for i in range(batch)])


def test_the_file_carries_the_checkpoints_table_and_decode_settings(shipped_onnx, torch_model):
    _, ckpt = torch_model
    props = OnnxModel(shipped_onnx).session.get_modelmeta().custom_metadata_map
    assert props[KEY + "format"] == FORMAT
    assert tuple(json.loads(props[KEY + "class_names"])) == checkpoint_table(ckpt).class_names
    assert json.loads(props[KEY + "train_size_wh"]) == [160, 120]
    assert float(props[KEY + "min_score"]) == ckpt["extra"]["min_score"]
    decode = json.loads(props[KEY + "decode"])
    assert decode["min_score"] == ckpt["extra"]["min_score"] and decode["min_area"] is not None
    assert json.loads(props[KEY + "checkpoint"])["model_config"] == ckpt["model_config"]


def test_the_graph_upsamples_by_constant_factors_and_computes_shapes_of_the_input_only(shipped_onnx):
    # constant-scale Resizes stay in ONNX Runtime's NCHWc layout; a feature map's Shape would
    # take it out of that layout (a reorder copy) on every call
    graph = onnx.load(shipped_onnx).graph
    constants = {t.name for t in graph.initializer} | {
        name for node in graph.node if node.op_type == "Constant" for name in node.output}
    resizes = [node for node in graph.node if node.op_type == "Resize"]
    assert len(resizes) == 25           # 4 decoders x 6 levels, and the mask's
    assert all(len(node.input) == 3 and node.input[2] in constants for node in resizes)
    assert {node.input[0] for node in graph.node if node.op_type == "Shape"} == {"images"}


def test_no_slice_copies_another_slices_output(shipped_onnx):
    # the mask's crop [:, :, :h, :w] is one Slice (merge_slice_chains), not a copy of a copy
    graph = onnx.load(shipped_onnx).graph
    producer = {out: node.op_type for node in graph.node for out in node.output}
    slices = [node for node in graph.node if node.op_type == "Slice"]
    crop = [node for node in slices if "mask" in node.output]
    assert len(crop) == 1 and producer[crop[0].input[0]] == "Resize"
    assert all(producer.get(node.input[0]) != "Slice" for node in slices)


@pytest.mark.parametrize("batch, h, w", [(1, 120, 160), (3, 100, 140), (2, 240, 320)])
def test_random_inputs_give_pytorchs_outputs_at_any_batch_and_size(shipped_onnx, torch_model, batch, h, w):
    gen = torch.Generator().manual_seed(batch * h)
    images = torch.randn(batch, 3, h, w, generator=gen)
    assert_same_outputs(OnnxModel(shipped_onnx, threads=1), torch_model[0], images, camera(batch, h, w))


def test_a_real_render_gives_pytorchs_outputs(shipped_onnx, torch_model, tiny_render):
    paths = sorted(glob.glob(os.path.join(tiny_render, "*", "*_color.png")))
    assert len(paths) == 4
    images = network_input([read_color(p) for p in paths])
    K = torch.tensor([[144.375, 0.0, 79.5], [0.0, 144.375, 59.5], [0.0, 0.0, 1.0]]).expand(4, 3, 3)
    assert_same_outputs(OnnxModel(shipped_onnx, threads=1), torch_model[0], images, K.contiguous())


def test_bad_checkpoints_and_outputs_are_one_line(tmp_path, shipped_onnx):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    out = tmp_path / "x.onnx"
    assert_one_line_error(run_export(junk, "--out", out), str(junk), "unreadable checkpoint file")
    assert not out.exists()
    assert_one_line_error(run_export(SHIPPED, "--out", tmp_path / "x.bin"), "x.bin", ".onnx")
    before = open(shipped_onnx, "rb").read()
    assert_one_line_error(run_export(SHIPPED, "--out", shipped_onnx), shipped_onnx, "exists")
    assert open(shipped_onnx, "rb").read() == before
    assert os.listdir(tmp_path) == ["junk.pt"]


def test_ctrl_c_during_the_export_is_one_line_and_leaves_no_file(tmp_path):
    out = tmp_path / "x.onnx"
    # 8 s: past the imports and the checkpoint, inside torch.onnx's export (a minute on 2 cores)
    proc = signal_at(declared_entry_argv("fpc-export") + [SHIPPED, "--out", out], 8)
    assert_interrupted(proc)
    assert os.listdir(tmp_path) == []


def test_an_exporter_failure_is_command_failed_with_exit_1(torch_model, tmp_path, monkeypatch):
    def fail(*args, **kwargs):
        raise RuntimeError("unsupported operator\nsecond line")
    monkeypatch.setattr(torch.onnx, "export", fail)
    with pytest.raises(CommandFailed) as err:
        onnx_bytes(torch_model[0], {})
    assert err.value.code == 1
    assert str(err.value) == "the ONNX export failed (RuntimeError: unsupported operator)"
