import pickle

import numpy as np
import pytest

from nocs.errors import DataError
from nocs.pose import make_RT
from nocs.results_io import load_result, save_result, validate_result


def _result(n_gt=2, n_pred=1):
    RT = make_RT(0.2, np.eye(3), [0, 0, 1])
    return {
        "image_id": 3, "image_path": "scene/0003",
        "gt_class_ids": np.arange(1, n_gt + 1), "gt_bboxes": np.zeros((n_gt, 4)),
        "gt_RTs": np.tile(RT, (n_gt, 1, 1)), "gt_scales": np.full((n_gt, 3), 0.5),
        "pred_class_ids": np.ones(n_pred, int), "pred_bboxes": np.zeros((n_pred, 4)),
        "pred_RTs": np.tile(RT, (n_pred, 1, 1)), "pred_scores": np.full(n_pred, 0.7),
        "pred_scales": np.full((n_pred, 3), 0.5),
    }


def test_round_trip_and_default_handle_visibility(tmp_path):
    path = tmp_path / "results_0.pkl"
    save_result(path, _result())
    r = load_result(path)
    np.testing.assert_array_equal(r["gt_handle_visibility"], [1, 1])
    assert r["gt_RTs"].dtype == np.float64 and r["pred_class_ids"].dtype == np.int64


def test_empty_result_is_valid():
    r = validate_result(_result(0, 0), "p")
    assert r["gt_RTs"].shape == (0, 4, 4) and r["pred_scales"].shape == (0, 3)


@pytest.mark.parametrize("change,message", [
    (lambda r: r.pop("pred_RTs"), "missing key"),
    (lambda r: r.update(pred_scores=np.zeros(3)), "pred_scores has shape"),
    (lambda r: r["gt_RTs"].__setitem__((0, 0, 3), np.nan), "non-finite"),
    (lambda r: r["gt_RTs"].__setitem__((1, 3, 0), 0.5), "last row"),
    (lambda r: r["pred_RTs"].__setitem__((0, slice(0, 3), slice(0, 3)), 0.0), "zero or negative"),
    (lambda r: r["gt_scales"].__setitem__((0, 1), 0.0), "zero or negative extent"),
    (lambda r: r.update(gt_class_ids=np.array([1, 9])), "unknown class id 9"),
])
def test_bad_results_name_the_file_and_the_problem(change, message):
    r = _result()
    change(r)
    with pytest.raises(DataError, match=message) as err:
        validate_result(r, "some/results_1.pkl")
    assert str(err.value).startswith("some/results_1.pkl: ") and "\n" not in str(err.value)


def test_truncated_and_non_dict_pickles(tmp_path):
    path = tmp_path / "results_t.pkl"
    path.write_bytes(pickle.dumps(_result())[:50])
    with pytest.raises(DataError, match="unreadable pickle"):
        load_result(path)
    path.write_bytes(pickle.dumps([1, 2]))
    with pytest.raises(DataError, match="must be a dict"):
        load_result(path)
    with pytest.raises(DataError, match="not found"):
        load_result(tmp_path / "nope.pkl")


def test_python2_pickles_are_read_with_latin1(tmp_path):
    # protocol 2 as Python 2 writes it: a dict with a byte string key 'k' -> non-ASCII str value
    data = b"\x80\x02}q\x00U\x01kq\x01U\x02\xe9\xe9q\x02s."
    path = tmp_path / "results_py2.pkl"
    path.write_bytes(data)
    with pytest.raises(DataError, match="missing key"):          # read, then validated
        load_result(path)


def test_gt_fields_of_an_spd_label(tmp_path):
    """fpc-infer --dataset takes its GT through load_label + gt_fields_from_label: SPD's `size`
    and `poses` give gt_scales and gt_RTs."""
    from nocs.label_io import load_label
    from nocs.results_io import gt_fields_from_label
    poses = np.stack([make_RT(0.2, np.eye(3), [0.1, 0.0, 0.8]), make_RT(0.3, np.eye(3), [0.0, 0.1, 1.0])])
    size = np.array([[0.5, 0.6, 0.62], [0.3, 0.9, 0.3]])
    spd = {"class_ids": np.array([1, 6]), "instance_ids": [1, 2], "bboxes": np.zeros((2, 4), np.int32),
           "model_list": ["a", "b"], "size": size, "poses": poses, "handle_visibility": np.array([1, 0])}
    path = tmp_path / "0000_label.pkl"
    path.write_bytes(pickle.dumps(spd))
    gt = gt_fields_from_label(load_label(str(path)), str(path))
    np.testing.assert_allclose(gt["gt_scales"], size)
    np.testing.assert_allclose(gt["gt_RTs"], poses, atol=1e-6)
    assert gt["gt_handle_visibility"].tolist() == [1, 0]


def test_the_view_label_reader_estimates_missing_sizes_reading_the_mask_itself(tmp_path):
    """load_view_label without a mask reads `<view>_mask.png` for the estimate (as scoring calls
    it) and gives what it gives with the mask passed in (as training calls it)."""
    from nocs.dataset_io import encode_coord, encode_mask
    from nocs.label_io import load_view_label
    mask = np.full((8, 10), 255, np.uint8)
    mask[2:6, 1:5] = 1
    coord = np.zeros((8, 10, 3), np.float32)
    coord[mask == 1] = np.linspace([0.3, 0.2, 0.4], [0.7, 0.8, 0.6], 16)
    prefix = str(tmp_path / "0000")
    (tmp_path / "0000_mask.png").write_bytes(encode_mask(mask))
    (tmp_path / "0000_coord.png").write_bytes(encode_coord(coord))
    label = {"class_ids": [1], "instance_ids": [1], "bboxes": np.array([[2, 1, 6, 5]]),
             "model_list": ["a"], "poses": make_RT(0.2, np.eye(3), [0.0, 0.0, 0.7])[None]}
    (tmp_path / "0000_label.pkl").write_bytes(pickle.dumps(label))
    sizes = load_view_label(prefix)["sizes"]
    np.testing.assert_allclose(sizes, load_view_label(prefix, mask)["sizes"])
    expected = np.array([0.4, 0.6, 0.2]) / np.linalg.norm([0.4, 0.6, 0.2])
    np.testing.assert_allclose(sizes[0], expected, atol=0.01)
    (tmp_path / "0000_coord.png").unlink()
    with pytest.raises(DataError, match="no 'sizes' and no 0000_coord.png"):
        load_view_label(prefix)
