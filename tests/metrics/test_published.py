import pytest
import yaml

from metrics.compare.published import (DATASETS, MODALITIES, PUBLISHED_PATH, load_published, select)
from nocs.errors import DataError


@pytest.fixture(scope="module")
def table():
    return load_published()


def _by(table, dataset, label):
    hits = [e for e in table.entries if e.dataset == dataset and e.label == label]
    assert len(hits) == 1, (dataset, label)
    return hits[0]


def test_the_shipped_file_holds_the_field_with_sources(table):
    assert len(table.entries) >= 25
    for e in table.entries:
        assert e.dataset in DATASETS and e.modality in MODALITIES and e.source and e.verification
        assert e.training_data and e.mean
    rgb = {e.method for e in table.entries if e.modality == "rgb" and e.dataset == "REAL275"}
    rgbd = {e.method for e in table.entries if e.modality == "rgbd" and e.dataset == "REAL275"}
    assert {"MSOS", "OLD-Net", "CenterSnap", "FAP-Net", "DMSR", "LaPose", "MonoDiff9D", "GIVEPose",
            "YOPO", "FastPoseCNN"} <= rgb
    assert {"NOCS", "SPD", "DualPoseNet", "HS-Pose", "IST-Net", "AG-Pose"} <= rgbd
    assert table.not_recorded and all(n["reason"] for n in table.not_recorded)


def test_paper_numbers_are_recorded_exactly(table):
    fpc = _by(table, "CAMERA25", "FastPoseCNN (paper)")
    assert fpc.mean == {"3D25": 66.69, "3D50": 32.33, "5°5cm": 67.16, "10°5cm": 84.14, "10°10cm": 91.02}
    assert fpc.value("5°5cm", "bottle") == 77.15 and fpc.value("3D50", "camera") == 39.53
    assert fpc.metric_kind == "fraction" and fpc.modality == "rgb"
    nocs = _by(table, "CAMERA25", "NOCS (in FastPoseCNN's table)")
    assert nocs.value("3D50") == 87.58 and nocs.value("10°10cm", "mug") == 14.28
    assert _by(table, "REAL275", "FastPoseCNN (paper)").mean == {"3D50": 7.18, "5°5cm": 5.18}


def test_disagreeing_sources_are_both_kept(table):
    paper = _by(table, "REAL275", "NOCS (paper, 128 bins)")
    rerun = _by(table, "REAL275", "NOCS (32 bins, with SPD's added metrics)")
    assert paper.value("3D50") == 80.5 and rerun.value("3D50") == 78.0
    assert paper.value("3D75") is None and rerun.value("3D75") == 30.1
    yopo = _by(table, "REAL275", "YOPO (Swin-L*, fine-tuned on REAL)")
    assert yopo.value("3D50") == 79.6 and "79.1" in yopo.note     # superseded page version noted


# Looser thresholds cannot give a lower AP; the one exception is a compilation's own typo,
# kept as printed and explained in the entry's note.
LOOSER = [("3D75", "3D50"), ("3D50", "3D25"), ("5°2cm", "5°5cm"), ("5°5cm", "5°10cm"),
          ("10°2cm", "10°5cm"), ("10°5cm", "10°10cm"), ("5°2cm", "10°2cm"), ("5°5cm", "10°5cm"),
          ("5°10cm", "10°10cm"), ("10°10cm", "10°"), ("10°10cm", "10cm"), ("5°", "10°"),
          ("2cm", "10cm")]
KNOWN_TYPOS = {("NOCS (32 bins, with SPD's added metrics)", "5°5cm", "5°10cm")}


def test_every_entry_is_monotone_in_its_thresholds(table):
    for e in table.entries:
        for tight, loose in LOOSER:
            a, b = e.value(tight), e.value(loose)
            if a is None or b is None or a <= b:
                continue
            assert (e.label, tight, loose) in KNOWN_TYPOS, (e.dataset, e.label, tight, loose)
            assert "mistyped" in e.note


def test_select_filters_by_dataset_modality_and_method(table):
    rgb = select(table, "REAL275", "rgb")
    assert rgb and all(e.modality == "rgb" and e.dataset == "REAL275" for e in rgb)
    some = select(table, "all", None, ["yopo", "FastPoseCNN"])
    assert {e.method for e in some} == {"YOPO", "FastPoseCNN"}
    assert {e.dataset for e in some} == {"CAMERA25", "REAL275"}
    assert select(table, "CAMERA25", None, ["YOPO"]) == []
    with pytest.raises(DataError, match="no published entry for method 'teapotnet'"):
        select(table, "all", None, ["TeapotNet"])
    with pytest.raises(DataError, match="--modality: unknown modality 'depth'"):
        select(table, "all", "depth")
    with pytest.raises(DataError, match="--dataset: unknown dataset 'KITTI'"):
        select(table, "KITTI")


GOOD = {"method": "M", "dataset": "REAL275", "modality": "rgb", "training_data": "x", "training_sets": "unknown",
        "iou_variant": "reference", "pose_mode": "pose-only", "metric_kind": "ap", "source": "s",
        "verified": "primary", "verification": "v", "mean": {"3D50": 10.0}}


def _write(tmp_path, entries, text=None):
    path = tmp_path / "published.yaml"
    path.write_text(text if text is not None else yaml.safe_dump({"entries": entries}, allow_unicode=True),
                    encoding="utf-8")
    return path


@pytest.mark.parametrize("change,message", [
    ({"mean": None}, "entry 0 (M, REAL275): missing mean"),
    ({"modality": "depth"}, "modality 'depth' is not one of rgb, rgbd"),
    ({"dataset": "KITTI"}, "dataset 'KITTI' is not one of"),
    ({"mean": {"3D55": 1.0}}, "unknown metric '3D55'"),
    ({"mean": {"3D50": 120}}, "3D50 = 120 is not a percentage"),
    ({"mean": {"3D50": "high"}}, "is not a percentage"),
    ({"verified": True}, "verified 'True' is not one of primary, compilation, unverified"),
    ({"classes": {"teapot": {"3D50": 1.0}}}, "unknown class 'teapot'"),
    ({"year": 2020}, "unknown key 'year'"),
    ({"training_sets": "REAL+COCO"}, "training_sets 'REAL+COCO' is not one of CAMERA, CAMERA+REAL, unknown"),
])
def test_malformed_entries_fail_with_the_file_entry_and_problem(tmp_path, change, message):
    entry = {**GOOD, **change}
    entry = {k: v for k, v in entry.items() if v is not None}
    path = _write(tmp_path, [entry])
    with pytest.raises(DataError) as err:
        load_published(path)
    assert str(err.value).startswith(str(path)) and message in str(err.value)
    assert "\n" not in str(err.value)


def test_training_sets_are_recorded_where_the_source_states_them(table):
    """Only rows whose training_data names the sets carry them; the rest stay unknown."""
    by = {(e.label, e.dataset): e.training_sets for e in table.entries}
    assert by[("FastPoseCNN (paper)", "CAMERA25")] == "CAMERA"
    assert by[("FastPoseCNN (paper)", "REAL275")] == "CAMERA+REAL"
    assert by[("AG-Pose (DINOv2)", "REAL275")] == "CAMERA+REAL"
    assert by[("HS-Pose (README re-run)", "REAL275")] == "unknown"
    for e in table.entries:
        stated = "not stated" not in e.training_data
        assert (e.training_sets != "unknown") == stated, e.label


def test_unreadable_and_duplicate_files_fail(tmp_path):
    with pytest.raises(DataError, match="cannot read published numbers"):
        load_published(_write(tmp_path, None, text="entries: [unclosed"))
    with pytest.raises(DataError, match="expected a mapping with a list 'entries'"):
        load_published(_write(tmp_path, None, text="- just a list"))
    with pytest.raises(DataError, match="appears twice"):
        load_published(_write(tmp_path, [GOOD, GOOD]))
    with pytest.raises(DataError, match="cannot read"):
        load_published(tmp_path / "missing.yaml")
    assert load_published(_write(tmp_path, [GOOD])).entries[0].label == "M"
    assert PUBLISHED_PATH.endswith("published.yaml")
