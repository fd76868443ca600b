"""Your own categories, end to end: a category table file and meshes made here (a 2-fold box, a
continuous cup with the handle rule, an asymmetric drill-like shape) through datagen render,
verify and preview, a short training that fits them, fpc-infer, fpc-metrics eval with their
symmetries and compare; and the table's errors at the command line."""

import csv
import json
import os
import pickle

import numpy as np
import pytest
import trimesh

from clitools import assert_one_line_error, run_cli

TABLE = """categories:
  - {name: box, symmetry: 2, size_range_m: [0.15, 0.2]}
  - {name: cup, symmetry: continuous, handle: true, heading: "upright, handle toward +x"}
  - {name: drill, symmetry: none}
"""
SMALL_SCENES = ["--size", "64x48", "--quiet", "camera.distance_m=[0.35,0.4]", "scene.objects=[3,3]",
                "scene.distractors=[0,0]", "scene.table_size_m=[0.6,0.8]"]
# 60 steps on 3 views scored on themselves (the fit check). Measured with these settings on a
# loaded 2-core machine: 3D25 25.9, 10°10cm 45.4 after 60 steps; an untrained network scores 0.
FIT = ["data.size=[64,48]", "data.workers=0", "data.augment=null", "model.pyramid_channels=16",
       "model.segmentation_channels=16", "model.dropout=0.0", "optim.batch_size=3", "optim.lr=3e-3",
       "schedule.stage1_steps=10", "schedule.stage2_steps=50", "schedule.val_every_steps=60",
       "schedule.log_every_steps=10", "schedule.ckpt_every_steps=60", "val.min_instance_area=5",
       "loss.min_instance_area=3", "threads=1"]


def make_meshes(root):
    """box/, cup/ and drill/ under root, in metres, +y up: a 12 x 6 x 8 cm box (2-fold about y),
    a cylinder with a handle part (GLB, its 'handle' mesh named) and an L-shaped drill."""
    for name in ("box", "cup", "drill"):
        (root / name).mkdir(parents=True)
    trimesh.creation.box((0.12, 0.06, 0.08)).export(root / "box" / "box_a.obj")
    body = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=32)
    body.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))   # axis +y
    handle = trimesh.creation.box((0.02, 0.05, 0.01))
    handle.apply_translation((0.05, 0, 0))
    scene = trimesh.Scene()
    scene.add_geometry(body, geom_name="body")
    scene.add_geometry(handle, geom_name="handle")
    scene.export(root / "cup" / "cup_a.glb")
    grip = trimesh.creation.box((0.04, 0.15, 0.04))
    barrel = trimesh.creation.box((0.12, 0.04, 0.04))
    barrel.apply_translation((0.04, 0.06, 0))
    trimesh.util.concatenate([grip, barrel]).export(root / "drill" / "drill_a.obj")
    (root / "meshes.yaml").write_text("up_axis: y\nunits: m\n")


@pytest.fixture(scope="module")
def own(tmp_path_factory):
    """(folder, table file, mesh folder, rendered training set) of the three categories."""
    root = tmp_path_factory.mktemp("own")
    make_meshes(root / "meshes")
    table = root / "cats.yaml"
    table.write_text(TABLE)
    data = root / "train"
    proc = run_cli("datagen", "render", "--categories", table, "--meshes", root / "meshes",
                   "--scenes", 1, "--views-per-scene", 3, "--out", data, *SMALL_SCENES)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return root, table, root / "meshes", data


def test_render_records_the_table_and_labels_by_it(own):
    root, table, meshes, data = own
    manifest = json.loads((data / "manifest.json").read_text())
    assert [(c["id"], c["name"], c["symmetry"], c["handle"]) for c in manifest["categories"]] == [
        (1, "box", 2, False), (2, "cup", "continuous", True), (3, "drill", "none", False)]
    assert manifest["config"]["scene"]["classes"] == [1, 2, 3]
    with open(data / "00000" / "0000_label.pkl", "rb") as f:
        label = pickle.load(f)
    orders = dict(zip(label["class_ids"], label["symmetry_orders"]))
    assert orders[1] == 2 and orders[3] == 1
    for cid, hv, order in zip(label["class_ids"], label["handle_visibility"], label["symmetry_orders"]):
        if cid == 2:
            assert order == (1 if hv else 0)                # the handle rule
    meta = (data / "00000" / "0000_meta.txt").read_text().split()
    assert "box" in meta and "cup_a" in meta
    assert sorted(os.listdir(data / "obj_models" / "train")) == ["box", "cup", "drill"]
    proc = run_cli("datagen", "verify", data)
    assert proc.returncode == 0, proc.stdout
    assert "all checks passed" in proc.stdout and "instances per class: box 3, cup 3, drill 3" in proc.stdout
    proc = run_cli("datagen", "preview", data, "--out", root / "sheet.png", "--views", 2)
    assert proc.returncode == 0 and (root / "sheet.png").stat().st_size > 1000


def test_handle_visibility_follows_the_handle_part(own):
    """Over the cup's views the handle is seen in some and hidden in others, as the mug's."""
    seen = set()
    for view in range(3):
        with open(own[3] / "00000" / f"{view:04d}_label.pkl", "rb") as f:
            label = pickle.load(f)
        seen |= {int(h) for c, h in zip(label["class_ids"], label["handle_visibility"]) if c == 2}
    assert seen, "no cup labelled"
    from datagen.meshes.folder import FolderMeshSource
    from nocs.categories import load_table
    source = FolderMeshSource(own[2], table=load_table(str(own[1])), up_axis="y", units="m")
    cup = source.sample(2, np.random.default_rng(0))
    assert cup.part_names == ("model", "handle")
    assert cup.part("handle").bounds[0][0] > 0.1          # the handle sits at +x, beside the body


def test_train_infer_eval_compare_by_name(own, tmp_path):
    root, table, meshes, data = own
    run = tmp_path / "run"
    proc = run_cli("fpc-train", *FIT, f"data.train={data}", f"data.val={data}", f"output_dir={run}",
                   timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    with open(run / "log.csv", newline="") as f:
        last = [r for r in csv.DictReader(f) if r["kind"] == "val"][-1]
    assert int(last["step"]) == 60
    assert float(last["3D25"]) >= 10 and float(last["10°10cm"]) >= 20, last   # the fit check

    import torch
    ckpt = torch.load(run / "checkpoints" / "last.pt", weights_only=True)
    assert ckpt["class_names"] == ["BG", "box", "cup", "drill"]
    assert ckpt["model_config"]["num_classes"] == 4
    assert [c["name"] for c in ckpt["categories"]] == ["box", "cup", "drill"]

    infer = tmp_path / "infer"
    proc = run_cli("fpc-infer", "--checkpoint", run / "checkpoints" / "last.pt", "--dataset", data,
                   "--out", infer)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads((infer / "detections.json").read_text())
    named = {(d["class_id"], d["class_name"]) for im in report["images"] for d in im["detections"]}
    assert named and named <= {(1, "box"), (2, "cup"), (3, "drill")}
    assert len(os.listdir(infer / "overlays")) == 3
    results = sorted(p for p in os.listdir(infer) if p.startswith("results_"))
    with open(infer / results[0], "rb") as f:
        assert [c["name"] for c in pickle.load(f)["categories"]] == ["box", "cup", "drill"]

    ev = tmp_path / "eval"
    proc = run_cli("fpc-metrics", "eval", infer, "--out", ev)
    assert proc.returncode == 0, proc.stderr[-2000:]
    with open(ev / "summary.csv", newline="") as f:
        rows = {r["class"]: r for r in csv.DictReader(f)}
    assert list(rows) == ["box", "cup", "drill", "mean"]
    assert float(rows["mean"]["3D25"]) >= 10
    record = json.loads((ev / "evaluation.json").read_text())
    assert record["class_names"] == ["box", "cup", "drill"] and record["categories"][0]["symmetry"] == 2

    cmp = tmp_path / "cmp"
    proc = run_cli("fpc-metrics", "compare", ev, "--out", cmp)
    assert proc.returncode == 0, proc.stderr[-2000:]
    text = (cmp / "comparison.md").read_text()
    assert "published rows left out" in text and "box, cup, drill" in text
    with open(cmp / "comparison.csv", newline="") as f:
        assert {r["kind"] for r in csv.DictReader(f)} == {"run"}

    nocs_data = tmp_path / "nocs"                             # the NOCS six: another table
    assert run_cli("datagen", "render", "--scenes", 1, "--views-per-scene", 1, "--out", nocs_data,
                   *SMALL_SCENES).returncode == 0
    assert_one_line_error(run_cli("fpc-train", *FIT, f"data.train={data}", f"data.val={nocs_data}",
                                  f"output_dir={tmp_path / 'run2'}"),
                          "validation set of other categories", "bottle", "box, cup, drill")
    assert not (tmp_path / "run2").exists() or os.listdir(tmp_path / "run2") == []
    assert_one_line_error(run_cli("fpc-infer", "--checkpoint", run / "checkpoints" / "last.pt",
                                  "--dataset", nocs_data, "--out", tmp_path / "infer2"),
                          "other categories", "box, cup, drill")


@pytest.mark.parametrize("text, extra, words", [
    ("categories:\n  - {name: box, symmetry: 1}\n", [], ("cats.yaml", "categories[0].symmetry = 1",
                                                          "integer N in 2..360")),
    ("categories:\n  - {name: box}\n", [], ("categories[0]", "missing key 'symmetry'")),
    ("categories:\n  - {name: box, symmetry: 2, generator: teapot}\n", [],
     ("categories[0].generator = 'teapot'", "expected one of bottle")),
    ("categories:\n  - {name: box, symmetry: 2}\n", [], ("categories box", "no procedural generator",
                                                          "--meshes")),
    ("categories:\n  - {name: box, symmetry: 2, generator: can}\n", ["scene.classes=[2]"],
     ("scene.classes = [2]", "1..1: box")),
])
def test_bad_tables_fail_in_one_line_and_write_nothing(tmp_path, text, extra, words):
    table = tmp_path / "cats.yaml"
    table.write_text(text)
    out = tmp_path / "data"
    proc = run_cli("datagen", "render", "--categories", table, "--scenes", 1, "--out", out,
                   *SMALL_SCENES, *extra)
    assert_one_line_error(proc, *words)
    assert not out.exists()


def test_a_procedural_generator_renders_a_category_of_another_name(tmp_path):
    table = tmp_path / "cats.yaml"
    table.write_text("categories:\n  - {name: tin, symmetry: continuous, generator: can}\n")
    out = tmp_path / "data"
    proc = run_cli("datagen", "render", "--categories", table, "--scenes", 1, "--views-per-scene", 1,
                   "--out", out, *SMALL_SCENES)
    assert proc.returncode == 0, proc.stderr[-2000:]
    meta = (out / "00000" / "0000_meta.txt").read_text().split("\n")
    assert all(line.split()[1:3] == ["1", "tin"] for line in meta if line)
    assert "procedural_tin_" in meta[0]


def test_a_pool_of_linked_renders_keeps_each_renders_table(own, tmp_path):
    """A folder of symlinks to renders (a pool) is read with the table of each view's own render:
    verify, fpc-infer --dataset and fpc-train name box, cup and drill, not the NOCS six; a pool
    that links renders of two tables is refused by each in one line naming both."""
    root, table, meshes, data = own
    pool = tmp_path / "pool"
    pool.mkdir()
    (pool / "mine").symlink_to(data)
    proc = run_cli("datagen", "verify", pool)
    assert proc.returncode == 0, proc.stdout
    assert "instances per class: box 3, cup 3, drill 3" in proc.stdout
    infer = tmp_path / "infer"
    proc = run_cli("fpc-infer", "--oracle", "--dataset", pool, "--out", infer, "--no-overlays")
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads((infer / "detections.json").read_text())
    assert {d["class_name"] for im in report["images"] for d in im["detections"]} == {"box", "cup", "drill"}
    run = tmp_path / "run"
    proc = run_cli("fpc-train", *FIT, f"data.train={pool}", "data.val=null", f"output_dir={run}",
                   "schedule.stage1_steps=1", "schedule.stage2_steps=0", timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    import torch
    ckpt = torch.load(run / "checkpoints" / "last.pt", weights_only=True)
    assert ckpt["class_names"] == ["BG", "box", "cup", "drill"]

    nocs_data = tmp_path / "nocs"
    assert run_cli("datagen", "render", "--scenes", 1, "--views-per-scene", 1, "--out", nocs_data,
                   *SMALL_SCENES).returncode == 0
    (pool / "six").symlink_to(nocs_data)
    words = ("different category tables", "box, cup, drill", "bottle, bowl", str(pool / "mine"),
             str(pool / "six"))
    assert_one_line_error(run_cli("datagen", "verify", pool), *words)
    assert_one_line_error(run_cli("fpc-infer", "--oracle", "--dataset", pool, "--out", tmp_path / "i2"),
                          *words)
    assert_one_line_error(run_cli("fpc-train", *FIT, f"data.train={pool}", "data.val=null",
                                  f"output_dir={tmp_path / 'run2'}"), *words)
    assert not (tmp_path / "i2").exists()
