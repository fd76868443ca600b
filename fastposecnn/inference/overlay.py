"""Overlay images: predicted 3D boxes and axes (nocs.draw.draw_pose) with class and score."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from nocs import categories
from nocs.draw import draw_pose
from nocs.type_aliases import Array

FONT = cv2.FONT_HERSHEY_SIMPLEX


def _overlaps(a: Sequence[int], b: Sequence[int]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def place_label(size_wh: tuple[int, int], box: Array, taken: Sequence[Sequence[int]],
                image_wh: tuple[int, int]) -> tuple[int, int, int, int]:
    """(x1, y1, x2, y2) of a label of size_wh near a detection's box [y1, x1, y2, x2]: above the
    box, else inside its top, else below; moved down past labels already `taken`, inside the image."""
    (w, h), (W, H) = size_wh, image_wh
    x = int(np.clip(box[1], 0, max(W - w, 0)))
    starts = [int(np.clip(y, 0, max(H - h, 0))) for y in (int(box[0]) - h, int(box[0]), int(box[2]))]
    for y in starts:
        while y + h <= H:
            rect = (x, y, x + w, y + h)
            hit = next((t for t in taken if _overlaps(rect, t)), None)
            if hit is None:
                return rect
            y = hit[3]
    return (x, starts[0], x + w, starts[0] + h)          # no free place: above the box


def draw_detections(image_rgb: Array, K: Array, detections: dict[str, Array],
                    table: categories.CategoryTable = categories.NOCS) -> Array:
    """(H, W, 3) uint8 RGB, (3, 3) K of that image, detections dict of numpy arrays (class_ids,
    scores, RTs, extents, bboxes) -> new image with each pose box, its axes and a label (class
    and score on a dark plate, placed so that labels do not cover each other); names and colours
    from the category table `table` (nocs.categories)."""
    img = np.ascontiguousarray(image_rgb.copy())
    H, W = img.shape[:2]
    font = max(0.3, 0.45 * max(H, W) / 640)
    thick = 1 if max(H, W) < 400 else 2
    text_thick = max(1, int(round(font * 2)))
    pad = max(1, int(round(2 * font)))
    taken: list[tuple[int, int, int, int]]
    labels, taken = [], []
    for cid, score, RT, ext, box in zip(detections["class_ids"], detections["scores"],
                                        detections["RTs"], detections["extents"], detections["bboxes"]):
        color = table.color_rgb(cid)
        img = draw_pose(img, K, RT, ext, color, thick)
        text = f"{table.class_names[int(cid)]} {float(score):.2f}"
        (tw, th), base = cv2.getTextSize(text, FONT, font, text_thick)
        rect = place_label((tw + 2 * pad, th + base + 2 * pad), box, taken, (W, H))
        taken.append(rect)
        labels.append((text, color, rect, base))
    for text, color, (x1, y1, x2, y2), base in labels:      # plates over every box line
        plate = img[y1:y2, x1:x2]
        plate[:] = (plate * 0.35).astype(np.uint8)
        cv2.putText(img, text, (x1 + pad, y2 - pad - base), FONT, font, color, text_thick, cv2.LINE_AA)
    return img
