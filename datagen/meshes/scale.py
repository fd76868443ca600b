"""Plausible metric sizes of tabletop objects: the box diagonal in metres per category."""

from nocs.categories import by_id

# (low, high) bounding-box diagonal in metres, sampled uniformly. Chosen for tabletop objects as in
# CAMERA: a 0.5 l bottle is about 0.23 m tall; cereal and soup bowls, compact to DSLR cameras,
# 0.33 l cans to tall 0.5 l cans, 13-15 inch laptops opened, coffee mugs.
METRIC_DIAGONAL_RANGE_M = {
    "bottle": (0.20, 0.35),
    "bowl": (0.15, 0.25),
    "camera": (0.12, 0.20),
    "can": (0.12, 0.20),
    "laptop": (0.40, 0.55),
    "mug": (0.12, 0.18),
}


def sample_metric_scale_m(class_id, rng):
    """Box diagonal in metres (the pose scale s) for an object of class_id 1..6, uniform in its range."""
    low, high = METRIC_DIAGONAL_RANGE_M[by_id(class_id).name]
    return float(rng.uniform(low, high))
