"""When a run has diverged (the rule of the config's `divergence` section), checked every step
before its update is applied:

- a loss term or the gradient norm is not finite;
- the loss exceeds `loss_factor` x the first loss of its stage (a loss that climbed away from
  where it started), or `loss_factor` x the median loss of the stage's previous `window_steps`
  steps (a sudden jump after a fall); from the stage's second step on, each stage judged on its
  own (its loss has other terms);
- the gradient norm (before clipping) exceeds `max_grad_norm`.

null switches a bound off. The loss and gradient of step n are those of the weights of step
n - 1, so a step that breaks the rule condemns the weights before it too (the checkpoint hook
writes a step's files only once the next step has passed).
"""

from __future__ import annotations

import collections
import math
import statistics
from collections.abc import Mapping
from typing import Any


class TrainingDiverged(RuntimeError):
    """str(): 'step <n>: <what broke the rule>'."""


class DivergenceCheck:
    """The divergence rule over one run's steps; its losses (`state()`) are part of the training
    state, so a resumed run judges as the uninterrupted one."""

    def __init__(self, rule: Mapping[str, Any]) -> None:
        self.loss_factor, self.max_grad_norm = rule["loss_factor"], rule["max_grad_norm"]
        self.recent: collections.deque[float] = collections.deque(maxlen=int(rule["window_steps"]))
        self.first: float | None = None            # the stage's first loss

    def new_stage(self) -> None:
        self.recent.clear()
        self.first = None

    def state(self) -> dict[str, Any]:
        return {"first": self.first, "recent": list(self.recent)}

    def load(self, state: Mapping[str, Any]) -> None:
        self.first = state["first"]
        self.recent.clear()
        self.recent.extend(state["recent"])

    def check_loss(self, step: int, terms: Mapping[str, float]) -> None:
        """TrainingDiverged when a term of step `step` (a dict of floats, "loss" the total) is not
        finite or the loss breaks loss_factor."""
        bad = [k for k, v in terms.items() if not math.isfinite(v)]
        if bad:
            raise TrainingDiverged(f"step {step}: loss term {bad[0]!r} is {terms[bad[0]]}")
        loss = terms["loss"]
        if self.loss_factor is None or self.first is None:
            return
        median = statistics.median(self.recent)
        if loss > self.loss_factor * min(self.first, median):
            what = (f"the stage's first loss {self.first:.4g}" if self.first <= median else
                    f"the median {median:.4g} of the {len(self.recent)} step(s) before")
            raise TrainingDiverged(f"step {step}: loss {loss:.4g} is over {self.loss_factor:g} x "
                                   f"{what} (divergence.loss_factor)")

    def check_grad_norm(self, step: int, norm: float, loss: float) -> None:
        """TrainingDiverged when the gradient norm of step `step` is not finite or exceeds
        max_grad_norm."""
        if not math.isfinite(norm):
            raise TrainingDiverged(f"step {step}: gradient norm is {norm} (loss {loss:.4g})")
        if self.max_grad_norm is not None and norm > self.max_grad_norm:
            raise TrainingDiverged(f"step {step}: gradient norm {norm:.4g} is over "
                                   f"{self.max_grad_norm:g} (divergence.max_grad_norm; loss {loss:.4g})")

    def passed(self, loss: float) -> None:
        """Record the loss of a step that passed."""
        if self.first is None:
            self.first = float(loss)
        self.recent.append(float(loss))
