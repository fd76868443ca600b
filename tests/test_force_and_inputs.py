"""What every command may replace, and what it reads: --force replaces only a folder holding one
of the same command's runs (its .nocs-run marker); a root or home folder, and any folder holding a
file the run reads, is refused; config files are refused when they give a key twice or are not
regular files; a symlink loop inside a dataset is walked once; killed runs' leftovers are cleaned.
Each refusal: one line naming the path, exit 2, no traceback, earlier files byte-identical."""

import os
import shutil

import numpy as np
import pytest
import torch

from clitools import assert_one_line_error, make_fifo, run_cli, run_cli_in, snapshot
from fastposecnn.checkpoint import save_checkpoint
from fastposecnn.model import FastPoseCNN
from fastposecnn.model.resnet import ResNetEncoder
from fastposecnn.testing.toy_views import write_toy_dataset
from nocs.output_folder import RUN_MARKER, check_output_folder, remove_stale_temporaries, run_command_of
from nocs.errors import DataError

TINY_TRAIN = ["data.size=[64,48]", "data.workers=0", "data.augment=null", "model.pyramid_channels=8",
              "model.segmentation_channels=8", "optim.batch_size=2", "schedule.stage1_steps=0",
              "schedule.stage2_steps=1", "val.num_hypotheses=16", "threads=1"]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp("inputs")
    write_toy_dataset(root / "data", 3, np.random.default_rng(3), size=(160, 120))
    torch.manual_seed(0)
    save_checkpoint(root / "ckpt" / "tiny.pt", FastPoseCNN(pyramid_channels=8, segmentation_channels=8))
    infer = root / "infer"
    proc = run_cli("fpc-infer", "--checkpoint", root / "ckpt" / "tiny.pt", "--dataset", root / "data",
                   "--out", infer, "--no-overlays", "--set", "min_area=4")
    assert proc.returncode == 0, proc.stderr[-2000:]
    proc = run_cli("fpc-metrics", "eval", infer, "--out", root / "ev0", "--no-plots")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return root


def _home_like(folder):
    os.makedirs(folder / "Documents")
    (folder / ".bashrc").write_text("export PATH\n")
    (folder / "Documents" / "thesis.tex").write_text("\\section{}\n")
    return folder


def test_force_never_replaces_a_folder_the_command_did_not_make(world, tmp_path):
    home = _home_like(tmp_path / "standin_home")
    before = snapshot(home)
    for argv in (["fpc-infer", "--checkpoint", world / "ckpt" / "tiny.pt", "--dataset", world / "data",
                  "--no-overlays"],
                 ["fpc-metrics", "eval", world / "infer", "--no-plots"]):
        proc = run_cli(*argv, "--out", home, "--force")
        assert_one_line_error(proc, str(home), "is not a folder this command made", RUN_MARKER, argv[0])
        assert snapshot(home) == before
    # a folder made by another command is not this one's either
    proc = run_cli("fpc-metrics", "eval", world / "infer", "--no-plots", "--out", tmp_path / "ev")
    assert proc.returncode == 0, proc.stderr[-2000:]
    eval_before = snapshot(tmp_path / "ev")
    proc = run_cli("fpc-infer", "--checkpoint", world / "ckpt" / "tiny.pt", "--dataset", world / "data",
                   "--no-overlays", "--out", tmp_path / "ev", "--force")
    assert_one_line_error(proc, "ev", "is not a folder this command made", "holds a run of fpc-metrics eval")
    assert snapshot(tmp_path / "ev") == eval_before
    # ... but its own earlier run is replaced
    proc = run_cli("fpc-metrics", "eval", world / "infer", "--out", tmp_path / "ev", "--force")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "ev" / "IoU_3D_AP_0.0-1.0.png").exists()


def test_datagen_render_never_writes_into_another_commands_run_and_marks_its_own(world, tmp_path):
    infer = tmp_path / "infer"
    shutil.copytree(world / "infer", infer)
    before = snapshot(infer)
    tiny = ["--scenes", "1", "--size", "64x48", "--quiet", "scene.views=1"]
    proc = run_cli("datagen", "render", "--out", infer, *tiny)
    assert_one_line_error(proc, str(infer), "holds a run of fpc-infer", RUN_MARKER)
    assert snapshot(infer) == before
    render = tmp_path / "render"
    proc = run_cli("datagen", "render", "--out", render, *tiny)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert run_command_of(render) == "datagen render"
    rendered = snapshot(render)
    proc = run_cli("datagen", "render", "--out", render, *tiny)        # a rerun resumes there
    assert proc.returncode == 0 and "1 already there" in proc.stdout, proc.stderr[-2000:]
    proc = run_cli("fpc-infer", "--checkpoint", world / "ckpt" / "tiny.pt", "--dataset", world / "data",
                   "--no-overlays", "--out", render, "--force")         # its --force spares a render
    assert_one_line_error(proc, str(render), "holds a run of datagen render")
    assert snapshot(render) == rendered


def test_out_dot_dot_with_force_is_refused_and_the_current_folder_survives(world, tmp_path):
    parent = _home_like(tmp_path / "work")
    sub = parent / "sub"
    sub.mkdir()
    before = snapshot(parent)
    for argv in (["fpc-metrics", "eval", world / "infer"], ["fpc-metrics", "compare", world / "ev0"]):
        proc = run_cli_in(sub, *argv, "--out", "..", "--force")
        assert_one_line_error(proc, str(parent), "is not a folder this command made", "fpc-metrics")
        assert snapshot(parent) == before


def test_a_root_or_home_folder_is_never_an_output(world, tmp_path, monkeypatch):
    home = _home_like(tmp_path / "home")
    monkeypatch.setenv("HOME", str(home))                 # every command below sees it
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "mpl"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    for out in (os.sep, str(home)):
        with pytest.raises(DataError, match="file-system root|home folder"):
            check_output_folder(out, reuse=True)
    before = snapshot(home)
    proc = run_cli("datagen", "render", "--scenes", "1", "--out", home, "--size", "64x48")
    assert_one_line_error(proc, str(home), "your home folder")
    proc = run_cli("fpc-metrics", "eval", world / "infer", "--out", os.sep, "--force")
    assert_one_line_error(proc, "the file-system root")
    proc = run_cli("fpc-metrics", "eval", world / "infer", "--out", home, "--force")
    assert_one_line_error(proc, str(home), "your home folder")
    assert snapshot(home) == before


def test_every_file_a_command_reads_is_an_input_the_output_may_not_hold(world, tmp_path):
    # fpc-infer --out = the folder of the checkpoint it reads
    ckpt_dir = tmp_path / "ckpts"
    ckpt_dir.mkdir()
    (ckpt_dir / "tiny.pt").write_bytes((world / "ckpt" / "tiny.pt").read_bytes())
    (ckpt_dir / RUN_MARKER).write_text('{"command": "fpc-infer"}\n')     # even one it "made"
    before = snapshot(ckpt_dir)
    proc = run_cli("fpc-infer", "--checkpoint", ckpt_dir / "tiny.pt", "--dataset", world / "data",
                   "--out", ckpt_dir, "--force")
    assert_one_line_error(proc, str(ckpt_dir), "overlap the input", "tiny.pt")
    assert snapshot(ckpt_dir) == before
    # a --decode-config inside --out
    out = tmp_path / "res"
    proc = run_cli("fpc-infer", "--checkpoint", world / "ckpt" / "tiny.pt", "--dataset", world / "data",
                   "--out", out, "--no-overlays")
    assert proc.returncode == 0, proc.stderr[-2000:]
    (out / "decode.yaml").write_text("min_area: 4\n")
    before = snapshot(out)
    proc = run_cli("fpc-infer", "--checkpoint", world / "ckpt" / "tiny.pt", "--dataset", world / "data",
                   "--out", out, "--force", "--decode-config", out / "decode.yaml")
    assert_one_line_error(proc, "overlap the input", "decode.yaml")
    assert snapshot(out) == before
    # fpc-train --force with backbone_weights (or its --config) under output_dir
    run = tmp_path / "run"
    proc = run_cli("fpc-train", *TINY_TRAIN, f"data.train={world / 'data'}", f"output_dir={run}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    torch.save(ResNetEncoder("resnet18").state_dict(), run / "imagenet.pth")
    (run / "my.yaml").write_text("seed: 3\n")
    before = snapshot(run)
    for extra in ([f"backbone_weights={run / 'imagenet.pth'}"], ["--config", run / "my.yaml"]):
        proc = run_cli("fpc-train", *TINY_TRAIN, f"data.train={world / 'data'}", f"output_dir={run}",
                       "--force", *extra)
        assert_one_line_error(proc, str(run), "overlap the input")
        assert snapshot(run) == before


def test_duplicate_keys_in_any_config_file_are_refused_with_their_lines(world, tmp_path):
    dup = tmp_path / "dup.yaml"
    dup.write_text("optim:\n  lr: 0.001\nseed: 1\noptim:\n  batch_size: 4\n")
    proc = run_cli("fpc-train", "--config", dup, f"data.train={world / 'data'}", f"output_dir={tmp_path / 'r'}")
    assert_one_line_error(proc, str(dup), "duplicate key 'optim'", "lines 1 and 4")
    nested = tmp_path / "nested.yaml"
    nested.write_text("min_area: 4\nseed: 0\nmin_area: 8\n")
    proc = run_cli("fpc-infer", "--checkpoint", world / "ckpt" / "tiny.pt", "--dataset", world / "data",
                   "--out", tmp_path / "o", "--decode-config", nested)
    assert_one_line_error(proc, str(nested), "duplicate key 'min_area'", "lines 1 and 3")
    render = tmp_path / "render.yaml"
    render.write_text("scene:\n  views: 2\n  views: 3\n")
    proc = run_cli("datagen", "render", "--scenes", "1", "--out", tmp_path / "d", "--config", render)
    assert_one_line_error(proc, str(render), "duplicate key 'views'", "lines 2 and 3")
    assert not any((tmp_path / n).exists() for n in ("r", "o", "d"))


def test_a_fifo_as_config_or_dataset_file_is_refused_not_waited_on(world, tmp_path):
    fifo = make_fifo(str(tmp_path / "config.yaml"))
    proc = run_cli("fpc-train", "--config", fifo, f"data.train={world / 'data'}",
                   f"output_dir={tmp_path / 'r'}", timeout=120)
    assert_one_line_error(proc, fifo, "FIFO")
    proc = run_cli("datagen", "render", "--scenes", "1", "--out", tmp_path / "d", "--config", fifo, timeout=120)
    assert_one_line_error(proc, fifo, "FIFO")
    data = tmp_path / "data"
    write_toy_dataset(data, 1, np.random.default_rng(4), size=(160, 120))
    label = data / "00000" / "0000_label.pkl"
    os.remove(label)
    make_fifo(str(label))
    proc = run_cli("fpc-infer", "--checkpoint", world / "ckpt" / "tiny.pt", "--dataset", data,
                   "--out", tmp_path / "o", "--no-overlays", timeout=120)
    assert_one_line_error(proc, str(label), "FIFO")
    assert not any((tmp_path / n).exists() for n in ("r", "d", "o"))


def test_a_symlink_loop_inside_a_dataset_is_walked_once(world, tmp_path):
    data = tmp_path / "data"
    write_toy_dataset(data, 3, np.random.default_rng(3), size=(160, 120))
    os.symlink("..", data / "00000" / "loop")          # 00000/loop -> data
    os.symlink(data / "00000", data / "again")          # a second way into 00000
    out = tmp_path / "o"
    proc = run_cli("fpc-infer", "--checkpoint", world / "ckpt" / "tiny.pt", "--dataset", data,
                   "--out", out, "--no-overlays", "--set", "min_area=4")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert sorted(n for n in os.listdir(out) if n.endswith(".pkl")) == sorted(
        n for n in os.listdir(world / "infer") if n.endswith(".pkl"))


def test_leftovers_of_killed_runs_are_cleaned_and_force_onto_a_symlink_leaves_none(world, tmp_path):
    out = tmp_path / "ev"
    # killed between the two renames of a replacement: no `ev`, the old run in `.old-ev-*`
    interrupted = tmp_path / ".old-ev-q1w2e3r4"
    interrupted.mkdir()
    (interrupted / "summary.csv").write_text("the old run\n")
    (interrupted / "evaluation.json").write_text("{}")        # an eval run from before markers
    remove_stale_temporaries(out)
    assert (out / "summary.csv").read_text() == "the old run\n" and not interrupted.exists()
    stale_tmp = tmp_path / ".tmp-ev-abcd1234"       # a killed run's unfinished folder (no live lock)
    stale_tmp.mkdir()
    (stale_tmp / "summary.csv").write_text("half\n")
    stale_old = tmp_path / ".old-ev-wxyz9876"       # a killed replacement's old folder
    stale_old.mkdir()
    unrelated = tmp_path / ".tmp-evening"           # not a temporary of this output: kept
    unrelated.mkdir()
    proc = run_cli("fpc-metrics", "eval", world / "infer", "--out", out, "--no-plots", "--force")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not stale_tmp.exists() and not stale_old.exists() and unrelated.exists()
    # --force onto a symlink: the link's folder gets the new run, nothing is left beside it
    link = tmp_path / "link"
    os.symlink(out, link)
    first = snapshot(out)
    proc = run_cli("fpc-metrics", "eval", world / "infer", "--out", link, "--force")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert os.path.islink(link) and os.path.realpath(link) == str(out)
    assert (out / "IoU_3D_AP_0.0-1.0.png").exists() and snapshot(out) != first
    assert [n for n in os.listdir(tmp_path) if n.startswith((".tmp-ev-", ".old-", ".tmp-link-"))] == []
