"""Loop-by-loop oracle of NOCS evaluation, written straight from the steps 1-9 of
metrics/README.md ("Evaluation semantics").

Deliberately plain: one pair, one threshold, one prediction at a time. The fast path in `metrics`
must equal it. Shared conventions with the fast path (facts about the reference, not shortcuts):
IoUs are stored as float32; recall is computed in float32; score and IoU sorts are reversed
stable ascending sorts (ties: the later index first); the pose walk is a stable ascending sort;
arccos arguments are clipped to [-1, 1].
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

SYMMETRIC_NAMES = ("bottle", "bowl", "can")
NAMES = ("BG", "bottle", "bowl", "camera", "can", "laptop", "mug")


def _corners(scale):
    """(3, 8) corners: +y face first; x, then z (the reference's order)."""
    x, y, z = np.asarray(scale, dtype=np.float64) / 2
    pts = []
    for sy in (1, -1):
        for sx in (1, -1):
            for sz in (1, -1):
                pts.append([sx * x, sy * y, sz * z])
    return np.array(pts).T


def _transform(coords, RT):
    homo = np.vstack([coords, np.ones((1, coords.shape[1]))])
    out = RT @ homo
    return out[:3] / out[3]


def _plain_iou(RT_1, RT_2, scales_1, scales_2, variant):
    b1 = _transform(_corners(scales_1), RT_1)
    b2 = _transform(_corners(scales_2), RT_2)
    axis = 0 if variant == "reference" else 1
    max1, min1 = np.amax(b1, axis=axis), np.amin(b1, axis=axis)
    max2, min2 = np.amax(b2, axis=axis), np.amin(b2, axis=axis)
    lo, hi = np.maximum(min1, min2), np.minimum(max1, max2)
    if np.amin(hi - lo) < 0:
        inter = 0.0
    else:
        inter = np.prod(hi - lo)
    union = np.prod(max1 - min1) + np.prod(max2 - min2) - inter
    if union <= 0:
        return 0.0
    return inter / union


def iou(RT_pred, RT_gt, scale_pred, scale_gt, handle_visibility, cls_pred, cls_gt, variant):
    """3D IoU of one pair (step 2)."""
    name_p, name_g = NAMES[cls_pred], NAMES[cls_gt]
    sym = (name_p in SYMMETRIC_NAMES and name_p == name_g) or (
        name_p == "mug" and name_p == name_g and handle_visibility == 0)
    if not sym:
        return _plain_iou(RT_pred, RT_gt, scale_pred, scale_gt, variant)
    best = 0.0
    for i in range(20):
        a = 2 * math.pi * i / 20.0
        Ry = np.array([[math.cos(a), 0, math.sin(a), 0], [0, 1, 0, 0],
                       [-math.sin(a), 0, math.cos(a), 0], [0, 0, 0, 1]])
        best = max(best, _plain_iou(RT_pred @ Ry, RT_gt, scale_pred, scale_gt, variant))
    return best


def pose_error(RT_pred, RT_gt, cls_gt, handle_visibility):
    """(degrees, cm) of one pair (step 5), symmetry by the GT's class."""
    R1 = RT_pred[:3, :3] / np.cbrt(np.linalg.det(RT_pred[:3, :3]))
    R2 = RT_gt[:3, :3] / np.cbrt(np.linalg.det(RT_gt[:3, :3]))
    name = NAMES[cls_gt]
    if name in SYMMETRIC_NAMES or (name == "mug" and handle_visibility == 0):
        y = np.array([0.0, 1.0, 0.0])
        y1, y2 = R1 @ y, R2 @ y
        c = y1.dot(y2) / (np.linalg.norm(y1) * np.linalg.norm(y2))
    else:
        c = (np.trace(R1 @ R2.T) - 1) / 2
    theta = math.acos(min(1.0, max(-1.0, c))) * 180 / math.pi
    return theta, np.linalg.norm(RT_pred[:3, 3] - RT_gt[:3, 3]) * 100


def desc_order(values):
    return list(np.argsort(np.asarray(values, dtype=np.float64), kind="stable")[::-1])


def match_3d(overlaps, pred_cls, gt_cls, thresholds):
    """Step 3: predictions already in descending score order; overlaps (M, N)."""
    M, N = overlaps.shape
    pred_m = -np.ones((len(thresholds), M), dtype=np.int64)
    gt_m = -np.ones((len(thresholds), N), dtype=np.int64)
    for s, thr in enumerate(thresholds):
        for i in range(M):
            for j in desc_order(overlaps[i]):
                if gt_m[s, j] > -1:
                    continue
                v = overlaps[i, j]
                if v < thr:
                    break
                if pred_cls[i] != gt_cls[j]:
                    continue
                if v > thr:
                    gt_m[s, j] = i
                    pred_m[s, i] = j
                    break
    return pred_m, gt_m


def match_pose(errors, pred_cls, gt_cls, degrees, shifts):
    """Step 6: errors (M, N, 2) [degrees, cm], predictions in score order."""
    M, N = errors.shape[:2]
    pred_m = -np.ones((len(degrees), len(shifts), M), dtype=np.int64)
    gt_m = -np.ones((len(degrees), len(shifts), N), dtype=np.int64)
    if M == 0 or N == 0:
        return pred_m, gt_m
    for d, dthr in enumerate(degrees):
        for s, sthr in enumerate(shifts):
            for i in range(M):
                for j in np.argsort(errors[i, :, 0] + errors[i, :, 1], kind="stable"):
                    if gt_m[d, s, j] > -1 or pred_cls[i] != gt_cls[j]:
                        continue
                    if errors[i, j, 0] > dthr or errors[i, j, 1] > sthr:
                        continue
                    gt_m[d, s, j] = i
                    pred_m[d, s, i] = j
                    break
    return pred_m, gt_m


def ap(pred_match, scores, n_gt):
    """Step 4, VOC all-points, with a Python loop for the precision envelope."""
    order = desc_order(scores)
    tp = np.array([pred_match[i] > -1 for i in order], dtype=bool)
    if n_gt == 0:
        return float("nan") if len(tp) else 0.0
    cum = np.cumsum(tp)
    precision = [0.0] + [cum[i] / (i + 1) for i in range(len(tp))] + [0.0]
    recall = [0.0] + [float(np.float32(c) / np.float32(n_gt)) for c in cum] + [1.0]
    for i in range(len(precision) - 2, -1, -1):
        precision[i] = max(precision[i], precision[i + 1])
    total = 0.0
    for i in range(1, len(recall)):
        if recall[i] != recall[i - 1]:
            total += (recall[i] - recall[i - 1]) * precision[i]
    return total


def evaluate(results, iou_thresholds, degrees, shifts, variant="reference", pose_only=True,
             iou_pose_threshold=0.1, n_classes=6):
    """Steps 1-7 on validated result dicts -> (iou_aps (n+2, T), pose_aps (n+2, nd+1, ns+1))."""
    degrees = list(degrees) + [360]
    shifts = list(shifts) + [100]
    thresholds = list(iou_thresholds)
    iou_m: dict[int, list[Any]] = {c: [] for c in range(1, n_classes + 1)}
    iou_s: dict[int, list[Any]] = {c: [] for c in range(1, n_classes + 1)}
    iou_ngt = {c: 0 for c in range(1, n_classes + 1)}
    pose_m: dict[int, list[Any]] = {c: [] for c in range(1, n_classes + 1)}
    pose_s: dict[int, list[Any]] = {c: [] for c in range(1, n_classes + 1)}
    pose_ngt = {c: 0 for c in range(1, n_classes + 1)}
    for r in results:
        for c in range(1, n_classes + 1):
            gi = [j for j in range(len(r["gt_class_ids"])) if r["gt_class_ids"][j] == c]
            pi = [i for i in range(len(r["pred_class_ids"])) if r["pred_class_ids"][i] == c]
            pi = [pi[k] for k in desc_order([r["pred_scores"][i] for i in pi])]
            hv = [r["gt_handle_visibility"][j] if NAMES[c] == "mug" else 1 for j in gi]
            ov = np.zeros((len(pi), len(gi)), dtype=np.float32)
            for a, i in enumerate(pi):
                for b, j in enumerate(gi):
                    ov[a, b] = iou(r["pred_RTs"][i], r["gt_RTs"][j], r["pred_scales"][i],
                                   r["gt_scales"][j], hv[b], c, c, variant)
            cls_p, cls_g = [c] * len(pi), [c] * len(gi)
            pm, gm = match_3d(ov.astype(np.float64), cls_p, cls_g, thresholds + [iou_pose_threshold])
            for a, i in enumerate(pi):
                iou_m[c].append(pm[:-1, a])
                iou_s[c].append(r["pred_scores"][i])
            iou_ngt[c] += len(gi)
            if pose_only:
                pp = [(a, i) for a, i in enumerate(pi) if pm[-1, a] > -1]
                gg = [(b, j) for b, j in enumerate(gi) if gm[-1, b] > -1]
            else:
                pp, gg = list(enumerate(pi)), list(enumerate(gi))
            err = np.zeros((len(pp), len(gg), 2))
            for a, (_, i) in enumerate(pp):
                for b, (bb, j) in enumerate(gg):
                    err[a, b] = pose_error(r["pred_RTs"][i], r["gt_RTs"][j], c, hv[bb])
            ppm, _ = match_pose(err, [c] * len(pp), [c] * len(gg), degrees, shifts)
            for a, (_, i) in enumerate(pp):
                pose_m[c].append(ppm[:, :, a])
                pose_s[c].append(r["pred_scores"][i])
            pose_ngt[c] += len(gg)
    iou_aps = np.zeros((n_classes + 2, len(thresholds)))
    pose_aps = np.zeros((n_classes + 2, len(degrees), len(shifts)))
    for c in range(1, n_classes + 1):
        for s in range(len(thresholds)):
            iou_aps[c, s] = ap([m[s] for m in iou_m[c]], iou_s[c], iou_ngt[c])
        for d in range(len(degrees)):
            for s in range(len(shifts)):
                pose_aps[c, d, s] = ap([m[d, s] for m in pose_m[c]], pose_s[c], pose_ngt[c])
    iou_aps[-1] = np.mean(iou_aps[1:-1], axis=0)
    pose_aps[-1] = np.mean(pose_aps[1:-1], axis=0)
    return iou_aps, pose_aps
