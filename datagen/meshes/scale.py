"""Plausible metric sizes of tabletop objects: the box diagonal in metres per category (the
category table's size_range_m, nocs.categories)."""

from __future__ import annotations

import numpy as np

from nocs.categories import NOCS, CategoryTable

METRIC_DIAGONAL_RANGE_M = {c.name: c.diagonal_range_m for c in NOCS.categories}
"""(low, high) box diagonal in metres of the NOCS six (their table's size ranges)."""


def sample_metric_scale_m(class_id: int, rng: np.random.Generator, table: CategoryTable = NOCS) -> float:
    """Box diagonal in metres (the pose scale s) for an object of class_id of `table`, uniform in
    its size range."""
    low, high = table.by_id(class_id).diagonal_range_m
    return float(rng.uniform(low, high))
