import numpy as np
import pytest

from metrics import ap as ap_mod
from metrics.ap import average_precision, score_order
from metrics.testing import loop_oracle as oracle


def test_hand_computed_ap():
    # TP, FP, TP of 3 GTs: precision 1, 1/2, 2/3 -> envelope 1, 2/3, 2/3; AP = 1/3 + 1/3 * 2/3
    ap = average_precision([[1, 0, 1]], [0.9, 0.8, 0.7], 3)[0]
    assert ap == pytest.approx(1 / 3 + 2 / 9, abs=1e-7)


def test_score_order_reverses_ties():
    np.testing.assert_array_equal(score_order([0.5, 0.9, 0.5]), [1, 2, 0])
    # the later of two tied predictions comes first: here the FP, so AP = 1/2 and not 1
    assert average_precision([[1, 0]], [0.5, 0.5], 1)[0] == pytest.approx(0.5)
    assert average_precision([[0, 1]], [0.5, 0.5], 1)[0] == pytest.approx(1.0)


def test_value_conventions():
    assert average_precision(np.zeros((1, 0)), [], 0)[0] == 0.0           # nothing at all
    assert np.isnan(average_precision([[0, 0]], [0.3, 0.2], 0)[0])         # predictions, no GT
    assert average_precision(np.zeros((1, 0)), [], 4)[0] == 0.0           # GTs, no predictions
    assert average_precision([[0, 0, 0]], [0.3, 0.2, 0.1], 2)[0] == 0.0    # only FPs


def test_rows_equal_the_oracle():
    rng = np.random.default_rng(5)
    for _ in range(50):
        n = int(rng.integers(1, 40))
        tp = rng.random((6, n)) < 0.5
        scores = np.round(rng.random(n), 1)
        n_gt = int(tp.sum(axis=1).max() + rng.integers(0, 5))
        got = average_precision(tp, scores, n_gt)
        want = [oracle.ap(np.where(row, 0, -1), scores, n_gt) for row in tp]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_one_row_given_flat():
    # a (N,) row is the (1, N) table of one threshold
    tp, scores = [1, 0, 1, 1], [0.9, 0.8, 0.7, 0.1]
    np.testing.assert_array_equal(average_precision(tp, scores, 5), average_precision([tp], scores, 5))


def test_blocks_of_columns_give_the_whole_table(monkeypatch):
    # many thresholds x predictions are taken in blocks of columns; every block width gives each
    # column its own AP: 3 of 11 columns (blocks 0-2, 3-5, 6-8, 9-10), and 1 where one column
    # alone has more predictions than a block's bound
    rng = np.random.default_rng(2)
    tp = rng.random((11, 9)) < 0.5
    scores = rng.random(9)
    whole = average_precision(tp, scores, 7)
    assert len(set(whole.round(12))) > 4                     # the columns differ
    for bound in (3 * 9, 4):
        monkeypatch.setattr(ap_mod, "_CHUNK_ELEMENTS", bound)
        np.testing.assert_array_equal(average_precision(tp, scores, 7), whole)
