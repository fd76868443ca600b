"""The mug handle estimate of the release's labels (datagen.release.view_label.handle_seen)."""

import numpy as np

from datagen.release.view_label import handle_seen


def test_handle_seen_counts_points_beyond_the_body():
    extents = np.array([0.8, 0.5, 0.33])             # handle toward +x: x reaches past the body
    body_edge = -extents[0] / 2 + extents[2] + 0.5   # the body's +x side in NOCS values
    body = np.column_stack([np.full(100, body_edge - 0.02), np.full(100, 0.5), np.full(100, 0.5)])
    handle = np.column_stack([np.full(20, body_edge + 0.05), np.full(20, 0.5), np.full(20, 0.5)])
    assert handle_seen(body, extents) == 0
    assert handle_seen(np.vstack([body, handle]), extents) == 1
    assert handle_seen(np.vstack([body, handle[:5]]), extents) == 0
