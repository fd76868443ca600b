"""Greedy matching of predictions to GTs, as in NOCS evaluation, for all thresholds at once.

Predictions and GTs come in groups (one image and one class); inside a group the predictions are
in descending score order. The walk of each prediction over the GTs is:
- 3D IoU (step 3 of the conventions): GTs in descending IoU (ties: the later GT first); skip GTs
  already matched; stop at the first IoU below the threshold; match when IoU > threshold (strict).
  So a prediction takes the first not-yet-matched GT of its walk if that IoU exceeds the
  threshold, and nothing otherwise. (The class check of the reference is moot inside a group.)
- pose (step 6): GTs in ascending degrees + cm (ties: the earlier GT first); skip GTs already
  matched or with an error above either threshold (degrees <= d and cm <= s to match); match the
  first that fits.

No Python loop over thresholds: the outcome of a group depends on a threshold only through which
of the group's values lie below / at / above it, so thresholds are first collapsed, per group,
into "cells" of identical outcome; the greedy walk then runs once per (group, cell), vectorised
over all of them, looping only over the rank of the prediction inside its group.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Sequence
from typing import Any

import numpy as np
from nocs.type_aliases import Array

_CHUNK_ELEMENTS = 1 << 22   # bound on temporary index arrays (elements)


@dataclass
class PairGroups:
    """Groups with at least one prediction and one GT, and all their (prediction, GT) pairs.

    Predictions and GTs are rows of caller arrays sorted by group key (predictions by key, then in
    walk order). K, J, pred_start, gt_start: (G,) per group; pair_*: (n_pairs,) per pair, pairs of
    a group laid out prediction-major; pair_k, pair_j: local indices inside the group.
    """
    K: np.ndarray
    J: np.ndarray
    pred_start: np.ndarray
    gt_start: np.ndarray
    pair_group: np.ndarray
    pair_pred: np.ndarray
    pair_gt: np.ndarray
    pair_k: np.ndarray
    pair_j: np.ndarray
    n_pred: int

    @property
    def n_groups(self) -> int:
        return len(self.K)

    @property
    def j_max(self) -> int:
        return int(self.J.max()) if len(self.J) else 0


def pair_groups(pred_keys: Array, gt_keys: Array) -> PairGroups:
    """Build PairGroups from (M,) and (N,) group keys, each sorted ascending (int64)."""
    pred_keys = np.asarray(pred_keys, dtype=np.int64)
    gt_keys = np.asarray(gt_keys, dtype=np.int64)
    pk, p_first, p_count = np.unique(pred_keys, return_index=True, return_counts=True)
    gk, g_first, g_count = np.unique(gt_keys, return_index=True, return_counts=True)
    _, pi, gi = np.intersect1d(pk, gk, assume_unique=True, return_indices=True)
    K, J = p_count[pi].astype(np.int64), g_count[gi].astype(np.int64)
    pred_start, gt_start = p_first[pi].astype(np.int64), g_first[gi].astype(np.int64)
    n_pairs = K * J
    pair_group = np.repeat(np.arange(len(K)), n_pairs)
    q = np.arange(int(n_pairs.sum())) - np.repeat(np.cumsum(n_pairs) - n_pairs, n_pairs)
    Jp = J[pair_group]
    pair_k, pair_j = q // Jp, q % Jp
    return PairGroups(K, J, pred_start, gt_start, pair_group, pred_start[pair_group] + pair_k,
                      gt_start[pair_group] + pair_j, pair_k, pair_j, len(pred_keys))


def walk_order(groups: PairGroups, primary: Array, descending: bool) -> tuple[Array, Array]:
    """Each prediction's walk over the GTs of its group.

    primary: (n_pairs,) sort value; descending=True sorts it descending with the later GT first
    on ties (3D IoU), False ascending with the earlier GT first (pose). Returns order (M, Jmax)
    local GT indices (padding = Jmax) and the sorted values (M, Jmax) (padding = nan).
    """
    jm = groups.j_max
    order = np.full((groups.n_pred, jm), jm, dtype=np.int64)
    values = np.full((groups.n_pred, jm), np.nan)
    if len(primary) == 0:
        return order, values
    if descending:
        idx = np.lexsort((-groups.pair_j, -primary, groups.pair_pred))
    else:
        idx = np.lexsort((groups.pair_j, primary, groups.pair_pred))
    rows = groups.pair_pred[idx]
    starts = np.r_[True, rows[1:] != rows[:-1]]
    rank = np.arange(len(idx)) - np.nonzero(starts)[0][np.cumsum(starts) - 1]
    order[rows, rank] = groups.pair_j[idx]
    values[rows, rank] = primary[idx]
    return order, values


@dataclass
class Cells:
    """Per-group collapse of a threshold list: thresholds of one cell give identical outcomes.

    rank: (G, T) cell of each (group, threshold) in the caller's threshold order; count: (G,);
    rep: (sum(count),) one threshold value per cell, groups in order, cells ascending.
    """
    rank: np.ndarray
    count: np.ndarray
    rep: np.ndarray


def threshold_cells(values: Array, value_group: Array, n_groups: int, thresholds: Sequence[float] | Array,
                    strict: bool) -> Cells:
    """Collapse `thresholds` (T,) per group given the group's values (n,) with groups (n,).

    strict=False: comparisons are value <= threshold; strict=True: both < and > matter.
    """
    thresholds = np.asarray(thresholds, dtype=np.float64)
    T = len(thresholds)
    perm = np.argsort(thresholds, kind="stable")
    thr = thresholds[perm]

    def count_below(side: Any) -> Any:
        idx = np.searchsorted(thr, values, side=side)
        h = np.bincount(value_group * (T + 1) + idx, minlength=n_groups * (T + 1))
        return np.cumsum(h.reshape(n_groups, T + 1), axis=1)[:, :T]

    signature = count_below("left")
    if strict:
        signature = signature + count_below("right")
    start = np.ones((n_groups, T), dtype=bool)
    start[:, 1:] = signature[:, 1:] != signature[:, :-1]
    rank_sorted = np.cumsum(start, axis=1) - 1
    count = rank_sorted[:, -1] + 1 if T else np.zeros(n_groups, dtype=np.int64)
    _, pos = np.nonzero(start)
    rank = np.empty_like(rank_sorted)
    rank[:, perm] = rank_sorted
    return Cells(rank, count, thr[pos])


def _greedy(problem_group: Array, groups: Any, order: Array, fits_fn: Any, first_free_only: bool) -> Any:
    """Run the greedy walk for every problem (a group and one cell); see module docstring.

    fits_fn(active problems, pred rows, walk positions or None) -> bool acceptance. Returns
    pred_match (P, Kmax) local GT index or -1, gt_matched (P, Jmax) bool.
    """
    jm = groups.j_max
    P = len(problem_group)
    Kp = groups.K[problem_group]
    k_max = int(Kp.max()) if P else 0
    matched = np.zeros((P, jm + 1), dtype=bool)          # last column: sink for padding
    pred_match = np.full((P, k_max), -1, dtype=np.int64)
    for k in range(k_max):
        act = np.nonzero(Kp > k)[0]
        rows = groups.pred_start[problem_group[act]] + k
        walk = order[rows]
        free = ~matched[act[:, None], walk] & (walk < jm)
        lane = np.arange(len(act))
        if first_free_only:
            r = free.argmax(axis=1)
            ok = free[lane, r] & fits_fn(act, rows, r)
        else:
            fits = free & fits_fn(act, rows, None)
            r = fits.argmax(axis=1)
            ok = fits[lane, r]
        j = walk[lane, r]
        pred_match[act[ok], k] = j[ok]
        matched[act[ok], j[ok]] = True
    return pred_match, matched[:, :jm]


def _problem_groups(counts: Any) -> Any:
    return np.repeat(np.arange(len(counts)), counts)


@dataclass
class Matches3D:
    """Outcome of 3D matching of all groups at T thresholds (see `match_3d_groups`)."""
    groups: PairGroups
    cells: Cells
    base: np.ndarray
    pred_match: np.ndarray
    gt_matched: np.ndarray

    def pred_tp(self, pred_rows: Array) -> Any:
        """(n,) prediction rows -> (n, T) bool: matched at each threshold (False outside groups)."""
        return _expand(self.groups, self.pred_match, self.cells.rank.shape[1], pred_rows,
                       lambda g: self.base[g][:, None] + self.cells.rank[g])

    def matched_at(self, t: Any) -> Any:
        """Threshold column t -> (pred (M,) bool matched, gt_rows (n,) caller rows of matched GTs)."""
        g = self.groups
        prob = self.base + self.cells.rank[:, t]
        pred = np.zeros(g.n_pred, dtype=bool)
        k = np.arange(self.pred_match.shape[1])
        for_rows = self.pred_match[prob] >= 0                      # (G, Kmax)
        valid = k[None] < g.K[:, None]
        gi, ki = np.nonzero(for_rows & valid)
        pred[g.pred_start[gi] + ki] = True
        gj, jj = np.nonzero(self.gt_matched[prob])
        gt_rows = g.gt_start[gj] + jj
        return pred, gt_rows


def _expand(g: Any, pred_match: Array, T: int, pred_rows: Array, problems_of: Any) -> Any:
    """Gather (n, T) TP flags for caller prediction rows; problems_of(groups) -> (n, T) problems."""
    pred_rows = np.asarray(pred_rows, dtype=np.int64)
    out = np.zeros((len(pred_rows), T), dtype=bool)
    if g.n_groups == 0 or len(pred_rows) == 0:
        return out
    grp = np.searchsorted(g.pred_start, pred_rows, side="right") - 1
    grp_c = np.clip(grp, 0, None)
    k = pred_rows - g.pred_start[grp_c]
    inside = (grp >= 0) & (k < g.K[grp_c])
    rows = np.nonzero(inside)[0]
    if len(rows) == 0:
        return out
    matched = (pred_match >= 0).reshape(-1)
    step = max(1, _CHUNK_ELEMENTS // max(T, 1))
    for a in range(0, len(rows), step):                     # bounded index arrays
        r = rows[a:a + step]
        flat = problems_of(grp_c[r]).reshape(len(r), T) * pred_match.shape[1] + k[r][:, None]
        out[r] = matched[flat]
    return out


def match_3d_groups(groups: Any, iou: Array, thresholds: Sequence[float] | Array) -> Any:
    """3D matching of every group at every threshold.

    groups: PairGroups; iou: (n_pairs,) IoU per pair (float32 values, as the reference stores
    them); thresholds: (T,). Returns Matches3D.
    """
    iou = np.asarray(iou, dtype=np.float64)
    order, values = walk_order(groups, iou, descending=True)
    cells = threshold_cells(iou, groups.pair_group, groups.n_groups, thresholds, strict=True)
    pg = _problem_groups(cells.count)
    thr = cells.rep
    pred_match, gt_matched = _greedy(
        pg, groups, order, lambda act, rows, r: values[rows, r] > thr[act], first_free_only=True)
    base = np.cumsum(cells.count) - cells.count
    return Matches3D(groups, cells, base, pred_match, gt_matched)


@dataclass
class MatchesPose:
    """Outcome of pose matching of all groups at nd x ns thresholds (see `match_pose_groups`)."""
    groups: PairGroups
    deg_cells: Cells
    cm_cells: Cells
    base: np.ndarray
    pred_match: np.ndarray

    def pred_tp(self, pred_rows: Array) -> Any:
        """(n,) prediction rows -> (n, nd, ns) bool matched at each (degree, cm) threshold."""
        nd, ns = self.deg_cells.rank.shape[1], self.cm_cells.rank.shape[1]
        n_s = self.cm_cells.count

        def problems(g: Any) -> Any:
            return (self.base[g][:, None, None] + self.deg_cells.rank[g][:, :, None] * n_s[g][:, None, None]
                    + self.cm_cells.rank[g][:, None, :])

        return _expand(self.groups, self.pred_match, nd * ns, pred_rows, problems).reshape(-1, nd, ns)


def match_pose_groups(groups: Any, deg: Array, cm: Array, degree_thresholds: Sequence[float] | Array,
                      shift_thresholds: Sequence[float] | Array) -> Any:
    """Pose matching of every group at every (degree, cm) threshold pair.

    deg, cm: (n_pairs,) errors per pair (degrees, centimetres); thresholds (nd,), (ns,).
    """
    deg = np.asarray(deg, dtype=np.float64)
    cm = np.asarray(cm, dtype=np.float64)
    order, _ = walk_order(groups, deg + cm, descending=False)
    jm = groups.j_max
    deg_w = np.full((groups.n_pred, jm + 1), np.inf)
    cm_w = np.full((groups.n_pred, jm + 1), np.inf)
    deg_w[groups.pair_pred, groups.pair_j] = deg
    cm_w[groups.pair_pred, groups.pair_j] = cm
    deg_sorted = np.take_along_axis(deg_w, order, axis=1)
    cm_sorted = np.take_along_axis(cm_w, order, axis=1)
    dc = threshold_cells(deg, groups.pair_group, groups.n_groups, degree_thresholds, strict=False)
    sc = threshold_cells(cm, groups.pair_group, groups.n_groups, shift_thresholds, strict=False)
    n_prob = dc.count * sc.count
    pg = _problem_groups(n_prob)
    base = np.cumsum(n_prob) - n_prob
    local = np.arange(len(pg)) - base[pg]
    d_base = np.cumsum(dc.count) - dc.count
    s_base = np.cumsum(sc.count) - sc.count
    d_thr = dc.rep[d_base[pg] + local // sc.count[pg]]
    s_thr = sc.rep[s_base[pg] + local % sc.count[pg]]

    def fits(act: Any, rows: Sequence[Sequence[Any]], _: Any) -> Any:
        return (deg_sorted[rows] <= d_thr[act][:, None]) & (cm_sorted[rows] <= s_thr[act][:, None])

    pred_match, _ = _greedy(pg, groups, order, fits, first_free_only=False)
    return MatchesPose(groups, dc, sc, base, pred_match)


def match_3d(iou: Array, thresholds: Sequence[float] | Array) -> tuple[Array, Array]:
    """One group: iou (M, N) with predictions in descending score order, thresholds (T,).

    Returns pred_matches (T, M) and gt_matches (T, N): the matched index or -1 (reference layout).
    """
    iou = np.asarray(iou, dtype=np.float64)
    M, N = iou.shape
    T = len(thresholds)
    if M == 0 or N == 0:
        return -np.ones((T, M), dtype=np.int64), -np.ones((T, N), dtype=np.int64)
    g = pair_groups(np.zeros(M, np.int64), np.zeros(N, np.int64))
    m = match_3d_groups(g, iou.reshape(-1), thresholds)
    return _single_group_matches(m.pred_match[m.base[0] + m.cells.rank[0]], M, N)


def match_pose(deg: Array, cm: Array, degree_thresholds: Sequence[float] | Array,
               shift_thresholds: Sequence[float] | Array) -> tuple[Array, Array]:
    """One group: errors deg, cm (M, N), predictions in score order -> (nd, ns, M), (nd, ns, N)."""
    deg = np.asarray(deg, dtype=np.float64)
    M, N = deg.shape
    nd, ns = len(degree_thresholds), len(shift_thresholds)
    if M == 0 or N == 0:
        return -np.ones((nd, ns, M), dtype=np.int64), -np.ones((nd, ns, N), dtype=np.int64)
    g = pair_groups(np.zeros(M, np.int64), np.zeros(N, np.int64))
    m = match_pose_groups(g, deg.reshape(-1), np.asarray(cm, float).reshape(-1),
                          degree_thresholds, shift_thresholds)
    prob = (m.base[0] + m.deg_cells.rank[0][:, None] * m.cm_cells.count[0]
            + m.cm_cells.rank[0][None]).reshape(-1)
    pm, gm = _single_group_matches(m.pred_match[prob], M, N)
    return pm.reshape(nd, ns, M), gm.reshape(nd, ns, N)


def _single_group_matches(pred_match: Array, M: int, N: int) -> Any:
    """(T, M) local GT index or -1 -> pred_matches (T, M), gt_matches (T, N)."""
    T = len(pred_match)
    gt = -np.ones((T, N), dtype=np.int64)
    t, i = np.nonzero(pred_match >= 0)
    gt[t, pred_match[t, i]] = i
    return pred_match.astype(np.int64), gt
