"""fpc-infer --backend onnxruntime: the raw-output dict network_source gives, and the same
detections as PyTorch (same instances and classes, poses within 1e-4 m and 0.01 deg, scores to
float rounding) in detections.json and the result pickles; bad ONNX files are one line."""

import glob
import json
import os

import numpy as np
import pytest
import torch

from nocs.results_io import load_result
from fastposecnn.checkpoint import load_checkpoint
from fastposecnn.inference import network_source
from fastposecnn.inference.onnx_source import OnnxModel, onnx_source
from fastposecnn.model.fuse import prepare_for_inference
from tests.clitools import assert_one_line_error, run_cli
from tests.fastposecnn.conftest import SHIPPED

pytestmark = pytest.mark.slow
METRES, DEGREES, SCORE = 1e-4, 0.01, 1e-4


def angle_deg(r1, r2):
    """Angle (degrees) of the rotation between two 3x3 rotation(-and-scale) matrices."""
    r1 = r1 / np.linalg.norm(r1, axis=0)
    r2 = r2 / np.linalg.norm(r2, axis=0)
    return np.degrees(np.arccos(np.clip((np.trace(r1.T @ r2) - 1) / 2, -1, 1)))


def assert_same_detection(a_rt, b_rt):
    a_rt, b_rt = np.asarray(a_rt), np.asarray(b_rt)
    assert np.abs(a_rt[:3, 3] - b_rt[:3, 3]).max() < METRES
    assert angle_deg(a_rt[:3, :3], b_rt[:3, :3]) < DEGREES


def test_the_onnx_source_gives_network_sources_outputs(shipped_onnx):
    torch.set_num_threads(1)
    model, _ = load_checkpoint(SHIPPED)
    gen = torch.Generator().manual_seed(0)
    batch = {"images": torch.randn(2, 3, 120, 160, generator=gen),
             "K": np.array([[[144.375, 0, 79.5], [0, 144.375, 59.5], [0, 0, 1]]] * 2)}
    ref = network_source(prepare_for_inference(model), "cpu")(batch)
    got = onnx_source(OnnxModel(shipped_onnx, threads=1))(batch)
    assert set(got) == set(ref) and got["stride"] == ref["stride"] == 4
    for name in ref:
        if name != "stride":
            assert got[name].dtype == ref[name].dtype and got[name].shape == ref[name].shape
            assert torch.allclose(got[name], ref[name], atol=1e-4, rtol=0), name


def test_both_backends_give_the_same_detections_and_results(shipped_onnx, tiny_render, tmp_path):
    runs = {"torch": ("--backend", "torch"), "onnxruntime": ("--checkpoint", shipped_onnx)}
    for name, extra in runs.items():
        proc = run_cli("fpc-infer", "--dataset", tiny_render, "--out", tmp_path / name, "--no-overlays",
                       "--threads", 1, *extra)
        assert proc.returncode == 0, proc.stderr[-2000:]
    torch_json, onnx_json = (json.load(open(tmp_path / n / "detections.json")) for n in runs)
    assert onnx_json["run"]["backend"] == "onnxruntime" and "backend" not in torch_json["run"]
    assert onnx_json["run"]["checkpoint_record"]["train_paths"] == torch_json["run"]["checkpoint_record"]["train_paths"]
    assert onnx_json["run"]["decode"] == torch_json["run"]["decode"]
    count = 0
    for a, b in zip(torch_json["images"], onnx_json["images"], strict=True):
        assert a["image_id"] == b["image_id"]
        assert [d["class_id"] for d in a["detections"]] == [d["class_id"] for d in b["detections"]]
        for da, db in zip(a["detections"], b["detections"]):
            assert da["bbox_y1x1y2x2"] == db["bbox_y1x1y2x2"]
            assert abs(da["score"] - db["score"]) < SCORE
            assert_same_detection(da["RT"], db["RT"])
            count += 1
    assert count >= 4
    names = sorted(os.path.basename(p) for p in glob.glob(str(tmp_path / "torch" / "*.pkl")))
    assert names == sorted(os.path.basename(p) for p in glob.glob(str(tmp_path / "onnxruntime" / "*.pkl")))
    for name in names:
        a, b = load_result(tmp_path / "torch" / name), load_result(tmp_path / "onnxruntime" / name)
        assert set(a) == set(b)
        for key in a:
            if key.startswith("gt_") or key in ("pred_class_ids", "pred_bboxes"):
                assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key
        assert np.allclose(a["pred_scores"], b["pred_scores"], atol=SCORE, rtol=0)
        assert np.allclose(a["pred_scales"], b["pred_scales"], atol=1e-4, rtol=0)
        for ra, rb in zip(a["pred_RTs"], b["pred_RTs"], strict=True):
            assert_same_detection(ra, rb)


def test_bad_onnx_files_and_backend_choices_are_one_line(tmp_path, tiny_render):
    import onnx
    from onnx import TensorProto, helper

    text = tmp_path / "text.onnx"
    text.write_text("not a model\n")
    bare = tmp_path / "bare.onnx"      # a valid ONNX model, not one of fpc-export's
    graph = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "g",
                              [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), str(bare))
    out = tmp_path / "out"
    args = ("fpc-infer", "--dataset", tiny_render, "--out", out)
    assert_one_line_error(run_cli(*args, "--checkpoint", text), str(text), "not a readable ONNX model")
    assert_one_line_error(run_cli(*args, "--checkpoint", bare), str(bare), "without fastposecnn-onnx metadata")
    assert_one_line_error(run_cli(*args, "--checkpoint", tmp_path / "none.onnx"), "none.onnx", "not found")
    assert_one_line_error(run_cli(*args, "--backend", "onnxruntime"), "fpc-export")
    assert_one_line_error(run_cli(*args, "--backend", "torch", "--checkpoint", bare), "--backend torch")
    assert not out.exists()
