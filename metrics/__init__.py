"""NOCS-compatible evaluation: 3D IoU, pose errors, greedy matching, VOC AP, reports, comparison.

numpy, pandas and matplotlib only; usable on any NOCS result pickles. The entry point for code is
`metrics.evaluate.evaluate`; for the shell, `fpc-metrics eval` and `fpc-metrics compare`.
"""

from metrics.evaluate import EvaluationResult, evaluate

__all__ = ["EvaluationResult", "evaluate"]
