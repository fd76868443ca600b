"""What the learning benchmarks share: fresh renders, a training run of a recipe with overrides,
held-out scoring of its checkpoint, and the tables written to RESULTS.md."""

import csv
import glob
import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import torch

from metrics.evaluate import evaluate
from metrics.report.markdown import markdown_table
from nocs.dataset_io import find_views
from fastposecnn.checkpoint import load_checkpoint
from fastposecnn.config import train_config
from fastposecnn.data import NocsViews, collate
from fastposecnn.training import train
from fastposecnn.training.validate import predict

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RECIPE = os.path.join(ROOT, "configs", "train", "cpu_small.yaml")
TABLE = ("3D25", "3D50", "5°5cm", "10°5cm", "10°10cm")
BIN = os.path.dirname(sys.executable)


def render(out, scenes, size_wh, seed, views=10, overrides=()):
    """`datagen render` of `scenes` scenes at size_wh (+ key=value overrides) into out (finished
    scenes are kept, so a rerun with the same arguments only completes the set) -> seconds spent."""
    if os.path.isdir(out) and len(find_views(out)) >= scenes * views:
        return 0.0
    t0 = time.perf_counter()
    subprocess.run([os.path.join(BIN, "datagen"), "render", "--scenes", str(scenes), "--out", out,
                    "--size", f"{size_wh[0]}x{size_wh[1]}", "--seed", str(seed), "--workers", "2",
                    "--views-per-scene", str(views), "--quiet", *overrides], check=True)
    return time.perf_counter() - t0


def image_folder(out, count, size_wh, seed):
    """A flat folder of `count` fresh renders' colour images at size_wh (render seed `seed`), as
    `fpc-infer --images` reads them: out/images/<scene>_<view>_color.png -> its path."""
    renders = os.path.join(out, "renders")
    render(renders, (count + 9) // 10, size_wh, seed)
    folder = os.path.join(out, "images")
    os.makedirs(folder, exist_ok=True)
    for path in sorted(glob.glob(os.path.join(renders, "*", "*_color.png")))[:count]:
        scene = os.path.basename(os.path.dirname(path))
        shutil.copy(path, os.path.join(folder, f"{scene}_{os.path.basename(path)}"))
    return folder


def score(model, folder, size_wh, min_area, max_views=None, num_hypotheses=256):
    """Mean-AP table (metrics.evaluate summary, %) of a model on a NOCS-layout folder resized to
    size_wh, decoded with min_area; reference 3D IoU, pose-only AP."""
    views = NocsViews(folder, tuple(size_wh), max_views=max_views)
    loader = torch.utils.data.DataLoader(views, batch_size=8, collate_fn=collate, num_workers=0)
    decode_kwargs = {"min_area": int(min_area), "num_hypotheses": num_hypotheses, "seed": 0, "masks": False}
    results, _ = predict(model, loader, torch.device("cpu"), decode_kwargs)
    return evaluate(results).summary()


def train_run(out, overrides, recipe=RECIPE):
    """Train `recipe` + overrides into out (resumed when out holds a stopped run) -> (config,
    summary, wall-clock seconds)."""
    cfg = train_config(recipe, [f"output_dir={out}"] + list(overrides))
    resume = os.path.isfile(os.path.join(out, "checkpoints", "last_state.pt"))
    t0 = time.perf_counter()
    summary = train(cfg, resume=resume)
    return cfg, summary, time.perf_counter() - t0


def log_rows(run_dir, kind):
    with open(os.path.join(run_dir, "log.csv"), newline="") as f:
        return [r for r in csv.DictReader(f) if r["kind"] == kind]


def curve_lines(run_dir, metrics=TABLE):
    """Markdown table of the validation rows of a run's log.csv."""
    lines = ["| step | stage | val loss | " + " | ".join(metrics) + " |", "|---" * (3 + len(metrics)) + "|"]
    for r in log_rows(run_dir, "val"):
        vals = " | ".join(f"{float(r[k]):.1f}" if r.get(k) else "–" for k in metrics)
        loss = f"{float(r['loss']):.3f}" if r.get("loss") else "–"
        lines.append(f"| {r['step']} | {r['stage']} | {loss} | {vals} |")
    return lines


def median_speed(run_dir):
    speeds = [float(r["images_per_s"]) for r in log_rows(run_dir, "train") if r.get("images_per_s")]
    return float(np.median(speeds)) if speeds else float("nan")


def table_md(table, metrics=TABLE):
    return markdown_table(table[list(metrics)], digits=1)


def save_json(path, obj):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1, ensure_ascii=False)
    os.replace(tmp, path)


def load_model(run_dir, name="last.pt"):
    return load_checkpoint(os.path.join(run_dir, "checkpoints", name))[0]
