import pytest
import torch

from nocs.errors import DataError
from fastposecnn.checkpoint import FORMAT, checkpoint_dict, load_checkpoint, save_checkpoint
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
