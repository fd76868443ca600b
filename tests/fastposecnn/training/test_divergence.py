"""The divergence rule: which steps it stops at, what it names, and that it keeps its state."""

import pytest

from fastposecnn.config import TRAIN
from fastposecnn.training.divergence import DivergenceCheck, TrainingDiverged

RULE = TRAIN["divergence"]


def _feed(check, losses):
    for step, loss in enumerate(losses, 1):
        check.check_loss(step, {"loss": loss})
        check.passed(loss)


def test_a_loss_that_climbs_away_from_the_stage_start_or_jumps_after_a_fall_stops():
    check = DivergenceCheck(RULE)
    _feed(check, [3.0] + [3.0 * 1.2 ** k for k in range(25)])     # up to 95x the first: a user's noise
    with pytest.raises(TrainingDiverged, match=r"^step 27: loss 301 is over 100 x the stage's first "
                                               r"loss 3 \(divergence.loss_factor\)"):
        check.check_loss(27, {"loss": 301.0})
    fell = DivergenceCheck(RULE)
    _feed(fell, [3.0] + [0.1] * 60)
    fell.check_loss(62, {"loss": 9.9})                             # 99x the recent median passes
    with pytest.raises(TrainingDiverged, match=r"loss 10.1 is over 100 x the median 0.1 of the 50 step"):
        fell.check_loss(62, {"loss": 10.1})


def test_each_stage_is_judged_on_its_own_and_null_switches_a_bound_off():
    check = DivergenceCheck(RULE)
    _feed(check, [0.05] * 10)
    check.new_stage()                                              # the pose terms join the loss
    check.check_loss(11, {"loss": 50.0})
    check.passed(50.0)
    with pytest.raises(TrainingDiverged, match="step 12: loss 5001"):
        check.check_loss(12, {"loss": 5001.0})
    off = DivergenceCheck({**RULE, "loss_factor": None, "max_grad_norm": None})
    _feed(off, [1.0, 1e9])
    off.check_grad_norm(3, 1e30, 1.0)
    for bad in (float("nan"), float("inf")):                       # non-finite: always
        with pytest.raises(TrainingDiverged, match=f"step 3: loss term 'log_z' is {bad}"):
            off.check_loss(3, {"loss": 1.0, "log_z": bad})
        with pytest.raises(TrainingDiverged, match=f"step 3: gradient norm is {bad}"):
            off.check_grad_norm(3, bad, 1.0)


def test_the_gradient_norm_bound():
    check = DivergenceCheck(RULE)
    check.check_grad_norm(1, RULE["max_grad_norm"], 2.0)
    with pytest.raises(TrainingDiverged, match=r"step 1: gradient norm 1e\+18 is over 1e\+06 "
                                               r"\(divergence.max_grad_norm; loss 2\)"):
        check.check_grad_norm(1, 1e18, 2.0)


def test_the_state_carries_the_judgement_across_a_resume():
    check = DivergenceCheck({**RULE, "window_steps": 3})
    _feed(check, [4.0, 1.0, 1.0, 1.0, 1.0])
    resumed = DivergenceCheck({**RULE, "window_steps": 3})
    resumed.load(check.state())
    assert resumed.state() == {"first": 4.0, "recent": [1.0, 1.0, 1.0]}
    with pytest.raises(TrainingDiverged, match="median 1 of the 3 step"):
        resumed.check_loss(6, {"loss": 101.0})
