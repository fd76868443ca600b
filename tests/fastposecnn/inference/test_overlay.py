import numpy as np

from fastposecnn.inference.overlay import draw_detections, place_label
from nocs.cameras import CAMERA


def test_labels_do_not_cover_each_other():
    taken = []
    for box in ([50, 40, 120, 100], [52, 42, 122, 102], [54, 44, 124, 104]):   # three on one spot
        taken.append(place_label((60, 14), box, taken, (320, 240)))
    for i, a in enumerate(taken):
        assert 0 <= a[0] and a[2] <= 320 and 0 <= a[1] and a[3] <= 240
        for b in taken[i + 1:]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)


def test_label_plates_are_dark_and_hold_the_class_colour():
    img = np.full((240, 320, 3), 200, np.uint8)
    RT = np.eye(4)
    RT[:3, :3] *= 0.2
    RT[:3, 3] = [0, 0, 1]
    det = {"class_ids": np.array([1]), "scores": np.array([0.9]), "RTs": RT[None],
           "extents": np.array([[0.5, 0.7, 0.5]]), "bboxes": np.array([[100, 120, 160, 200]])}
    out = draw_detections(img, CAMERA.resized(320, 240).K, det)
    plate = out[89:100, 120:165]                      # the plate just above the box
    assert (plate.max(axis=2) < 100).mean() > 0.5     # darkened plate
    assert (np.abs(plate.astype(int) - (255, 200, 0)).sum(2) < 120).sum() > 10   # bottle's colour text
