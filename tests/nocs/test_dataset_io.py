import json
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


def test_camera_three_channel_depth_hole_value_reads_as_zero(tmp_path):
    depth_mm = np.array([[32001, 700], [32000, 32002]], np.uint16)
    bgr = np.zeros((2, 2, 3), np.uint8)
    bgr[:, :, 1], bgr[:, :, 2] = depth_mm >> 8, depth_mm & 255
    cv2.imwrite(str(tmp_path / "d.png"), bgr)
    assert io.read_depth(str(tmp_path / "d.png")).tolist() == [[0, 700], [32000, 32002]]
    # a uint16 PNG keeps 32001: only the 3-channel CAMERA form uses it as the hole mark
    _write(tmp_path / "u.png", io.encode_depth(depth_mm))
    assert io.read_depth(str(tmp_path / "u.png"))[0, 0] == 32001


def test_dataset_intrinsics_explicit_then_manifest_then_file_then_layout(tmp_path):
    from nocs.cameras import CAMERA, REAL
    root = tmp_path / "data"
    (root / "00000").mkdir(parents=True)
    assert io.dataset_intrinsics(str(root)) == CAMERA
    assert io.dataset_intrinsics(str(root), size=(320, 240)) == CAMERA.resized(320, 240)
    real = tmp_path / "Real" / "test"
    (real / "scene_3").mkdir(parents=True)
    k, source = io.dataset_intrinsics(str(tmp_path / "Real"), with_source=True)
    assert k == REAL and "scene_<n>" in source
    assert io.dataset_intrinsics(str(real / "scene_3")) == REAL
    (root / io.INTRINSICS_FILE_NAME).write_text("600 0 320\n0 601 240\n0 0 1\n")
    k = io.dataset_intrinsics(str(root), size=(640, 480))
    assert (k.fx, k.fy, k.cx, k.cy) == (600, 601, 320, 240)
    (root / io.INTRINSICS_FILE_NAME).write_text("500 501 300 200\n")
    assert io.dataset_intrinsics(str(root)).fx == 500
    (root / io.MANIFEST_NAME).write_text(json.dumps({"intrinsics": REAL.resized(320, 240).as_dict()}))
    assert io.dataset_intrinsics(str(root)) == REAL.resized(320, 240)
    assert io.read_manifest_intrinsics(str(root)) == REAL.resized(320, 240)
    assert io.dataset_intrinsics(str(root), "camera") == CAMERA            # explicit wins
    assert io.dataset_intrinsics(str(root), "1,2,3,4").cy == 4
    with pytest.raises(DataError, match="intrinsics 'nope'"):
        io.dataset_intrinsics(str(root), "nope")
    (root / io.MANIFEST_NAME).unlink()
    (root / io.INTRINSICS_FILE_NAME).write_text("500 501\n")
    with pytest.raises(DataError, match="intrinsics.txt: expected 'fx fy cx cy'"):
        io.dataset_intrinsics(str(root))


def test_spd_labels_are_normalised_on_load(tmp_path):
    """object-deformnet writes `size` (not `sizes`) and `poses` [[s R, t]]: readers see ours."""
    R = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    sizes = np.array([[0.5, 0.6, 0.62], [0.3, 0.9, 0.3]])
    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[0, :3, :3], poses[0, :3, 3] = 0.2 * R, [0.1, 0, 0.8]
    poses[1, :3, :3], poses[1, :3, 3] = 0.3 * np.eye(3), [-0.1, 0.1, 1.0]
    spd = {"class_ids": np.array([1, 3]), "instance_ids": [1, 2], "bboxes": np.zeros((2, 4), np.int32),
           "model_list": ["a", "b"], "size": sizes, "poses": poses, "handle_visibility": np.ones(2)}
    p = tmp_path / "spd_label.pkl"
    p.write_bytes(pickle.dumps(spd))
    label = load_label(str(p))
    np.testing.assert_allclose(label["sizes"], sizes)
    np.testing.assert_allclose(label["scales"], [0.2, 0.3], rtol=1e-6)
    np.testing.assert_allclose(label["rotations"][0], R, atol=1e-6)
    np.testing.assert_allclose(label["translations"][1], [-0.1, 0.1, 1.0], atol=1e-6)
    assert label["class_ids"] == [1, 3]
    # with scales / rotations / translations present they are kept as written (SPD writes both)
    spd.update(scales=np.array([0.25, 0.3]), rotations=np.tile(np.eye(3), (2, 1, 1)),
               translations=np.zeros((2, 3)))
    p.write_bytes(pickle.dumps(spd))
    assert load_label(str(p))["scales"].tolist() == pytest.approx([0.25, 0.3])
    spd["poses"] = poses[:, :3]
    p.write_bytes(pickle.dumps(spd))
    with pytest.raises(DataError, match="poses has shape"):
        load_label(str(p))


def test_coord_foreground_hint_gives_the_same_bytes():
    rng = np.random.default_rng(1)
    coord = np.zeros((30, 40, 3), np.float32)
    coord[5:20, 8:30] = rng.random((15, 22, 3)).astype(np.float32)
    coord[6, 9] = [0.0, 0.0, 0.0]                       # inside the hint but all zero: background
    coord[7, 10] = [-0.001, 0.0, 0.5]
    hint = np.zeros((30, 40), bool)
    hint[5:20, 8:30] = True
    assert io.encode_coord(coord, foreground=hint) == io.encode_coord(coord)
    raw = cv2.imdecode(np.frombuffer(io.encode_coord(coord, foreground=hint), np.uint8), cv2.IMREAD_COLOR)
    assert raw[6, 9].tolist() == [0, 0, 0] and raw[7, 10].tolist() == [255 - 128, 0, 0]


def test_view_writers_decode_as_opencvs_own_files_did():
    """colour, mask, depth and NOCS files (nocs.png) decode to the pixels that OpenCV's encoder,
    the writer until 2026-12, gave for the same arrays."""
    rng = np.random.default_rng(5)
    rgb = rng.integers(0, 256, (48, 64, 3)).astype(np.uint8)
    mask = np.full((48, 64), 255, np.uint8)
    mask[10:30, 5:40] = 3
    depth_mm = rng.integers(0, 65536, (48, 64)).astype(np.uint16)
    coord = np.where(mask[..., None] == 3, rng.random((48, 64, 3)), 0).astype(np.float32)
    quantised = np.clip(coord * 255 + 0.5, 0, 255).astype(np.uint8)      # x, y, z rounded
    bgr = np.stack([255 - quantised[..., 2], quantised[..., 1], quantised[..., 0]], -1)
    opencv = {"color": rgb[:, :, ::-1], "mask": mask, "depth": depth_mm,
              "coord": np.where(mask[..., None] == 3, bgr, 0).astype(np.uint8)}
    ours = {"color": io.encode_color(rgb), "mask": io.encode_mask(mask),
            "depth": io.encode_depth(depth_mm), "coord": io.encode_coord(coord)}
    for kind, data in ours.items():
        decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        ok, theirs = cv2.imencode(".png", opencv[kind])
        expected = cv2.imdecode(theirs, cv2.IMREAD_UNCHANGED)
        assert decoded.dtype == expected.dtype, kind
        np.testing.assert_array_equal(decoded, expected, err_msg=kind)


def test_a_pool_of_camera_and_real_views_reads_each_with_its_layouts_camera(tmp_path):
    """No file states a camera (the NOCS release): the layout rule applies per view, so a pool of
    CAMERA train and REAL train gives CAMERA's views CAMERA's camera and REAL's views REAL's."""
    camera, real = tmp_path / "CAMERA" / "train", tmp_path / "Real" / "train"
    for scene in (camera / "00000", camera / "00001", real / "scene_1", real / "scene_2"):
        scene.mkdir(parents=True)
    pool = tmp_path / "pool"
    pool.mkdir()
    (pool / "camera_train").symlink_to(camera)
    (pool / "real_train").symlink_to(real)

    def fx(root, view):
        return io.dataset_intrinsics(io.camera_folder(str(view), str(root))).fx

    assert fx(pool, pool / "camera_train" / "00001" / "0000") == 577.5
    assert fx(pool, pool / "real_train" / "scene_2" / "0000") == pytest.approx(591.0125)
    assert fx(camera, camera / "00000" / "0003") == 577.5
    assert fx(real, real / "scene_1" / "0003") == pytest.approx(591.0125)
    # a file that states a camera still wins over the layout rule
    (real / "intrinsics.txt").write_text("500 500 319.5 239.5\n")
    assert fx(pool, pool / "real_train" / "scene_2" / "0000") == 500.0
