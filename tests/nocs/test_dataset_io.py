import pickle

import cv2
import numpy as np
import pytest

from nocs import dataset_io as io
from nocs.dataset_io import MetaLine
from nocs.errors import DataError
from nocs.label_io import load_label, save_label


def _write(path, data):
    path.write_bytes(data)
    return str(path)


def test_coord_round_trip_flips_z_and_keeps_background_zero(tmp_path):
    coord = np.zeros((4, 5, 3), np.float32)
    coord[1, 2] = [0.2, 0.4, 0.9]
    p = _write(tmp_path / "c.png", io.encode_coord(coord))
    raw = cv2.imread(p)[:, :, ::-1]                      # the convention's reader, by hand
    assert raw[1, 2].tolist() == [51, 102, 255 - 230]
    assert raw[0, 0].tolist() == [0, 0, 0]
    back = io.read_coord(p)
    np.testing.assert_allclose(back[1, 2], [51 / 255, 102 / 255, 230 / 255], atol=1e-6)
    assert np.all(back[0, 0] == 0)


def test_three_channel_depth_and_mask_variants(tmp_path):
    depth_mm = np.array([[0, 300], [1234, 65535]], np.uint16)
    bgr = np.zeros((2, 2, 3), np.uint8)
    bgr[:, :, 1] = depth_mm >> 8                          # G: high byte, R: low byte
    bgr[:, :, 2] = depth_mm & 255
    cv2.imwrite(str(tmp_path / "d3.png"), bgr)
    np.testing.assert_array_equal(io.read_depth(str(tmp_path / "d3.png")), depth_mm)
    _write(tmp_path / "d1.png", io.encode_depth(depth_mm))
    np.testing.assert_array_equal(io.read_depth(str(tmp_path / "d1.png")), depth_mm)
    mask = np.array([[1, 255], [2, 2]], np.uint8)
    cv2.imwrite(str(tmp_path / "m3.png"), np.stack([np.zeros_like(mask), np.zeros_like(mask), mask], -1))
    np.testing.assert_array_equal(io.read_mask(str(tmp_path / "m3.png")), mask)


def test_meta_camera_and_real_variants(tmp_path):
    p = tmp_path / "m.txt"
    p.write_text("1 6 03797390 abc\n2 0 distractor box\n\n3 1 bottle_red_stanford_norm\n")
    assert io.read_meta(str(p)) == [MetaLine(1, 6, "03797390/abc"), MetaLine(2, 0, "distractor/box"),
                                   MetaLine(3, 1, "bottle_red_stanford_norm")]
    assert io.format_meta(io.read_meta(str(p))).splitlines()[0] == "1 6 03797390 abc"
    p.write_text("1 x 02876657 a\n")
    with pytest.raises(DataError, match="m.txt: line 1"):
        io.read_meta(str(p))


def test_bad_images_name_the_file(tmp_path):
    p = _write(tmp_path / "x_color.png", b"not a png")
    with pytest.raises(DataError, match="x_color.png: unreadable image"):
        io.read_color(p)
    with pytest.raises(DataError, match="file not found"):
        io.read_mask(str(tmp_path / "none.png"))
    q = _write(tmp_path / "y.png", io.encode_color(np.zeros((10, 20, 3), np.uint8)))
    with pytest.raises(DataError, match="y.png: image is 20x10, expected 640x480"):
        io.read_color(q, size=(640, 480))


def _label(n=2):
    return {"class_ids": [1, 6][:n], "instance_ids": [3, 5][:n], "bboxes": np.zeros((n, 4)),
            "scales": np.ones(n), "rotations": np.tile(np.eye(3), (n, 1, 1)),
            "translations": np.zeros((n, 3)), "model_list": ["a", "b"][:n]}


def test_label_round_trip_and_defaults(tmp_path):
    save_label(str(tmp_path / "l.pkl"), _label())
    label = load_label(str(tmp_path / "l.pkl"))
    assert label["rotations"].dtype == np.float32 and label["bboxes"].dtype == np.int32
    assert label["handle_visibility"].tolist() == [1, 1]
    assert label["symmetry_orders"].tolist() == [0, 1]    # bottle continuous, mug with handle none


@pytest.mark.parametrize("change, message", [
    (lambda l: l.pop("rotations"), "missing key\\(s\\) rotations"),
    (lambda l: l.__setitem__("class_ids", [1, 9]), "unknown class id 9"),
    (lambda l: l["translations"].__setitem__((0, 0), np.nan), "translations holds non-finite"),
    (lambda l: l.__setitem__("scales", np.ones(3)), "scales has shape"),
    (lambda l: l.__setitem__("scales", np.zeros(2)), "scales must be positive"),
])
def test_bad_labels_are_one_line_errors(tmp_path, change, message):
    label = _label()
    change(label)
    p = tmp_path / "bad_label.pkl"
    p.write_bytes(pickle.dumps(label))
    with pytest.raises(DataError, match="bad_label.pkl: " + message):
        load_label(str(p))


def test_truncated_label_pickle(tmp_path):
    p = tmp_path / "t.pkl"
    p.write_bytes(pickle.dumps(_label())[:40])
    with pytest.raises(DataError, match="t.pkl: unreadable pickle"):
        load_label(str(p))


def test_find_views_both_layouts_and_skips_temporaries(tmp_path):
    for rel in ("train/00000/0000", "train/00000/0001", "real_test/scene_1/0000",
                "train/.tmp-00001-x/0000"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / (rel + "_color.png")).write_bytes(b"")
    views = io.find_views(str(tmp_path))
    assert [v[len(str(tmp_path)) + 1:] for v in views] == [
        "real_test/scene_1/0000", "train/00000/0000", "train/00000/0001"]


def test_data_error_survives_pickling_across_processes():
    err = pickle.loads(pickle.dumps(DataError("/a/b.png", "unreadable\n image")))
    assert str(err) == "/a/b.png: unreadable image" and err.path == "/a/b.png"
