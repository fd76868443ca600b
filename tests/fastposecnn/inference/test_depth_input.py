"""fpc-infer --depth (RGB-D mode) as a user meets it: the modality recorded, translations from the
depth (robust to holes, occluders and noise), --images colour/depth pairing, bad depth files."""

import glob
import json
import os
import shutil

import numpy as np
import pytest

from nocs.categories import NOCS
from nocs.dataset_io import encode_color, encode_depth, read_depth
from nocs.results_io import load_result
from fastposecnn.inference import collect_inputs, run_geometry, run_inference
from fastposecnn.inference.depth_input import DepthInput
from fastposecnn.inference.oracle import oracle_source
from fastposecnn.postprocess.depth_pose import DepthSettings
from tests.clitools import assert_one_line_error, rendered, run_cli


@pytest.fixture(scope="module")
def render(tmp_path_factory):
    return rendered(tmp_path_factory.mktemp("rgbd") / "render", 3, 90210)


def _centre_errors_m(folder):
    """Per detection: distance (m) to the nearest true centre of its class."""
    errors = []
    for path in sorted(glob.glob(os.path.join(folder, "results_*.pkl"))):
        r = load_result(path)
        t_gt = r["gt_RTs"][:, :3, 3]
        for cid, RT in zip(r["pred_class_ids"], r["pred_RTs"]):
            same = r["gt_class_ids"] == cid
            errors.append(np.min(np.linalg.norm(t_gt[same] - RT[:3, 3], axis=1)))
    return np.array(errors)


def test_depth_mode_records_rgbd_and_its_centres_are_near_the_truth(render, tmp_path):
    rgb, rgbd = tmp_path / "rgb", tmp_path / "rgbd"
    for out, extra in ((rgb, []), (rgbd, ["--depth"])):
        proc = run_cli("fpc-infer", "--oracle", "--dataset", render, "--out", out, "--no-overlays", *extra)
        assert proc.returncode == 0, proc.stderr[-2000:]
    for out, modality in ((rgb, "rgb"), (rgbd, "rgbd")):
        assert {load_result(p)["modality"] for p in glob.glob(str(out / "results_*.pkl"))} == {modality}
        for name in ("detections.json", "infer_config.json"):
            run = json.loads((out / name).read_text())
            run = run.get("run", run)
            assert run["modality"] == modality and ("depth" in run) == (modality == "rgbd")
            # the support-plane prior: on by default with the depth, off without
            assert run["decode"]["support_plane"] == {"rgb": "none", "rgbd": "snap"}[modality]
    config = json.loads((rgbd / "infer_config.json").read_text())
    assert config["depth"]["offset"] == "category" and config["depth"]["depth_unit_mm"] == 1.0
    report = json.loads((rgbd / "detections.json").read_text())
    assert all(d["depth_pixels"] > 0 for im in report["images"] for d in im["detections"])
    errors = _centre_errors_m(rgbd)
    assert len(errors) >= 6 and np.median(errors) < 0.02 and errors.max() < 0.1, errors


def _perturbed_oracle(scale):
    """The oracle, its depth (log t_z) scaled by `scale`: a monocular depth error."""
    oracle = oracle_source()

    def source(batch):
        out = oracle(batch)
        out["log_z"] = out["log_z"] + np.log(scale) * (out["log_z"] != 0)
        return out
    return source


def test_depth_corrects_a_wrong_monocular_depth_through_holes_occluders_and_noise(render, tmp_path):
    corrupted = tmp_path / "corrupted"
    shutil.copytree(render, corrupted)
    rng = np.random.default_rng(1)
    for path in glob.glob(str(corrupted / "*" / "*_depth.png")):
        depth = read_depth(path).astype(np.float64)
        depth *= 1 + rng.normal(0, 0.003, depth.shape)          # sensor noise
        depth[rng.random(depth.shape) < 0.25] = 0                # holes
        depth[:, ::16] = np.where(depth[:, ::16] > 0, depth[:, ::16] * 0.7, 0)   # thin things in front
        with open(path, "wb") as f:
            f.write(encode_depth(np.rint(depth).astype(np.uint16)))
    items = collect_inputs(dataset=str(corrupted))
    kwargs = dict(decode_kwargs={"min_area": 64}, with_gt=True, overlays=False)
    run_inference(items, _perturbed_oracle(1.2), str(tmp_path / "rgb"), run_geometry(dataset=str(corrupted)), **kwargs)
    run_inference(items, _perturbed_oracle(1.2), str(tmp_path / "rgbd"), run_geometry(dataset=str(corrupted)),
                  depth=DepthInput(settings=DepthSettings(factors=DepthSettings.factors_of(NOCS.class_names))),
                  **kwargs)
    rgb, rgbd = _centre_errors_m(tmp_path / "rgb"), _centre_errors_m(tmp_path / "rgbd")
    assert np.median(rgb) > 0.1
    assert np.median(rgbd) < 0.025 and np.median(rgbd) < np.median(rgb) / 5, (rgb, rgbd)



def _write_pair(color_path, depth_path, size=(64, 48), depth_size=None):
    w, h = size
    for path in (color_path, depth_path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(color_path, "wb") as f:
        f.write(encode_color(np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8)))
    dw, dh = depth_size or size
    with open(depth_path, "wb") as f:
        f.write(encode_depth(np.full((dh, dw), 800, np.uint16)))


def test_images_pair_colour_and_depth_by_the_rgbd_naming(ckpt, tmp_path):
    _write_pair(str(tmp_path / "a" / "x_color.png"), str(tmp_path / "a" / "x_depth.png"))
    _write_pair(str(tmp_path / "cap" / "color" / "y.png"), str(tmp_path / "cap" / "depth" / "y.png"))
    for images in (tmp_path / "a", tmp_path / "cap" / "color"):
        out = tmp_path / ("out_" + images.name)
        proc = run_cli("fpc-infer", "--checkpoint", ckpt, "--images", images, "--out", out, "--depth",
                       "--depth-unit-mm", "0.5", "--no-overlays")
        assert proc.returncode == 0, proc.stderr[-2000:]
        config = json.loads((out / "infer_config.json").read_text())
        assert config["modality"] == "rgbd" and config["depth"]["depth_unit_mm"] == 0.5
    # a depth image of another size than its colour image is named
    _write_pair(str(tmp_path / "cap" / "color" / "y.png"), str(tmp_path / "cap" / "depth" / "y.png"),
                depth_size=(32, 24))
    proc = run_cli("fpc-infer", "--checkpoint", ckpt, "--images", tmp_path / "cap" / "color", "--out",
                   tmp_path / "bad", "--depth")
    assert_one_line_error(proc, os.path.join("cap", "depth", "y.png"), "32x24", "64x48")
    assert not (tmp_path / "bad").exists()


def test_missing_unpaired_and_unreadable_depth_are_one_line_errors(ckpt, render, tmp_path):
    photo = tmp_path / "photo.png"
    _write_pair(str(photo), str(tmp_path / "unused.png"))
    proc = run_cli("fpc-infer", "--checkpoint", ckpt, "--images", photo, "--out", tmp_path / "o1", "--depth")
    assert_one_line_error(proc, str(photo), "no depth image pairs with it")
    data = tmp_path / "data"
    shutil.copytree(render, data)
    depth = sorted(glob.glob(str(data / "*" / "*_depth.png")))
    os.remove(depth[1])
    proc = run_cli("fpc-infer", "--oracle", "--dataset", data, "--out", tmp_path / "o2", "--depth")
    assert_one_line_error(proc, depth[1], "file not found")
    with open(depth[1], "wb") as f:
        f.write(b"not a png")
    proc = run_cli("fpc-infer", "--oracle", "--dataset", data, "--out", tmp_path / "o3", "--depth")
    assert_one_line_error(proc, depth[1], "unreadable image")
    for out in ("o1", "o2", "o3"):
        assert not (tmp_path / out).exists()
