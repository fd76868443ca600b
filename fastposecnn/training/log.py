"""Training log: one CSV row per logged step (losses, learning rate, speed, validation metrics)
and a PNG of the curves, both rewritten atomically so a killed run leaves them whole."""

from __future__ import annotations

import csv
import io
import math
import os
import shutil
from collections.abc import Iterable, Mapping
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from nocs.atomic import atomic_path, atomic_write_bytes  # noqa: E402
from fastposecnn.config import TRAIN  # noqa: E402
from nocs.type_aliases import StrPath  # noqa: E402

LOSS_PLOT_KEYS = ("loss", "mask_ce", "quaternion", "xy_voted", "log_z", "sizes_m")
RUN_RECORD = ("log.csv", "curves.png", "config.yaml")


def copy_run_record(run_dir: StrPath, dest: StrPath) -> StrPath:
    """Copy a training run's record (RUN_RECORD: its log, curves and config) into `dest`, e.g.
    a folder of the repository that RESULTS.md names -> dest."""
    os.makedirs(dest, exist_ok=True)
    for name in RUN_RECORD:
        shutil.copy(os.path.join(run_dir, name), os.path.join(dest, name))
    return dest


class TrainLog:
    """Rows of dicts kept in memory; `write()` saves log.csv and curves.png in `out_dir`;
    `metrics`: the validation metrics plotted."""

    def __init__(self, out_dir: StrPath, rows: Iterable[dict[str, Any]] | None = None,
                 metrics: Iterable[str] = TRAIN["val"]["metrics"]) -> None:
        self.csv_path = os.path.join(out_dir, "log.csv")
        self.png_path = os.path.join(out_dir, "curves.png")
        self.rows = list(rows or [])
        self.metrics = tuple(metrics)

    @classmethod
    def load(cls, out_dir: StrPath, max_step: int | None = None,
             metrics: Iterable[str] = TRAIN["val"]["metrics"]) -> TrainLog:
        """Read an existing log.csv (rows with step > max_step dropped: they were not kept)."""
        log = cls(out_dir, metrics=metrics)
        if os.path.isfile(log.csv_path):
            with open(log.csv_path, newline="") as f:
                for row in csv.DictReader(f):
                    row = {k: _number(v) for k, v in row.items() if v not in ("", None)}
                    if max_step is None or row.get("step", 0) <= max_step:
                        log.rows.append(row)
        return log

    def append(self, row: Mapping[str, Any]) -> None:
        self.rows.append(dict(row))

    def write(self) -> None:
        keys = []
        for row in self.rows:
            keys += [k for k in row if k not in keys]
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=keys)
        writer.writeheader()
        for row in self.rows:
            writer.writerow({k: _format(row.get(k, "")) for k in keys})
        atomic_write_bytes(self.csv_path, buf.getvalue().encode())
        self.plot()

    def plot(self) -> None:
        """Loss terms (log scale) against step on the left, validation metrics on the right."""
        train = [r for r in self.rows if r.get("kind") == "train"]
        val = [r for r in self.rows if r.get("kind") == "val"]
        fig, (ax_l, ax_v) = plt.subplots(1, 2, figsize=(11, 4))
        for key in LOSS_PLOT_KEYS:
            pts = [(r["step"], r[key]) for r in train if isinstance(r.get(key), (int, float)) and r[key] > 0]
            if pts:
                ax_l.plot(*zip(*pts), label=key)
        pts = [(r["step"], r["loss"]) for r in val if isinstance(r.get("loss"), (int, float)) and r["loss"] > 0]
        if pts:
            ax_l.plot(*zip(*pts), "k--o", label="val loss")
        ax_l.set_yscale("log")
        ax_l.set_xlabel("step")
        ax_l.set_title("losses")
        if ax_l.lines:
            ax_l.legend(fontsize=7)
        for key in self.metrics:
            pts = [(r["step"], r[key]) for r in val if isinstance(r.get(key), (int, float))]
            if pts:
                ax_v.plot(*zip(*pts), "-o", label=key)
        ax_v.set_xlabel("step")
        ax_v.set_ylabel("mean AP (%)")
        ax_v.set_title("validation")
        if ax_v.lines:
            ax_v.legend(fontsize=7)
        fig.tight_layout()
        with atomic_path(self.png_path) as tmp:
            fig.savefig(tmp, format="png", dpi=90)
        plt.close(fig)


def _number(text: str) -> Any:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return text
    return int(value) if value.is_integer() and "." not in text and "e" not in text.lower() else value


def _format(value: Any) -> Any:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return value
