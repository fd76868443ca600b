"""VOC all-points average precision, vectorised over many threshold rows at once.

Semantics of the NOCS reference: sort predictions by score (descending; ties: the later one
first, i.e. a reversed stable ascending sort); precision = cumsum(TP) / rank (float64); recall =
cumsum(TP) / n_gt computed in float32 (as the reference does) then used in float64; pad precision
with 0 at both ends and recall with 0 and 1; make precision non-increasing from the right; AP =
sum of delta-recall x precision over the steps where recall changes.

Value conventions (the reference's): n_gt == 0 with no predictions gives 0; n_gt == 0 with
predictions gives NaN (recall 0/0); predictions but no TP gives 0.
"""

import numpy as np


def score_order(scores):
    """(N,) scores -> (N,) indices, descending; ties keep the later index first (reference)."""
    return np.argsort(np.asarray(scores, dtype=np.float64), kind="stable")[::-1]


def recall_steps(n_gt):
    """(n_gt,) recall increments of the 1st..n_gt-th TP, with the reference's float32 recall."""
    r = (np.arange(n_gt + 1, dtype=np.float32) / np.float32(n_gt)).astype(np.float64)
    return np.diff(r)


def average_precision_sorted(tp, n_gt):
    """AP of each row of tp (T, N) bool, columns already in descending score order -> (T,)."""
    tp = np.asarray(tp, dtype=bool)
    T, N = tp.shape
    if n_gt == 0:
        return np.full(T, np.nan if N else 0.0)
    if N == 0:
        return np.zeros(T)
    count = np.cumsum(tp, axis=1, dtype=np.int32)
    precision = count / np.arange(1, N + 1, dtype=np.float64)
    envelope = np.maximum.accumulate(precision[:, ::-1], axis=1)[:, ::-1]
    steps = np.concatenate([[0.0], recall_steps(n_gt)])
    return np.sum(np.where(tp, steps[count] * envelope, 0.0), axis=1)


def average_precision(tp, scores, n_gt):
    """AP of each row of tp (T, N) bool given the scores (N,) of its columns -> (T,)."""
    tp = np.asarray(tp, dtype=bool).reshape(-1, len(scores))
    return average_precision_sorted(tp[:, score_order(scores)], n_gt)
