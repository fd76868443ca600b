"""Training: the loss falls on a tiny set, runs are deterministic, resume continues the same run,
bad views are reported or skipped, the CLI writes its outputs."""

import csv
import hashlib
import os

import numpy as np
import pytest
import torch

from fastposecnn.config import train_config
from nocs.errors import DataError
from fastposecnn.checkpoint import load_checkpoint
from fastposecnn.cli import train_main
from fastposecnn.testing.toy_views import write_toy_dataset
from fastposecnn.training import train
from fastposecnn.training.state import load_state

TINY = ["data.size=[64,48]", "data.workers=0", "data.augment=null", "model.pyramid_channels=16",
        "model.segmentation_channels=16", "model.dropout=0.1", "optim.batch_size=2", "optim.lr=0.002",
        "schedule.log_every_steps=1", "schedule.val_every_steps=1000", "schedule.ckpt_every_steps=1000",
        "val.min_instance_area=4", "val.num_hypotheses=32", "loss.min_instance_area=2"]


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy_train")
    write_toy_dataset(root / "train", 4, np.random.default_rng(10), size=(128, 96))
    write_toy_dataset(root / "val", 2, np.random.default_rng(11), size=(128, 96))
    return root


def _cfg(toy, out, *extra):
    return train_config(None, TINY + [f"data.train={toy / 'train'}", f"data.val={toy / 'val'}",
                                                  f"output_dir={out}", *extra])


def _rows(out, kind="train"):
    with open(os.path.join(out, "log.csv"), newline="") as f:
        return [r for r in csv.DictReader(f) if r["kind"] == kind]


def test_few_steps_lower_the_loss_and_write_outputs(toy, tmp_path, capsys):
    out = tmp_path / "run"
    summary = train(_cfg(toy, out, "schedule.stage1_steps=10", "schedule.stage2_steps=4",
                         "data.val=null"))
    assert summary["steps"] == 14
    said = [l for l in capsys.readouterr().out.splitlines() if "step " in l and "val" in l]
    assert said == ["step 10 [mask] no validation set (data.val is null): no validation metrics "
                    "and no best.pt"]          # said once (validation points 10 and 14), no 'loss nan'
    rows = _rows(out)
    mask_ce = [float(r["mask_ce"]) for r in rows]
    assert np.mean(mask_ce[-3:]) < 0.8 * np.mean(mask_ce[:3])
    assert [r["stage"] for r in rows] == ["mask"] * 10 + ["all"] * 4
    assert all(float(r["quaternion"]) > 0 for r in rows[10:])
    for name in ("config.yaml", "run.json", "log.csv", "curves.png", "checkpoints/last.pt",
                 "checkpoints/last_state.pt"):
        assert os.path.isfile(out / name), name


def test_stage_one_trains_only_the_mask_branch(toy, tmp_path):
    out = tmp_path / "s1"
    train(_cfg(toy, out, "schedule.stage1_steps=2", "schedule.stage2_steps=0", "data.val=null"))
    state = load_state(out / "checkpoints" / "last_state.pt")
    torch.manual_seed(0)
    from fastposecnn.model import FastPoseCNN
    init = FastPoseCNN(**state["config"]["model"]).state_dict()
    changed = {k.split(".")[0] + "." + k.split(".")[1] for k, v in state["model"].items()
               if v.is_floating_point() and not torch.equal(v, init[k])}
    assert "decoders.mask" in changed and "heads.mask" in changed
    assert any(k.startswith("encoder.") for k in changed)
    assert not any(k.startswith(("decoders.rotation", "heads.size", "decoders.translation")) for k in changed)


def test_deterministic_and_resume_continues_the_same_run(toy, tmp_path):
    """Run c (stopped after step 3, then resumed) is a fresh run with run a's seed: equal
    weights prove both determinism on the CPU and an exact resume (optimiser, RNG, data order)."""
    steps = ["schedule.stage1_steps=2", "schedule.stage2_steps=3"]
    train(_cfg(toy, tmp_path / "a", *steps))
    train(_cfg(toy, tmp_path / "c", *steps, "schedule.stop_at_step=3"))
    assert load_state(tmp_path / "c" / "checkpoints" / "last_state.pt")["step"] == 3
    train(_cfg(toy, tmp_path / "c", *steps), resume=True)
    a, c = (load_state(tmp_path / x / "checkpoints" / "last_state.pt") for x in "ac")
    for k in a["model"]:
        assert torch.equal(a["model"][k], c["model"][k]), k
    assert a["step"] == c["step"] == 5
    assert a["optimizer"]["state"].keys() == c["optimizer"]["state"].keys()
    la, lc = _rows(tmp_path / "a"), _rows(tmp_path / "c")
    assert [r["loss"] for r in la] == [r["loss"] for r in lc] and len(la) == 5
    val = _rows(tmp_path / "a", "val")
    assert [int(r["step"]) for r in val] == [2, 5] and "3D25" in val[-1]
    assert os.path.isfile(tmp_path / "a" / "checkpoints" / "best.pt")
    with pytest.raises(DataError, match=r"another model config \(model.pyramid_channels 16 there, 8 here\)"):
        train(_cfg(toy, tmp_path / "c", *steps, "model.pyramid_channels=8"), resume=True)


def test_bad_view_raises_or_is_skipped(toy, tmp_path):
    data = tmp_path / "data"
    prefixes = write_toy_dataset(data, 3, np.random.default_rng(12), size=(64, 48))
    with open(prefixes[1] + "_color.png", "wb") as f:
        f.write(b"garbage")
    base = TINY + [f"data.train={data}", "schedule.stage1_steps=2", "schedule.stage2_steps=0",
                   "optim.batch_size=3"]
    with pytest.raises(DataError) as err:
        train(train_config(None, base + [f"output_dir={tmp_path / 'x'}"]))
    assert err.value.path == prefixes[1] + "_color.png" and "--skip-bad" in err.value.problem
    val = write_toy_dataset(tmp_path / "val", 2, np.random.default_rng(13), size=(64, 48))
    with open(val[0] + "_color.png", "wb") as f:
        f.write(b"garbage")
    with pytest.raises(DataError) as err:  # a bad validation view stops the run too
        train(train_config(None, [b for b in base if "stage1" not in b] + [
            "schedule.stage1_steps=1", f"data.val={tmp_path / 'val'}", f"output_dir={tmp_path / 'v'}",
            f"data.train={toy / 'train'}"]))
    assert err.value.path == val[0] + "_color.png"
    summary = train(train_config(None, base + [f"output_dir={tmp_path / 'y'}", "data.skip_bad=true",
                                                          f"data.val={tmp_path / 'val'}"]))
    assert summary["skipped"] == 2 and summary["steps"] == 2


def _exit_code(argv):
    with pytest.raises(SystemExit) as ex:
        train_main(argv)
    return ex.value.code


def test_cli_errors_and_run(toy, tmp_path, capsys):
    assert _exit_code(["no.such.key=1"]) == 2
    assert "unknown config key" in capsys.readouterr().err
    assert _exit_code(TINY[:1]) == 2
    assert "data.train" in capsys.readouterr().err
    if not torch.cuda.is_available():
        assert _exit_code(["device=cuda", f"data.train={toy / 'train'}", f"output_dir={tmp_path / 'g'}"]) == 2
        assert "no CUDA device" in capsys.readouterr().err
    with pytest.raises(SystemExit) as ex:
        train_main([f"data.train={tmp_path / 'missing'}", f"output_dir={tmp_path / 'o'}"])
    assert ex.value.code == 2 and "not a directory" in capsys.readouterr().err
    out = tmp_path / "cli"
    assert train_main(TINY + [f"data.train={toy / 'train'}", f"output_dir={out}", "schedule.stage1_steps=1",
                              "schedule.stage2_steps=1"]) == 0
    assert "trained 2 steps" in capsys.readouterr().out


def test_checkpoint_round_trips_through_fpc_infer(toy, tmp_path):
    from fastposecnn.checkpoint import load_checkpoint
    from fastposecnn.cli import infer_main
    from nocs.results_io import load_result

    out = tmp_path / "rt"
    train(_cfg(toy, out, "schedule.stage1_steps=1", "schedule.stage2_steps=1", "data.val=null"))
    model, ckpt = load_checkpoint(out / "checkpoints" / "last.pt")
    state = load_state(out / "checkpoints" / "last_state.pt")
    for k, v in model.state_dict().items():
        assert torch.equal(v, state["model"][k]), k
    assert ckpt["extra"]["step"] == 2
    res = tmp_path / "infer"
    assert infer_main(["--checkpoint", str(out / "checkpoints" / "last.pt"), "--dataset", str(toy / "val"),
                       "--out", str(res), "--intrinsics", "camera", "--size", "64x48", "--no-overlays"]) == 0
    files = sorted(res.glob("results_*.pkl"))
    assert len(files) == 2
    r = load_result(files[0])
    assert len(r["gt_class_ids"]) >= 1 and r["pred_RTs"].shape[1:] == (4, 4)


def test_mask_stage_forward_runs_only_the_mask_branch():
    from fastposecnn.model import FastPoseCNN
    from fastposecnn.training.stages import stage_forward

    model = FastPoseCNN(pyramid_channels=16, segmentation_channels=16).eval()
    ran = []
    for name, dec in model.decoders.items():
        dec.register_forward_hook(lambda m, i, o, name=name: ran.append(name))
    x = torch.randn(2, 3, 50, 70)
    with torch.no_grad():
        mask_only = stage_forward(model, x, "mask")
        assert ran == ["mask"] and list(mask_only) == ["mask"]
        assert torch.allclose(mask_only["mask"], model(x)["mask"], atol=1e-5)


def test_backbone_weights_flag_loads_the_file_or_names_it(toy, tmp_path, capsys):
    bad = tmp_path / "resnet18.pth"
    bad.write_bytes(b"not a state dict")
    with pytest.raises(SystemExit) as err:
        train_main(TINY + [f"data.train={toy / 'train'}", f"output_dir={tmp_path / 'o'}",
                           "--backbone-weights", str(bad)])
    assert err.value.code == 2 and "resnet18.pth" in capsys.readouterr().err


def test_overrides_may_come_before_and_after_flags(toy, tmp_path, capsys):
    """`fpc-train a=1 --resume b=2`: both overrides reach the config (the second one here is the
    missing run folder that --resume then names)."""
    with pytest.raises(SystemExit) as ex:
        train_main([f"data.train={toy / 'train'}", "--resume", f"output_dir={tmp_path / 'none'}"])
    err = capsys.readouterr().err
    assert ex.value.code == 2 and "nothing to resume" in err and "none" in err


def test_init_weights_starts_from_a_checkpoint_and_records_it(toy, tmp_path):
    """init_weights=CKPT: the run's first weights are the checkpoint's (zero steps keep them
    exactly), the checkpoint is recorded with its sha256; another model config is refused."""
    first = tmp_path / "first"
    train(_cfg(toy, first, "schedule.stage1_steps=0", "schedule.stage2_steps=3", "data.val=null"))
    source = first / "checkpoints" / "last.pt"
    second = tmp_path / "second"
    train(_cfg(toy, second, "schedule.stage1_steps=0", "schedule.stage2_steps=1", "data.val=null",
               "optim.lr=1e-12", "optim.warmup_steps=0", f"init_weights={source}"))
    start, _ = load_checkpoint(source)
    after, ckpt = load_checkpoint(second / "checkpoints" / "last.pt")
    for (name, a), b in zip(start.state_dict().items(), after.state_dict().values()):
        if a.is_floating_point() and "running" not in name and "num_batches" not in name:
            assert torch.allclose(a, b, atol=1e-6), name
    init = ckpt["extra"]["init_from"]
    assert init["file"] == "last.pt" and init["step"] == 3
    assert init["sha256"] == hashlib.sha256(source.read_bytes()).hexdigest()
    # the training data: data.train's kind (nocs.dataset_kind), and what the start was trained on
    own = {"path": os.path.abspath(toy / "train"), "kind": "renders"}
    assert load_checkpoint(source)[1]["extra"]["training_data"] == [own]
    assert ckpt["extra"]["training_data"] == [own, {**own, "via": "init_weights"}]
    with pytest.raises(DataError, match="another model config .model.pyramid_channels"):
        train(_cfg(toy, tmp_path / "third", "schedule.stage2_steps=1", "data.val=null",
                   "model.pyramid_channels=8", f"init_weights={source}"))
    with pytest.raises(DataError, match="init_weights"):
        _cfg(toy, tmp_path / "fourth", f"init_weights={source}", "backbone_weights=imagenet")


@pytest.mark.parametrize("backbone", ["resnet18", "mobilenet_v2"])
def test_every_gradient_has_its_parameters_strides(toy, tmp_path, backbone):
    """DDP's bucket views take each parameter's strides: a gradient of other strides (channels_last
    ones from the images' (B, H, W, 3) layout, e.g. MobileNetV2's depthwise weights) made torchrun
    warn 'Grad strides do not match bucket view strides' and copy every step. The trainer lays
    the model out for DDP under torchrun (lay_out_for_ddp; test_ddp.py runs two ranks)."""
    from fastposecnn.data.collate import batch_to, collate
    from fastposecnn.training.trainer import Trainer, lay_out_for_ddp
    trainer = Trainer(_cfg(toy, tmp_path / "o", f"model.backbone={backbone}", "schedule.stage1_steps=1",
                           "schedule.stage2_steps=1"))
    lay_out_for_ddp(trainer.model)
    batch = batch_to(collate([trainer.train_set[i] for i in range(2)]), trainer.device)
    for stage in ("mask", "all"):
        if trainer.stage != stage:
            trainer.enter_stage(stage)
        trainer.train_step(batch)
        grads = [(n, p) for n, p in trainer.model.named_parameters() if p.requires_grad]
        assert grads and all(p.grad is not None for _, p in grads)
        mismatched = [n for n, p in grads if p.grad.stride() != p.stride()]
        assert mismatched == [], (stage, mismatched[:5])
