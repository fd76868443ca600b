import json
import os
import pickle

import cv2
import numpy as np
import pytest
import torch

from nocs.cameras import CAMERA, preset_at_size
from nocs.dataset_io import encode_color, encode_coord, encode_mask, read_mask
from nocs.label_io import load_label, load_view_label, save_label
from nocs.pose import bbox_from_mask, rotation_y
from nocs.results_io import load_result
from fastposecnn.checkpoint import checkpoint_dict, save_checkpoint
from fastposecnn.cli import infer_main as main
from fastposecnn.config import DECODE
from fastposecnn.inference import collect_inputs, run_geometry, run_inference
from fastposecnn.inference.infer import fitted_size
from fastposecnn.model import FastPoseCNN
from fastposecnn.testing.synthetic_outputs import raw_outputs_from_instances

TINY = {"pyramid_channels": 8, "segmentation_channels": 8}


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "tiny.pt"
    save_checkpoint(path, FastPoseCNN(**TINY))
    return str(path)


def _view(prefix, rng, size=(640, 480)):
    """Write a view with two box-shaped instances (ids 1, 2; classes 2, 5) and its label."""
    w, h = size
    mask = np.full((h, w), 255, np.uint8)
    mask[h // 8: h // 2, w // 8: w // 3] = 1
    mask[h // 2: 7 * h // 8, w // 2: 7 * w // 8] = 2
    os.makedirs(os.path.dirname(prefix), exist_ok=True)
    with open(prefix + "_color.png", "wb") as f:
        f.write(encode_color(rng.integers(0, 255, (h, w, 3), dtype=np.uint8)))
    with open(prefix + "_mask.png", "wb") as f:
        f.write(encode_mask(mask))
    sizes = np.array([[0.5, 0.7, 0.5], [0.6, 0.3, 0.74]])
    sizes /= np.linalg.norm(sizes, axis=1, keepdims=True)
    save_label(prefix + "_label.pkl", {
        "class_ids": [2, 5], "instance_ids": [1, 2], "model_list": ["a", "b"],
        "bboxes": np.stack([bbox_from_mask(mask == 1), bbox_from_mask(mask == 2)]),
        "scales": np.array([0.2, 0.3]), "rotations": np.stack([rotation_y(0.3), np.eye(3)]),
        "translations": np.array([[0.1, 0.0, 0.8], [-0.1, 0.1, 1.0]]), "sizes": sizes,
        "handle_visibility": np.array([1, 1])})


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("data") / "val"
    rng = np.random.default_rng(0)
    for scene in range(2):
        _view(str(root / f"{scene:05d}" / "0000"), rng)
    return str(root)


def test_dataset_run_writes_results_with_gt_json_and_overlays(ckpt, dataset, tmp_path):
    out = tmp_path / "out"
    assert main(["--checkpoint", ckpt, "--dataset", dataset, "--out", str(out), "--batch", "2",
                 "--set", "min_area=400"]) == 0
    names = sorted(os.listdir(out))
    assert names == [".nocs-run", "detections.json", "infer_config.json", "overlays",
                     "results_00000_0000.pkl", "results_00001_0000.pkl"]
    res = load_result(out / "results_00000_0000.pkl")
    label = load_label(os.path.join(dataset, "00000", "0000_label.pkl"))
    assert res["gt_class_ids"].tolist() == [2, 5]
    assert np.allclose(res["gt_scales"], label["sizes"])
    assert np.allclose(res["gt_RTs"][0, :3, :3], 0.2 * rotation_y(0.3))
    assert res["image_id"] == os.path.join("00000", "0000")
    report = json.loads((out / "detections.json").read_text())
    assert len(report["images"]) == 2 and report["run"]["decode"]["min_area"] == 400
    assert len(report["images"][0]["detections"]) == len(res["pred_class_ids"])
    overlay = cv2.imread(str(out / "overlays" / "00000_0000.png"))
    assert overlay.shape == (480, 640, 3)


def test_an_spd_style_label_without_sizes_is_scored_with_the_training_estimate(ckpt, tmp_path):
    """A label with SPD's `poses` and no `sizes`/`size` (as SPD's training labels are) is scored
    by fpc-infer --dataset: gt_scales are the extents training estimates from the NOCS map."""
    root = tmp_path / "spd"
    prefix = str(root / "00000" / "0000")
    _view(prefix, np.random.default_rng(1))
    label = load_label(prefix + "_label.pkl")
    mask = read_mask(prefix + "_mask.png")
    coord = np.zeros(mask.shape + (3,), np.float32)
    for inst, ext in zip(label["instance_ids"], label["sizes"]):
        vs, us = np.nonzero(mask == inst)
        t = np.linspace(0, 1, len(vs))[:, None]                       # corner to corner of the box
        coord[vs, us] = 0.5 - ext / 2 + t * ext
    with open(prefix + "_coord.png", "wb") as f:
        f.write(encode_coord(coord))
    poses = [np.vstack([np.hstack([s * R, t[:, None]]), [0, 0, 0, 1]])
             for s, R, t in zip(label["scales"], label["rotations"], label["translations"])]
    spd = {k: label[k] for k in ("class_ids", "instance_ids", "bboxes", "model_list", "handle_visibility")}
    with open(prefix + "_label.pkl", "wb") as f:
        f.write(pickle.dumps({**spd, "poses": np.stack(poses).astype(np.float32)}))
    out = tmp_path / "out"
    assert main(["--checkpoint", ckpt, "--dataset", str(root), "--out", str(out)]) == 0
    res = load_result(out / "results_00000_0000.pkl")
    np.testing.assert_allclose(res["gt_scales"], load_view_label(prefix, mask)["sizes"], atol=1e-6)
    np.testing.assert_allclose(res["gt_scales"], label["sizes"], atol=0.01)
    np.testing.assert_allclose(res["gt_RTs"], np.stack(poses), atol=1e-5)


def test_a_replacement_source_flows_through_to_the_results(dataset, tmp_path):
    """A source built from the masks (as an oracle would be): predictions match the GT boxes,
    also when the images are processed at half size."""
    def source(batch):
        maps, cids = [], []
        for prefix, (w, h) in zip(batch["prefixes"], batch["sizes_wh"]):
            m = read_mask(prefix + "_mask.png")
            m = cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST)
            maps.append(np.where(m == 255, 0, m).astype(np.int64))
            cids.append(np.array(load_label(prefix + "_label.pkl")["class_ids"]))
        return raw_outputs_from_instances(np.stack(maps), cids, np.random.default_rng(0))[0]

    items = collect_inputs(dataset=dataset)
    for size in (None, (320, 240)):
        out = tmp_path / f"out{size}"
        run_inference(items, source, out, run_geometry(None, None, size), decode_kwargs=DECODE,
                      with_gt=True, overlays=False)
        res = load_result(out / "results_00001_0000.pkl")
        assert res["pred_class_ids"].tolist() == res["gt_class_ids"].tolist()
        assert np.allclose(res["pred_bboxes"], res["gt_bboxes"], atol=1.0)
        assert np.allclose(np.linalg.norm(res["pred_scales"], axis=1), 1.0)


def _fails(argv, capsys, match):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert match in err, err
    return err


def test_the_checkpoint_size_is_fitted_to_each_input_aspect_ratio():
    assert fitted_size((160, 120), (640, 480)) == (160, 120)
    assert fitted_size((64, 48), (320, 240)) == (64, 48)
    w, h = fitted_size((64, 48), (451, 300))                            # 3:2: about 64 x 48 pixels
    assert (w, h) == (68, 46) and abs(w * h - 64 * 48) < 0.03 * 64 * 48
    geometry = run_geometry(None, None, (64, 48))(None, 451, 300)
    assert geometry.processed_wh == (68, 46)
    assert geometry.processed_intrinsics.fx == pytest.approx(preset_at_size(CAMERA, 451, 300).fx * 68 / 451)


def test_a_folder_of_photos_of_different_sizes(ckpt, tmp_path):
    """Default (CAMERA's) and preset intrinsics are fitted to each image (square pixels); boxes
    come back at each input's size."""
    imgs = tmp_path / "photos"
    imgs.mkdir()
    rng = np.random.default_rng(2)
    for name, (h, w) in {"a": (480, 640), "b": (300, 451), "c": (240, 320)}.items():
        cv2.imwrite(str(imgs / f"{name}.jpg"), rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    out = tmp_path / "out"
    assert main(["--checkpoint", ckpt, "--images", str(imgs), "--out", str(out), "--batch", "2",
                 "--size", "64x48"]) == 0
    report = json.loads((out / "detections.json").read_text())
    sizes = {tuple(s["input_size_wh"]): s for s in report["run"]["sizes"]}
    assert all(s["processed_size_wh"] == [64, 48] for s in sizes.values())   # an explicit --size
    assert set(sizes) == {(640, 480), (320, 240), (451, 300)}
    assert sizes[(451, 300)]["intrinsics"]["fx"] == preset_at_size(CAMERA, 451, 300).fx
    assert "camera intrinsics fitted to each image's size (square pixels)" == report["run"]["intrinsics_rule"]
    for image in report["images"]:
        assert image["intrinsics"][0] == preset_at_size(CAMERA, *cv2.imread(image["image_path"]).shape[1::-1]).fx
        assert image["intrinsics_source"] == "camera (default)"
    explicit = tmp_path / "out2"
    assert main(["--checkpoint", ckpt, "--images", str(imgs / "a.jpg"), str(imgs / "c.jpg"), "--out",
                 str(explicit), "--intrinsics", "500,500,319.5,239.5@640x480", "--size", "input"]) == 0
    report = json.loads((explicit / "detections.json").read_text())
    assert [im["intrinsics"] for im in report["images"]] == [[500, 500, 319.5, 239.5],
                                                              [250, 250, 159.5, 119.5]]


def test_bad_inputs_give_one_line_errors_and_write_nothing(ckpt, dataset, tmp_path, capsys):
    imgs = tmp_path / "imgs"
    imgs.mkdir()
    rng = np.random.default_rng(1)
    cv2.imwrite(str(imgs / "a.png"), rng.integers(0, 255, (240, 320, 3), dtype=np.uint8))
    out = tmp_path / "out"
    cv2.imwrite(str(imgs / "b.png"), rng.integers(0, 255, (200, 300, 3), dtype=np.uint8))
    _fails(["--checkpoint", ckpt, "--images", str(imgs), "--out", str(out), "--intrinsics",
            "300,300,160,120"], capsys, f"b.png: image is 300x200, the first image, {imgs / 'a.png'}, "
                                        "is 320x240: --intrinsics 300,300,160,120 state no image size")
    (imgs / "b.png").write_bytes(b"\x89PNG broken")
    _fails(["--checkpoint", ckpt, "--images", str(imgs), "--out", str(out), "--intrinsics",
            "camera"], capsys, "b.png: unreadable image")
    assert not out.exists() or os.listdir(out) == []
    other = checkpoint_dict(FastPoseCNN(**TINY))
    other["class_names"] = ["BG", "bottle", "bowl"]
    torch.save(other, tmp_path / "other.pt")
    _fails(["--checkpoint", str(tmp_path / "other.pt"), "--dataset", dataset, "--out", str(out)],
           capsys, "other.pt: checkpoint made for classes BG, bottle, bowl")
    _fails(["--checkpoint", ckpt, "--images", str(tmp_path / "none.png"), "--out", str(out)],
           capsys, "none.png: no such file or folder")
    with pytest.raises(SystemExit) as exc:
        main(["--checkpoint", ckpt, "--dataset", dataset, "--out", str(out), "--set", "bogus=1"])
    assert exc.value.code == 2
    assert not out.exists() or os.listdir(out) == []


def test_collect_inputs_skips_non_color_files(tmp_path):
    d = tmp_path / "v"
    d.mkdir()
    for name in ("0000_color.png", "0000_mask.png", "0001_color.png", "0001_coord.png"):
        (d / name).write_bytes(b"")
    items = collect_inputs(images=[str(d)])
    assert [i.name for i in items] == ["results_0000", "results_0001"]


def test_dataset_intrinsics_come_from_its_manifest(ckpt, tmp_path):
    from nocs.cameras import CAMERA, preset_at_size
    root = tmp_path / "small"
    _view(str(root / "00000" / "0000"), np.random.default_rng(1), size=(320, 240))
    out = tmp_path / "out"
    # no manifest: the layout rule (nocs.dataset_io.dataset_intrinsics), CAMERA's rescaled
    assert main(["--checkpoint", ckpt, "--dataset", str(root), "--out", str(out), "--no-overlays"]) == 0
    cfg = json.loads((out / "infer_config.json").read_text())
    assert cfg["intrinsics"]["fx"] == CAMERA.resized(320, 240).fx
    other = CAMERA.resized(320, 240)
    other = type(other)(300.0, 301.0, 160.0, 120.0, 320, 240)
    (root / "manifest.json").write_text(json.dumps({"intrinsics": other.as_dict()}))
    assert main(["--checkpoint", ckpt, "--dataset", str(root), "--out", str(out), "--no-overlays",
                 "--force"]) == 0
    cfg = json.loads((out / "infer_config.json").read_text())
    assert cfg["intrinsics"]["fx"] == 300.0 and cfg["intrinsics"]["fy"] == 301.0


def _strict_json(path):
    """The JSON of `path`, refusing Python's NaN / Infinity extensions (RFC 8259 JSON only)."""
    def refuse(name):
        raise AssertionError(f"{path}: non-JSON constant {name}")
    return json.loads(path.read_text(), parse_constant=refuse)


def test_reports_are_strict_json_or_not_written(tmp_path):
    from nocs.errors import DataError
    from fastposecnn.inference.infer import strict_json

    assert json.loads(strict_json({"a": [1.5, None]}, "x.json")) == {"a": [1.5, None]}
    for bad in (float("nan"), float("inf")):
        with pytest.raises(DataError, match=r"^x.json: not written: Out of range float"):
            strict_json({"decode": {"min_score": bad}}, "x.json")


def test_the_checkpoint_carries_its_default_score_threshold(dataset, tmp_path):
    """Without --set min_score, fpc-infer --images drops detections below the checkpoint's
    extra.min_score (0 where it has none) and records the threshold it used; a scored --dataset
    run keeps every detection; --set min_score overrides both."""
    torch.manual_seed(0)
    model = FastPoseCNN(**TINY)
    plain, strict = tmp_path / "plain.pt", tmp_path / "strict.pt"
    save_checkpoint(plain, model)
    save_checkpoint(strict, model, {"min_score": 1.0})

    def detections(ckpt, source, *extra):
        out = tmp_path / f"out_{ckpt.stem}_{source}_{len(extra)}"
        inputs = os.path.join(dataset, "00000") if source == "images" else dataset
        assert main(["--checkpoint", str(ckpt), f"--{source}", inputs, "--out", str(out), "--no-overlays",
                     "--set", "min_area=4", *extra]) == 0
        report = _strict_json(out / "detections.json")
        assert _strict_json(out / "infer_config.json") == report["run"]
        return sum(len(im["detections"]) for im in report["images"]), report["run"]["decode"]["min_score"]

    n, used = detections(plain, "images")
    assert n > 0 and used == 0.0
    assert detections(strict, "images") == (0, 1.0)
    assert detections(strict, "images", "min_score=0.0") == (n, 0.0)
    n_scored, _ = detections(plain, "dataset")
    assert n_scored > 0 and detections(strict, "dataset") == (n_scored, 0.0)
    assert detections(strict, "dataset", "min_score=1.0") == (0, 1.0)


def test_the_default_min_area_is_the_one_the_checkpoint_was_validated_with(dataset, tmp_path):
    """Without --set min_area, fpc-infer decodes with the checkpoint's val.min_instance_area
    (64 px where its config has none) and records it; --set min_area overrides."""
    torch.manual_seed(0)
    model = FastPoseCNN(**TINY)
    plain, validated = tmp_path / "plain.pt", tmp_path / "validated.pt"
    save_checkpoint(plain, model)
    save_checkpoint(validated, model, {"train_config": {"val": {"min_instance_area": 7}}})
    used = []
    for ckpt, extra in ((plain, []), (validated, []), (validated, ["--set", "min_area=9"])):
        out = tmp_path / f"out_{ckpt.stem}_{len(extra)}"
        assert main(["--checkpoint", str(ckpt), "--dataset", dataset, "--out", str(out), "--no-overlays",
                     *extra]) == 0
        used.append(json.loads((out / "detections.json").read_text())["run"]["decode"]["min_area"])
    assert used == [64, 7, 9]


def test_detections_do_not_depend_on_the_batch_size(dataset, tmp_path):
    """Each image votes with its own generator: batch 1 and batch 2 give the same detections
    (with one generator for the run, the second image's draws would shift with the batch)."""
    def source(batch):          # noisy outputs of each image's own, from its own rng
        outs = []
        for prefix, (w, h) in zip(batch["prefixes"], batch["sizes_wh"]):
            m = cv2.resize(read_mask(prefix + "_mask.png"), (w, h), interpolation=cv2.INTER_NEAREST)
            rng = np.random.default_rng(int(os.path.basename(os.path.dirname(prefix))))
            outs.append(raw_outputs_from_instances(np.where(m == 255, 0, m)[None].astype(np.int64),
                                                   [np.array([2, 5])], rng, noise=0.4)[0])
        return {k: torch.cat([o[k] for o in outs]) for k in outs[0]}

    items = collect_inputs(dataset=dataset)
    runs = [run_inference(items, source, tmp_path / f"batch{b}", run_geometry(None, None, (160, 120)),
                          decode_kwargs=DECODE, batch_size=b, overlays=False)["images"] for b in (1, 2)]
    assert [len(im["detections"]) for im in runs[0]] == [2, 2]
    assert runs[0] == runs[1]
