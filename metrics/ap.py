"""VOC all-points average precision, vectorised over many threshold rows at once.

Semantics of the NOCS reference: sort predictions by score (descending; ties: the later one
first, i.e. a reversed stable ascending sort); precision = cumsum(TP) / rank (float64); recall =
cumsum(TP) / n_gt computed in float32 (as the reference does) then used in float64; pad precision
with 0 at both ends and recall with 0 and 1; make precision non-increasing from the right; AP =
sum of delta-recall x precision over the steps where recall changes.

Value conventions (the reference's): n_gt == 0 with no predictions gives 0; n_gt == 0 with
predictions gives NaN (recall 0/0); predictions but no TP gives 0.
"""

from __future__ import annotations

import numpy as np
from nocs.type_aliases import Array

_CHUNK_ELEMENTS = 1 << 22   # bound on the temporaries of one block (elements)


def score_order(scores: Array) -> Array:
    """(N,) scores -> (N,) indices, descending; ties keep the later index first (reference)."""
    return np.argsort(np.asarray(scores, dtype=np.float64), kind="stable")[::-1]


def recall_steps(n_gt: int) -> Array:
    """(n_gt,) recall increments of the 1st..n_gt-th TP, with the reference's float32 recall."""
    r = (np.arange(n_gt + 1, dtype=np.float32) / np.float32(n_gt)).astype(np.float64)
    return np.diff(r)


def average_precision_sorted(tp: Array, n_gt: int) -> Array:
    """AP of each column of tp (N, T) bool: rows = predictions in descending score order,
    columns = thresholds -> (T,).

    Only TP positions contribute (recall changes exactly there), and the envelope at a TP is the
    best precision at that TP or a later one, so non-TP precisions are zeroed before the running
    maximum. Prediction-major layout keeps the cumulative operations contiguous.
    """
    tp = np.asarray(tp, dtype=bool)
    N, T = tp.shape
    if n_gt == 0:
        return np.full(T, np.nan if N else 0.0)
    if N == 0:
        return np.zeros(T)
    steps = np.concatenate([[0.0], recall_steps(n_gt)])
    out = np.empty(T)
    width = max(1, _CHUNK_ELEMENTS // N)
    for a in range(0, T, width):                            # columns are independent
        out[a:a + width] = _ap_columns(tp[:, a:a + width], steps)
    return out


def _ap_columns(tp: Array, steps: Array) -> Array:
    """AP of the columns of tp (N, t) given the recall increments `steps` (n_gt + 1,)."""
    count = np.cumsum(tp, axis=0, dtype=np.int32)
    envelope = count / np.arange(1, len(tp) + 1, dtype=np.float64)[:, None]
    envelope[~tp] = 0.0
    np.maximum.accumulate(envelope[::-1], axis=0, out=envelope[::-1])
    weight = steps[np.where(tp, count, 0)]
    return np.einsum("nt,nt->t", weight, envelope)


def average_precision(tp: Array, scores: Array, n_gt: int) -> Array:
    """AP of each row of tp (T, N) bool given the scores (N,) of its columns -> (T,)."""
    tp = np.asarray(tp, dtype=bool)
    tp = tp[None] if tp.ndim == 1 else tp
    return average_precision_sorted(tp.T[score_order(scores)], n_gt)
