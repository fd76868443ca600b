"""`datagen labels` on stand-ins of the NOCS release whose truth is known: a small render stripped
to the release's layout (views' color / coord / depth / mask / meta and obj_models; no labels,
no manifest), CAMERA-style and REAL-style (`scene_<n>`, 3-token meta lines, flat metric
obj_models), with clean and with sensor-like depth, labelled back and held against the render's
own labels; then scored by fpc-infer --dataset and fpc-metrics eval like the original."""

import json
import os
import pickle

import cv2
import numpy as np
import pytest

from clitools import assert_one_line_error, run_cli
from datagen.testing.release_layout import strip_to_release
from nocs.dataset_io import find_views, read_depth
from nocs.label_io import load_label

SIZE = "320x240"
SYMMETRIC_Y = {1, 2, 4}          # bottle, bowl, can: the y axis only
MIN_PIXELS = 64
WORST = []   # (deg, mm, % size) of each instance compared, printed with -s


def render(out, intrinsics, seed):
    proc = run_cli("datagen", "render", "--scenes", 3, "--views-per-scene", 3, "--size", SIZE,
                   "--seed", seed, "--out", out, "--quiet", f"camera.intrinsics={intrinsics}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out


@pytest.fixture(scope="module")
def camera_render(tmp_path_factory):
    return render(str(tmp_path_factory.mktemp("cam") / "train"), "camera", 11)


@pytest.fixture(scope="module")
def real_render(tmp_path_factory):
    return render(str(tmp_path_factory.mktemp("real") / "train"), "real", 12)


def rotation_error_deg(R1, R2, class_id):
    if class_id in SYMMETRIC_Y:
        cos = np.dot(R1[:, 1], R2[:, 1]) / np.linalg.norm(R1[:, 1]) / np.linalg.norm(R2[:, 1])
    else:
        cos = (np.trace(R1 @ R2.T) - 1) / 2
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def compare(render_dir, stand_in, stdout):
    """Every instance of the render's labels with >= 64 depth pixels is labelled within 2 deg,
    5 mm and 2 % of size; the others are named as left out. -> number of instances compared."""
    compared = 0
    originals = find_views(render_dir)
    labelled = find_views(stand_in)
    assert len(originals) == len(labelled) == 9
    for orig, new in zip(originals, labelled):
        truth = load_label(orig + "_label.pkl")
        got = load_label(new + "_label.pkl")
        assert got["labelled_by"] == "datagen labels"
        mask = cv2.imread(new + "_mask.png", cv2.IMREAD_UNCHANGED)
        depth = read_depth(new + "_depth.png")
        for i, inst in enumerate(truth["instance_ids"]):
            n_valid = np.count_nonzero((mask == inst) & (depth > 0))
            if inst not in got["instance_ids"]:
                assert n_valid < MIN_PIXELS, (new, inst, n_valid)
                assert f"{new}: instance {inst} (" in stdout and "left out" in stdout
                continue
            j = got["instance_ids"].index(inst)
            assert got["class_ids"][j] == truth["class_ids"][i]
            assert np.array_equal(got["bboxes"][j], truth["bboxes"][i])
            err = rotation_error_deg(truth["rotations"][i], got["rotations"][j], truth["class_ids"][i])
            assert err < 2.0, (new, inst, err)
            assert np.linalg.norm(got["translations"][j] - truth["translations"][i]) < 0.005, (new, inst)
            size_truth = truth["scales"][i] * truth["sizes"][i]
            size_got = got["scales"][j] * got["sizes"][j]
            assert np.all(np.abs(size_got / size_truth - 1) < 0.02), (new, inst, size_got, size_truth)
            assert np.allclose(got["poses"][j][:3, 3], got["translations"][j])
            assert np.allclose(got["size"][j], got["sizes"][j])
            compared += 1
            WORST.append((err, 1000 * np.linalg.norm(got["translations"][j] - truth["translations"][i]),
                          100 * np.abs(size_got / size_truth - 1).max()))
        assert set(got["instance_ids"]) <= set(truth["instance_ids"])
    return compared


@pytest.mark.parametrize("layout,noise", [("camera", False), ("camera", True), ("real", False), ("real", True)])
def test_labels_recover_the_render_in_both_layouts(camera_render, real_render, tmp_path, layout, noise):
    render_dir = camera_render if layout == "camera" else real_render
    stand_in = str(tmp_path / "release")
    models = strip_to_release(render_dir, stand_in, layout, noise)
    assert not any(n.endswith("_label.pkl") for _, _, f in os.walk(stand_in) for n in f)
    proc = run_cli("datagen", "labels", stand_in, "--models", models, "--quiet")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "9 views labelled" in proc.stdout and "views/s" in proc.stdout
    WORST.clear()
    assert compare(render_dir, stand_in, proc.stdout) >= 15
    print(layout, noise, "worst deg %.3f mm %.3f size %% %.3f" % tuple(np.max(WORST, axis=0)))
    written = {os.path.relpath(os.path.join(d, n), stand_in) for d, _, f in os.walk(stand_in) for n in f
               if n.endswith("_label.pkl") or n.startswith("datagen_labels")}
    assert len(written) == 10 and "datagen_labels.json" in written
    # REAL's PnP reads no depth: its poses are within a few mm of the depth, not its 0.5 mm rounding
    sensor = noise or layout == "real"
    verify = run_cli("datagen", "verify", stand_in, *(["--sensor-depth"] if sensor else []))
    assert verify.returncode == 0, verify.stdout[-3000:]


def test_rerun_skips_its_own_labels_and_keeps_others_unless_force(camera_render, tmp_path):
    stand_in = str(tmp_path / "release")
    models = strip_to_release(camera_render, stand_in, "camera")
    first_view = find_views(stand_in)[0]
    foreign = {"class_ids": [], "instance_ids": [], "bboxes": np.zeros((0, 4)), "scales": np.zeros(0),
               "rotations": np.zeros((0, 3, 3)), "translations": np.zeros((0, 3)), "model_list": []}
    with open(first_view + "_label.pkl", "wb") as f:
        pickle.dump(foreign, f)
    before = open(first_view + "_label.pkl", "rb").read()
    proc = run_cli("datagen", "labels", stand_in, "--models", models, "--quiet", "--workers", 2)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "8 views labelled" in proc.stdout and "1 with labels this command did not write" in proc.stdout
    assert open(first_view + "_label.pkl", "rb").read() == before
    stamp = {v: os.stat(v + "_label.pkl").st_mtime_ns for v in find_views(stand_in)}
    again = run_cli("datagen", "labels", stand_in, "--models", models, "--quiet")
    assert "0 views labelled" in again.stdout and "8 already labelled" in again.stdout
    assert stamp == {v: os.stat(v + "_label.pkl").st_mtime_ns for v in find_views(stand_in)}
    forced = run_cli("datagen", "labels", stand_in, "--models", models, "--quiet", "--force")
    assert "9 views labelled" in forced.stdout
    assert load_label(first_view + "_label.pkl")["labelled_by"] == "datagen labels"


def test_shards_split_the_views(camera_render, tmp_path):
    stand_in = str(tmp_path / "release")
    models = strip_to_release(camera_render, stand_in, "camera")
    for k in (1, 2):
        proc = run_cli("datagen", "labels", stand_in, "--models", models, "--quiet", "--shard", f"{k}/2")
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert f"{5 if k == 1 else 4} views labelled" in proc.stdout
        assert os.path.isfile(os.path.join(stand_in, f"datagen_labels.{k}of2.json"))
    assert all(os.path.isfile(v + "_label.pkl") for v in find_views(stand_in))


def test_gt_results_are_taken_where_they_match(camera_render, tmp_path):
    """NOCS's result pickles (here: fpc-infer's, whose gt_RTs are the render's labels, one moved
    by 5 cm) give the pose where class and box match; a view without one is aligned, saying so."""
    stand_in = str(tmp_path / "release")
    models = strip_to_release(camera_render, stand_in, "camera")
    views = find_views(stand_in)
    results = tmp_path / "nocs_results" / "val"
    results.mkdir(parents=True)
    originals = find_views(camera_render)
    for orig in originals[1:]:
        label = load_label(orig + "_label.pkl")
        RTs = np.array(label["poses"], np.float64)
        RTs[:, 0, 3] += 0.05
        scene, view = orig.split(os.sep)[-2:]
        with open(results / f"results_val_{scene}_{view}.pkl", "wb") as f:
            pickle.dump({"gt_class_ids": np.array(label["class_ids"]), "gt_bboxes": label["bboxes"],
                         "gt_RTs": RTs, "gt_handle_visibility": np.zeros(len(RTs), np.int64)}, f, protocol=2)
    proc = run_cli("datagen", "labels", stand_in, "--models", models, "--gt-results", results, "--quiet")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"{views[0]}: no result pickle in --gt-results, aligned instead" in proc.stdout
    for orig, new in zip(originals[1:], views[1:]):
        truth, got = load_label(orig + "_label.pkl"), load_label(new + "_label.pkl")
        for j, inst in enumerate(got["instance_ids"]):
            i = truth["instance_ids"].index(inst)
            assert np.allclose(got["translations"][j], truth["translations"][i] + [0.05, 0, 0], atol=1e-5)
            assert got["handle_visibility"][j] == 0
    first_truth = load_label(originals[0] + "_label.pkl")
    first = load_label(views[0] + "_label.pkl")
    i = first_truth["instance_ids"].index(first["instance_ids"][0])
    assert np.linalg.norm(first["translations"][0] - first_truth["translations"][i]) < 0.005


def test_bad_view_and_bad_instance_are_named_and_the_run_goes_on(camera_render, tmp_path):
    stand_in = str(tmp_path / "release")
    models = strip_to_release(camera_render, stand_in, "camera")
    views = find_views(stand_in)
    with open(views[0] + "_depth.png", "wb") as f:
        f.write(b"not a png")
    truth = load_label(os.path.join(camera_render, os.path.relpath(views[1], stand_in)) + "_label.pkl")
    inst = truth["instance_ids"][0]
    depth = read_depth(views[1] + "_depth.png")
    mask = cv2.imread(views[1] + "_mask.png", cv2.IMREAD_UNCHANGED)
    depth[mask == inst] = 0
    cv2.imwrite(views[1] + "_depth.png", depth)
    proc = run_cli("datagen", "labels", stand_in, "--models", models, "--quiet")
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    assert f"{views[0]}: not labelled: {views[0]}_depth.png: unreadable image" in proc.stdout
    assert f"{views[1]}: instance {inst} (" in proc.stdout
    assert "0 pixels with depth and NOCS values (< 64)" in proc.stdout
    assert "8 views labelled" in proc.stdout and "1 not labelled" in proc.stdout
    assert not os.path.exists(views[0] + "_label.pkl")
    assert inst not in load_label(views[1] + "_label.pkl")["instance_ids"]
    with open(os.path.join(stand_in, "datagen_labels.json")) as f:
        record = json.load(f)
    assert record["counts"]["failed"] == 1 and len(record["lines"]) >= 2


def test_bad_arguments_are_one_line_errors(tmp_path):
    assert_one_line_error(run_cli("datagen", "labels", tmp_path / "none", "--models", tmp_path),
                          "none", "not a folder (the release folder)")
    assert_one_line_error(run_cli("datagen", "labels", tmp_path, "--models", tmp_path), "no views")
    assert_one_line_error(run_cli("datagen", "labels", tmp_path, "--models", tmp_path, "--shard", "3/2"),
                          "--shard", code=2)


def test_labelled_stand_in_scores_as_the_original(camera_render, tmp_path):
    """fpc-infer --dataset (the shipped checkpoint) and fpc-metrics eval on the labelled stand-in
    give the original's APs within 0.5 (the same predictions, ground truth re-made)."""
    stand_in = str(tmp_path / "release")
    models = strip_to_release(camera_render, stand_in, "camera", noise=True)
    assert run_cli("datagen", "labels", stand_in, "--models", models, "--quiet").returncode == 0
    scores = []
    for name, folder in (("orig", camera_render), ("stand_in", stand_in)):
        infer = run_cli("fpc-infer", "--dataset", folder, "--out", tmp_path / f"{name}_pred")
        assert infer.returncode == 0, infer.stderr[-2000:]
        ev = run_cli("fpc-metrics", "eval", tmp_path / f"{name}_pred", "--out", tmp_path / f"{name}_eval",
                     "--no-plots")
        assert ev.returncode == 0, ev.stderr[-2000:]
        with open(tmp_path / f"{name}_eval" / "evaluation.json") as f:
            scores.append(json.load(f)["summary_percent"])
    assert scores[0].keys() == scores[1].keys()
    numbers = 0
    for cls, row in scores[0].items():        # every class and the mean, every metric
        assert row.keys() == scores[1][cls].keys()
        for key, a in row.items():
            b = scores[1][cls][key]
            assert (a is None and b is None) or abs(a - b) <= 0.5, (cls, key, a, b)
            numbers += a is not None
    assert numbers >= 30
