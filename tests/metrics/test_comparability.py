from metrics.compare.comparability import Settings, comparability, run_settings

REF = Settings("ap", "reference", "pose-only")
PER_AXIS = Settings("ap", "per-axis", "pose-only")


def test_same_settings_are_comparable():
    assert comparability(REF, Settings("ap", "reference", "pose-only"), "3D50") == ("yes", "")
    assert comparability(REF, Settings("ap", "reference", "pose-only"), "10°10cm")[0] == "yes"


def test_a_fraction_is_never_comparable_with_ap():
    status, reason = comparability(REF, Settings("fraction", "reference", "pose-only"), "5°5cm")
    assert status == "no" and "fraction" in reason


def test_3d_metrics_need_the_same_iou_variant():
    assert comparability(REF, PER_AXIS, "3D50") == ("no", "3D IoU per-axis vs reference")
    assert comparability(REF, Settings("ap", "unknown", "pose-only"), "3D75")[0] == "unknown"


def test_pose_metrics_need_the_same_pose_mode():
    assert comparability(REF, Settings("ap", "reference", "with-detection"), "5°2cm")[0] == "no"
    assert comparability(REF, Settings("ap", "reference", "unknown"), "10°")[0] == "unknown"
    # same pose mode, pre-filter with the other IoU: close, not equal
    assert comparability(REF, PER_AXIS, "5°5cm")[0] == "approx"
    assert comparability(REF, Settings("ap", "unknown", "pose-only"), "10cm")[0] == "approx"
    with_det = Settings("ap", "reference", "with-detection")
    assert comparability(with_det, Settings("ap", "per-axis", "with-detection"), "5°5cm")[0] == "yes"


def test_a_mean_over_other_classes_is_not_comparable():
    subset = run_settings({"iou_variant": "reference", "pose_mode": "pose-only", "classes": [1, 6]})
    assert comparability(subset, REF, "3D50") == ("no", "mean over 2 vs 6 classes")
    assert comparability(subset, REF, "3D50", "bottle")[0] == "yes"
