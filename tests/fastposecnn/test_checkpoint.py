import pytest
import torch

from nocs.errors import DataError
from fastposecnn.checkpoint import (FORMAT, checkpoint_dict, load_checkpoint, non_finite_parameters,
                                   save_checkpoint)
from fastposecnn.model import FastPoseCNN

TINY = {"pyramid_channels": 8, "segmentation_channels": 8, "separable": True}


def test_round_trip_rebuilds_the_same_model(tmp_path):
    torch.manual_seed(0)
    model = FastPoseCNN(**TINY).eval()
    path = tmp_path / "ckpt.pt"
    save_checkpoint(path, model, {"epoch": 4, "note": "x"})
    loaded, ckpt = load_checkpoint(path)
    assert loaded.config == model.config and ckpt["extra"] == {"epoch": 4, "note": "x"}
    assert not loaded.training
    x = torch.randn(1, 3, 32, 64)
    with torch.no_grad():
        a, b = model(x), loaded(x)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert [p.name for p in tmp_path.iterdir()] == ["ckpt.pt"]    # nothing left beside it


def test_checkpoint_of_another_class_table_is_refused(tmp_path):
    ckpt = checkpoint_dict(FastPoseCNN(**TINY))
    ckpt["class_names"] = ["BG", "bottle", "bowl", "camera", "can", "laptop", "mug", "teapot"]
    path = tmp_path / "other.pt"
    torch.save(ckpt, path)
    with pytest.raises(DataError, match=r"other.pt: checkpoint made for classes BG, .*teapot; its category table has BG, bottle"):
        load_checkpoint(path)


@pytest.mark.parametrize("content,match", [(b"garbage", "unreadable checkpoint"),
                                           (None, "checkpoint not found")])
def test_unreadable_or_missing_checkpoint(tmp_path, content, match):
    path = tmp_path / "c.pt"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(DataError, match=match):
        load_checkpoint(path)


class _Payload:
    def __reduce__(self):
        return (print, ("ran",))


def test_the_one_torch_file_reader_names_the_file_and_refuses_code(tmp_path, capsys):
    """Checkpoints, training states and weights files are read by load_torch_file: a directory,
    a pickle naming a callable and a missing file each give a DataError naming the path."""
    from fastposecnn.torch_files import load_torch_file
    (tmp_path / "d").mkdir()
    with pytest.raises(DataError, match=r"d: is a directory, not a weights file$"):
        load_torch_file(str(tmp_path / "d"), "weights file")
    path = tmp_path / "evil.pt"
    torch.save({"x": _Payload()}, path)
    with pytest.raises(DataError, match=r"evil.pt: unreadable training state \(UnpicklingError: "):
        load_torch_file(str(path), "training state")
    assert "ran" not in capsys.readouterr().out
    with pytest.raises(DataError, match=r"none.pt: nothing here$"):
        load_torch_file(str(tmp_path / "none.pt"), "checkpoint", missing="nothing here")
    with pytest.raises(DataError, match=r"evil.pt/x.pt: unreadable checkpoint \(Not a directory\)$"):
        load_torch_file(str(path / "x.pt"), "checkpoint")    # any other OSError: one line too


def test_foreign_torch_file_and_mismatched_weights(tmp_path):
    path = tmp_path / "sd.pt"
    torch.save({"weight": torch.zeros(3)}, path)
    with pytest.raises(DataError, match=f"not a {FORMAT} file"):
        load_checkpoint(path)
    ckpt = checkpoint_dict(FastPoseCNN(**TINY))
    ckpt["model_config"]["pyramid_channels"] = 16
    torch.save(ckpt, path)
    with pytest.raises(DataError, match="does not rebuild its model"):
        load_checkpoint(path)


@pytest.mark.parametrize("dtype", [torch.float16, torch.float32, torch.float64, torch.bfloat16])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_parameters_names_each_bad_tensor_in_every_float_type(dtype, bad):
    model = torch.nn.Sequential(torch.nn.Conv2d(3, 4, 1), torch.nn.BatchNorm2d(4)).to(dtype)
    assert non_finite_parameters(model) == []
    with torch.no_grad():
        model[0].weight[2, 1, 0, 0] = bad
        model[1].running_var[3] = bad
    assert non_finite_parameters(model) == ["0.weight", "1.running_var"]


def test_a_checkpoint_states_the_pose_decoding_of_each_mode(tmp_path):
    """extra.pose_from {rgb, rgbd}: fpc-infer's default (pose_from: null) per mode; a value the
    decode rule refuses is refused from the checkpoint too; none stated is the heads."""
    from fastposecnn.config import DECODE, checkpoint_decode

    model = FastPoseCNN(**TINY, nocs_head=True)
    path = tmp_path / "nocs.pt"
    save_checkpoint(path, model, {"pose_from": {"rgb": "heads", "rgbd": "nocs"}})
    _, ckpt = load_checkpoint(path)
    assert checkpoint_decode(DECODE, ckpt, modality="rgb")["pose_from"] == "heads"
    assert checkpoint_decode(DECODE, ckpt, modality="rgbd")["pose_from"] == "nocs"
    assert checkpoint_decode({**DECODE, "pose_from": "heads"}, ckpt, modality="rgbd")["pose_from"] == "heads"
    assert checkpoint_decode(DECODE, None, modality="rgbd")["pose_from"] == "heads"
    save_checkpoint(path, model, {"pose_from": {"rgbd": "umeyama"}})
    with pytest.raises(DataError, match="extra.pose_from.rgbd = 'umeyama': expected"):
        load_checkpoint(path)


def test_init_weights_may_add_the_nocs_head_only(tmp_path):
    from fastposecnn.checkpoint import init_from_checkpoint

    torch.manual_seed(0)
    plain = FastPoseCNN(**TINY)
    save_checkpoint(tmp_path / "plain.pt", plain)
    grown = FastPoseCNN(**TINY, nocs_head=True)
    fresh = {k: v.clone() for k, v in grown.state_dict().items()}
    assert init_from_checkpoint(grown, tmp_path / "plain.pt")["added_heads"] == ["nocs"]
    for name, value in grown.state_dict().items():
        expected = fresh[name] if ".nocs." in f".{name}" else plain.state_dict()[name]
        assert torch.equal(value, expected), name
    save_checkpoint(tmp_path / "grown.pt", grown)
    with pytest.raises(DataError, match="model.nocs_head: True there, False here"):
        init_from_checkpoint(FastPoseCNN(**TINY), tmp_path / "grown.pt")
