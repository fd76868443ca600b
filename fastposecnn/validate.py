"""In-process validation during training: losses on held-out views, then decode + NOCS
evaluation (metrics.evaluate) of the predictions -> headline mean APs in percent."""

import numpy as np
import torch

from nocs.pose import make_RT
from fastposecnn.data.collate import batch_to, collate
from fastposecnn.postprocess import decode

HEADLINE = ("3D25", "3D50", "5°5cm", "10°5cm", "10°10cm")


def gt_from_instances(inst):
    """Instance list of a sample (numpy or tensors) -> the gt_* fields of a result pickle."""
    inst = {k: np.asarray(v.cpu() if torch.is_tensor(v) else v) for k, v in inst.items()}
    n = len(inst["class_ids"])
    RTs = np.array([make_RT(inst["scales"][i], inst["rotations"][i], inst["translations"][i])
                    for i in range(n)]).reshape(n, 4, 4)
    return {"gt_class_ids": inst["class_ids"].astype(np.int64), "gt_bboxes": inst["bboxes"].reshape(n, 4),
            "gt_RTs": RTs, "gt_scales": inst["sizes"].reshape(n, 3),
            "gt_handle_visibility": inst["handle_visibility"].astype(np.int64)}


def result_dict(detections, gt, image_path, image_id):
    """Detections (postprocess.Detections) + gt fields -> one NOCS result dict."""
    d = detections.numpy()
    return {"image_id": image_id, "image_path": image_path, **gt,
            "pred_class_ids": d["class_ids"].astype(np.int64), "pred_bboxes": d["bboxes"],
            "pred_RTs": d["RTs"], "pred_scores": d["scores"], "pred_scales": d["extents"]}


def headline_metrics(results, names=HEADLINE):
    """Result dicts -> {name: mean AP in percent} via metrics.evaluate (reference semantics).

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


def predict(model, loader, device, decode_config, loss_fn=None, stage="all", on_bad=None):
    """Run the model over a loader -> (result dicts, mean loss terms or {}).

    on_bad(batch) is called for every batch (it raises or counts the batch's unreadable views);
    without it such views are left out silently.
    """
    results, sums, count = [], {}, 0
    model.eval()
    with torch.no_grad():
        for batch in loader:
            if on_bad is not None:
                on_bad(batch)
            if batch["image"] is None:
                continue
            batch = batch_to(batch, device)
            outputs = model(batch["image"])
            n = len(batch["paths"])
            if loss_fn is not None:
                _, terms = loss_fn(outputs, batch, stage)
                for k, v in terms.items():
                    sums[k] = sums.get(k, 0.0) + v * n
                count += n
            if stage == "all":
                dets = decode({k: v.float() for k, v in outputs.items() if torch.is_tensor(v)},
                              batch["K"], decode_config)
                for det, inst, path in zip(dets, batch["instances"], batch["paths"]):
                    results.append(result_dict(det, gt_from_instances(inst), path + "_color.png", path))
    return results, {k: v / max(count, 1) for k, v in sums.items()}


def validate(model, dataset, device, cfg, stage, loss_fn, on_bad=None):
    """Validation row: mean loss terms (+ headline APs once the pose heads train)."""
    loader = torch.utils.data.DataLoader(dataset, batch_size=cfg["optim"]["batch_size"], shuffle=False,
                                         num_workers=int(cfg["data"]["workers"]), collate_fn=collate)
    vc = cfg["val"]
    decode_config = {"min_area": vc["min_instance_area"], "num_hypotheses": vc["num_hypotheses"],
                     "seed": cfg["seed"], "masks": False}
    results, terms = predict(model, loader, device, decode_config, loss_fn, stage, on_bad)
    row = dict(terms)
    if results:
        row.update(headline_metrics(results))
        row["detections_per_view"] = float(np.mean([len(r["pred_class_ids"]) for r in results]))
    return row
