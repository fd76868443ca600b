"""The oracle: dense targets as raw outputs, through decode and evaluation, recover the labels."""

import glob

import numpy as np
import pytest
import torch

from nocs import categories, pose
from nocs.results_io import load_result
from fastposecnn.data import NocsViews, collate
from fastposecnn.testing.toy_views import write_toy_dataset
from fastposecnn.model.outputs import NAMES, channels, class_block
from fastposecnn.inference.oracle import oracle_outputs, oracle_source
from fastposecnn.postprocess import decode
from nocs.results_io import result_record
from fastposecnn.training.validate import gt_from_instances, headline_metrics


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    root = tmp_path_factory.mktemp("oracle")
    rng = np.random.default_rng(20)
    for c in range(1, 7):  # one view per class: the mean AP is over all six classes
        write_toy_dataset(root / f"class{c}", 1, rng, size=(128, 96), class_ids=[c])
    return root


def test_oracle_outputs_follow_the_contract(single):
    batch = collate([NocsViews(single, intrinsics="camera")[i] for i in range(2)])
    out = oracle_outputs(batch)
    for key in NAMES:
        n = channels(key, categories.NUM_CLASSES_WITH_BG)
        assert out[key].shape == (2, n, 96, 128) and out[key].dtype == torch.float32
    assert torch.equal(out["mask"].argmax(1), batch["class_map"])
    b, v, u = [int(x[0]) for x in torch.nonzero(batch["class_map"] > 0, as_tuple=True)]
    k = int(batch["class_map"][b, v, u])
    block = class_block("quaternion", k)
    np.testing.assert_allclose(out["quaternion"][b, block, v, u], batch["quaternion"][b, :, v, u])
    others = [c for c in range(4 * 6) if not block.start <= c < block.stop]
    assert torch.all(out["quaternion"][b, others, v, u] == 0)


def test_oracle_through_decode_recovers_the_poses(single):
    ds = NocsViews(single, intrinsics="camera")
    batch = collate([ds[i] for i in range(len(ds))])
    dets = decode(oracle_outputs(batch), batch["K"], min_area=4)
    results = []
    for det, inst, path in zip(dets, batch["instances"], batch["views"]):
        d = det.numpy()
        assert len(d["class_ids"]) == 1 and d["class_ids"][0] == int(inst["class_ids"][0])
        RT = pose.make_RT(float(inst["diagonals_m"][0]), inst["rotations"][0].numpy(),
                          inst["translations_m"][0].numpy())
        np.testing.assert_allclose(d["RTs"][0], RT, atol=2e-3)
        np.testing.assert_allclose(d["extents"][0], inst["extents"][0].numpy(), atol=1e-4)
        results.append(result_record(path, path, gt_from_instances(inst), d))
    scores = headline_metrics(results, ("3D50", "5°2cm"))
    assert scores["3D50"] == pytest.approx(100) and scores["5°2cm"] == pytest.approx(100)


def test_oracle_source_in_run_inference(single, tmp_path):
    from fastposecnn.config import DECODE
    from fastposecnn.inference import collect_inputs, run_geometry, run_inference

    items = collect_inputs(dataset=str(single))
    run_inference(items, oracle_source("cpu"), tmp_path / "res", run_geometry("camera"),
                  decode_kwargs={**DECODE, "min_area": 4}, batch_size=3, with_gt=True, overlays=False)
    files = sorted(glob.glob(str(tmp_path / "res" / "results_*.pkl")))
    assert len(files) == 6
    for f in files:
        r = load_result(f)
        assert list(r["pred_class_ids"]) == list(r["gt_class_ids"])
        np.testing.assert_allclose(r["pred_RTs"], r["gt_RTs"], atol=2e-3)


def test_oracle_source_refuses_plain_images():
    src = oracle_source()
    with pytest.raises(Exception, match="--dataset"):
        src({"prefixes": [None], "paths": ["a.png"], "sizes_wh": [(4, 4)], "K": np.eye(3)[None]})


def test_fpc_infer_oracle_flag(single, tmp_path, capsys):
    from fastposecnn.cli import infer_main

    out = tmp_path / "cli"
    assert infer_main(["--oracle", "--dataset", str(single), "--out", str(out), "--intrinsics", "camera",
                       "--no-overlays", "--set", "min_area=4"]) == 0
    results = [load_result(f) for f in sorted(glob.glob(str(out / "results_*.pkl")))]
    assert len(results) == 6
    assert headline_metrics(results, ("3D50",))["3D50"] == pytest.approx(100)
    with pytest.raises(SystemExit):
        infer_main(["--oracle", "--images", str(single), "--out", str(tmp_path / "x")])
    assert "--oracle needs --dataset" in capsys.readouterr().err
    with pytest.raises(SystemExit):   # no --checkpoint: the shipped one, when it is there
        infer_main(["--dataset", str(single), "--out", str(tmp_path / "y"), "--checkpoint",
                     str(tmp_path / "missing.pt")])
    assert "missing.pt: checkpoint not found" in capsys.readouterr().err
