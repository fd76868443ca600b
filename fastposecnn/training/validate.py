"""In-process validation during training: losses on held-out views, then decode + NOCS
evaluation (metrics.evaluate) of the predictions -> headline mean APs in percent, and the
F1-best score threshold (metrics.detection_recall; fastposecnn.score_threshold)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from nocs import categories
from nocs.results_io import gt_fields, result_record
from fastposecnn.config import validation_decode_kwargs
from fastposecnn.data.collate import batch_to, collate
from fastposecnn.postprocess import decode
from fastposecnn.preprocess import network_input
from fastposecnn.score_threshold import VALIDATION_KEYS
from fastposecnn.training import stages

if TYPE_CHECKING:
    from fastposecnn.training.losses import FastPoseLoss
    from fastposecnn.training.trainer import Trainer


def gt_from_instances(inst: dict[str, Any]) -> dict[str, Any]:
    """Instance list of a sample (fastposecnn.data.targets.instance_list; numpy or tensors) ->
    the gt_* fields of a result record."""
    inst = {k: np.asarray(v.cpu() if torch.is_tensor(v) else v) for k, v in inst.items()}
    return gt_fields(inst["class_ids"], inst["bboxes"], inst["diagonals_m"], inst["rotations"],
                     inst["translations_m"], inst["extents"], inst["handle_visibility"])


def headline_metrics(results: list[dict[str, Any]], names: Sequence[str]) -> dict[str, float]:
    """Result records -> {name: mean AP in percent} via metrics.evaluate (reference semantics).

    Where the reference mean is NaN (a class with predictions but no GT in this set), the mean
    over the classes with a number is used instead, so small validation sets still log a value.
    """
    from metrics.evaluate import evaluate

    table = evaluate(results).summary()
    out = {}
    for name in names:
        value = float(table.loc["mean", name])
        out[name] = value if np.isfinite(value) else float(np.nanmean(table[name].drop("mean")))
    return out


def predict(model: torch.nn.Module, loader: Iterable[dict[str, Any]], device: torch.device,
            decode_kwargs: dict[str, Any], loss: FastPoseLoss | None = None, stage: str = "all",
            on_bad: Callable[[dict[str, Any]], None] | None = None,
            table: categories.CategoryTable = categories.NOCS) -> tuple[list[dict[str, Any]], dict[str, float]]:
    """Run the model over a loader of NocsViews batches -> (result records, mean loss terms or {}).

    decode_kwargs: keyword arguments of postprocess.decode; loss: a FastPoseLoss (or None);
    on_bad(batch) is called for every batch (it raises or counts the batch's unreadable views);
    without it such views are left out silently; table: the category table the records carry.
    """
    sums: dict[str, float]
    results, sums, count = [], {}, 0
    model.eval()
    with torch.no_grad():
        for batch in loader:
            if on_bad is not None:
                on_bad(batch)
            if batch["image"] is None:
                continue
            batch = batch_to(batch, device)
            outputs = stages.stage_forward(model, network_input(batch["image"], device), stage, batch["K"])
            n = len(batch["views"])
            if loss is not None:
                _, terms = loss(outputs, batch, stage)
                for k, v in terms.items():
                    sums[k] = sums.get(k, 0.0) + v * n
                count += n
            if stage == "all":
                dets = decode(outputs, batch["K"], **decode_kwargs)
                for det, inst, view in zip(dets, batch["instances"], batch["views"]):
                    results.append(result_record(view, view + "_color.png", gt_from_instances(inst),
                                                 det.numpy(), table))
    return results, {k: v / max(count, 1) for k, v in sums.items()}


def threshold_metrics(results: list[dict[str, Any]]) -> dict[str, float]:
    """Result records -> {VALIDATION_KEYS: the F1-best score threshold, its F1, precision and
    recall}, {} where no detection finds an object."""
    from metrics.detection_recall import f1_best_threshold

    best = f1_best_threshold(results)
    if best is None:
        return {}
    return dict(zip(VALIDATION_KEYS, (best.threshold, best.f1, best.precision, best.recall)))


def validate(trainer: Trainer) -> dict[str, Any]:
    """Validation row of a Trainer: mean loss terms (+ headline APs and the F1-best score
    threshold once the pose heads train)."""
    cfg = trainer.cfg
    loader = torch.utils.data.DataLoader(trainer.val_set, batch_size=cfg["optim"]["batch_size"],
                                         shuffle=False, num_workers=int(cfg["data"]["workers"]),
                                         collate_fn=collate)
    results, terms = predict(trainer.model, loader, trainer.device, validation_decode_kwargs(cfg),
                             trainer.loss, trainer.stage, trainer.check_bad, trainer.table)
    row = dict(terms)
    if results:
        row.update(headline_metrics(results, cfg["val"]["metrics"]))
        row["detections_per_view"] = float(np.mean([len(r["pred_class_ids"]) for r in results]))
        row.update(threshold_metrics(results))
    return row
