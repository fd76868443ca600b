"""Show that it learns: the small CPU recipe end to end on fresh renders, scored on held-out views.

    python benchmarks/bench_learning.py [--recipe configs/train/cpu_small.yaml] [--train-scenes 300]
                                        [--val-scenes 10] [--seeds 8000 8100 8200] [--threads N]
                                        [--heldout out/bench_heldout] [key=value ...]
    python benchmarks/bench_learning.py --fit [--fit-views 64]

Default: renders a training set (seed 1000) and a validation set (seed 2000) at 640x480, the
size users feed `fpc-infer` (the recipe reduces them to its training size as `fpc-infer` does),
scores the untrained network on the validation set, trains the recipe (validating as it goes),
then runs the last checkpoint as a user would, `fpc-infer --dataset DIR --checkpoint CKPT`, on
bench_heldout.py's default-condition renders of three seeds nobody trains on (made in --heldout
where missing, shared with bench_heldout.py), and writes the section "Learning
(bench_learning.py)" of benchmarks/RESULTS.md: training minutes and throughput, the validation
curve, the held-out figures (mean ± spread over the seeds, per class), the untrained network's
and the paper recipe's training throughput.
--fit: the fit check that guards the machinery (targets, losses, matching, decoding): the recipe
without augmentation on a handful of rendered views, scored on those same views -> the section
"Fit check (bench_learning.py --fit)".
Last line: `learning: 3D25 <a> 3D50 <b> 5°5cm <c> 10°10cm <d> (...)`.
"""

import argparse
import os
import shutil
import sys
import time

import numpy as np
import pandas as pd
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.bench_heldout import checkpoint_runs, render_condition, score_checkpoint, spread  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402
from fastposecnn.config import model_kwargs, train_config  # noqa: E402
from fastposecnn.model import build_model  # noqa: E402
from fastposecnn.training.log import copy_run_record  # noqa: E402

RENDER_SIZE = (640, 480)  # what users feed fpc-infer; the recipe reduces it to its training size
RECORD_DIR = os.path.join(lr.ROOT, "benchmarks", "learning")  # the measured run's log, curves, config


def paper_recipe_throughput(steps=3, device="cpu"):
    """Images/s of training steps (forward, losses, backward, RAdam) of configs/train/camera.yaml's
    model at 640x480, batch 2, on toy views (the data does not change the cost)."""
    import tempfile

    from fastposecnn.data.collate import batch_to, collate
    from fastposecnn.testing.toy_views import write_toy_dataset
    from fastposecnn.training import Trainer

    with tempfile.TemporaryDirectory() as tmp:
        write_toy_dataset(os.path.join(tmp, "d"), 4, np.random.default_rng(0), size=(640, 480))
        cfg = train_config(os.path.join(lr.ROOT, "configs", "train", "camera.yaml"), [
            f"data.train={os.path.join(tmp, 'd')}", f"output_dir={os.path.join(tmp, 'o')}",
            "data.workers=0", f"device={device}", "schedule.stage1_steps=0",
            f"schedule.stage2_steps={steps + 1}"])
        trainer = Trainer(cfg)
        batch = batch_to(collate([trainer.train_set[i] for i in range(2)]), trainer.device)
        trainer.train_step(batch)  # warm-up
        if trainer.device.type == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        for _ in range(steps):
            trainer.train_step(batch)
        if trainer.device.type == "cuda":
            torch.cuda.synchronize()
        return 2 * steps / (time.perf_counter() - t0)


def fit_check(args):
    """Train on a handful of views, score on the same ones; write the fit-check section."""
    recipe = train_config(args.recipe)
    size = tuple(recipe["data"]["size"])
    data = os.path.join(args.out, "fit_views")
    lr.render(data, -(-args.fit_views // 10), size, 3000, views=min(10, args.fit_views))
    run = os.path.join(args.out, "fit_run")
    shutil.rmtree(run, ignore_errors=True)
    overrides = [f"data.train={data}", f"data.val={data}", "data.augment=null", "data.crop=null",
                 f"data.max_train_views={args.fit_views}", f"data.max_val_views={args.fit_views}",
                 "schedule.stage1_steps=300", "schedule.stage2_steps=900", "schedule.val_every_steps=300",
                 "optim.lr_schedule=plateau"] + args.overrides
    cfg, summary, seconds = lr.train_run(run, overrides, args.recipe)
    table = lr.score(lr.load_model(run), data, size, cfg["val"]["min_instance_area"], args.fit_views)
    mean = table.loc["mean"]
    body = (f"`configs/train/{os.path.basename(args.recipe)}` at {size[0]}x{size[1]} without augmentation "
            f"or crops, {summary['steps']} steps (300 mask-only + 900 full, plateau schedule) on "
            f"{args.fit_views} rendered views (seed 3000), validated and scored on the same views: a "
            f"healthy pipeline fits them; a regression in targets, losses, matching or decoding shows here "
            f"first (the test suite runs a one-minute version on toy views: "
            f"tests/fastposecnn/training/test_fit_check.py). Trained {seconds / 60:.1f} min.\n\n"
            "Curve:\n\n" + "\n".join(lr.curve_lines(run)) + "\n\nLast checkpoint on the same views:\n\n"
            + lr.table_md(table))
    print(body)
    if not args.no_write:
        update_section("Fit check (bench_learning.py --fit)", body)
    print(f"fit: 3D25 {mean['3D25']:.1f} 3D50 {mean['3D50']:.1f} 10°10cm {mean['10°10cm']:.1f}")
    return 0


def encoder_words(cfg):
    """How the recipe's encoder starts, in words."""
    weights = cfg.get("backbone_weights")
    start = "from scratch" if not weights else (
        "from the packaged ImageNet weights" if weights == "imagenet" else f"from {weights}")
    return f"{cfg['model']['backbone']} encoder {start}, {cfg['model'].get('depth', 'metric')} depth"


def heldout_tables(checkpoint, seeds, scenes, out):
    """Per-seed AP tables of `fpc-infer` with `checkpoint` on bench_heldout.py's default renders."""
    runs = checkpoint_runs(out, checkpoint)
    return [score_checkpoint(checkpoint, render_condition("default", seed, scenes, out), runs) for seed in seeds]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--recipe", default=lr.RECIPE)
    p.add_argument("--train-scenes", type=int, default=300)
    p.add_argument("--val-scenes", type=int, default=10)
    p.add_argument("--seeds", nargs="+", type=int, default=[8000, 8100, 8200],
                   help="held-out render seeds (bench_heldout.py's default condition)")
    p.add_argument("--heldout-scenes", type=int, default=10, help="scenes per held-out seed (10 views each)")
    p.add_argument("--heldout", default=os.path.join(lr.ROOT, "out", "bench_heldout"),
                   help="bench_heldout.py's folder: its renders are reused, or made there")
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_learning"))
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: the recipe's)")
    p.add_argument("--fit", action="store_true", help="the fit check instead of the held-out run")
    p.add_argument("--fit-views", type=int, default=64)
    p.add_argument("--no-write", action="store_true", help="print only; leave RESULTS.md alone")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="training config overrides")
    args = p.parse_args(argv)
    if args.threads:
        args.overrides = args.overrides + [f"threads={args.threads}"]
    if args.fit:
        return fit_check(args)
    recipe = train_config(args.recipe, args.overrides)
    size = tuple(recipe["data"]["size"])
    train_dir, val_dir = os.path.join(args.out, "train"), os.path.join(args.out, "val")
    t_render = lr.render(train_dir, args.train_scenes, RENDER_SIZE, 1000)
    t_render += lr.render(val_dir, args.val_scenes, RENDER_SIZE, 2000)
    for seed in args.seeds:
        render_condition("default", seed, args.heldout_scenes, args.heldout)
    run = os.path.join(args.out, "run")
    shutil.rmtree(run, ignore_errors=True)
    overrides = args.overrides + [f"data.train={train_dir}", f"data.val={val_dir}"]
    min_area = recipe["val"]["min_instance_area"]
    torch.manual_seed(recipe["seed"])
    untrained = lr.score(build_model(model_kwargs(recipe)), val_dir, size, min_area)
    cfg, summary, seconds = lr.train_run(run, overrides, args.recipe)
    tables = heldout_tables(os.path.join(run, "checkpoints", "last.pt"), args.seeds, args.heldout_scenes,
                            args.heldout)
    per_class = pd.concat(tables).groupby(level=0, sort=False).mean()
    means = {m: [t.loc["mean", m] for t in tables] for m in lr.TABLE}
    mean = {m: float(np.nanmean(v)) for m, v in means.items()}
    minutes = seconds / 60
    aims = mean["3D25"] >= 40 and mean["10°10cm"] >= 20 and minutes <= 20
    n_held = 10 * args.heldout_scenes
    load = os.getloadavg()[0]
    body = (
        f"Recipe `configs/train/{os.path.basename(args.recipe)}` ({encoder_words(cfg)}; "
        f"{size[0]}x{size[1]} training size, batch {cfg['optim']['batch_size']}, {summary['steps']} steps: "
        f"{cfg['schedule']['stage1_steps']} mask-only + {cfg['schedule']['stage2_steps']} full, "
        f"{cfg['optim']['lr_schedule']} learning rate) on {10 * args.train_scenes} freshly rendered "
        f"{RENDER_SIZE[0]}x{RENDER_SIZE[1]} training views (seed 1000), reduced to the training size as "
        f"`fpc-infer` reduces its inputs.\n\n"
        f"Training time {minutes:.1f} min on the CPU with {cfg['threads'] or 'all'} torch thread(s), "
        f"{lr.median_speed(run):.1f} images/s median over the logged intervals (forward + losses + "
        f"backward + step, one loader worker beside it); 1-minute load average {load:.1f} at the end; "
        + (f"rendering took {t_render / 60:.1f} min." if t_render else "the renders in the output folder were reused.")
        + f"\n\nHeld-out: the last checkpoint through `fpc-infer --dataset DIR --checkpoint CKPT` on "
        f"bench_heldout.py's default renders, {len(args.seeds)} seeds ({', '.join(map(str, args.seeds))}) x "
        f"{n_held} views at 640x480 nobody trains on; reference 3D IoU, pose-only AP, mean over classes, %, "
        "mean ± standard deviation over the seeds:\n\n"
        "| " + " | ".join(lr.TABLE) + " |\n" + "|---" * len(lr.TABLE) + "|\n| "
        + " | ".join(spread(v) for v in means.values()) + " |\n\n"
        f"Per class (mean over the seeds):\n\n{lr.table_md(per_class)}\n\n"
        f"Validation curve (first {cfg['data']['max_val_views']} views of seed 2000, in-process, at the "
        f"training size):\n\n" + "\n".join(lr.curve_lines(run)) + "\n\n"
        f"Untrained network (same initialisation), the same validation views in-process: 3D25 "
        f"{untrained.loc['mean', '3D25']:.1f}, 10°10cm {untrained.loc['mean', '10°10cm']:.1f}.\n\n"
        f"Aim (held-out 3D25 >= 40 and 10°10cm >= 20 within 20 minutes of training): "
        f"{'met' if aims else 'not met'}. Log, curves and config: `{os.path.relpath(RECORD_DIR, lr.ROOT)}/`.")
    paper_cpu = paper_recipe_throughput()
    body += (f"\n\nTraining throughput of the paper's recipe (`configs/train/camera.yaml`: 640x480, batch 2, "
             f"pyramid 256 / segmentation 128 channels) on this CPU: {paper_cpu:.2f} images/s "
             f"({1 / paper_cpu * 275000 * 100 / 3600 / 24:.0f} days for its 100 epochs of 275K images)")
    if torch.cuda.is_available():
        paper_gpu = paper_recipe_throughput(steps=10, device="cuda")
        body += f"; on {torch.cuda.get_device_name()}: {paper_gpu:.1f} images/s (bf16 autocast)."
    else:
        body += "; no GPU was available to this run, so the GPU figure is not measured."
    if not args.no_write:
        copy_run_record(run, RECORD_DIR)
        update_section("Learning (bench_learning.py)", body)
    else:
        print(body)
    print(f"learning: 3D25 {mean['3D25']:.1f} 3D50 {mean['3D50']:.1f} 5°5cm {mean['5°5cm']:.1f} "
          f"10°10cm {mean['10°10cm']:.1f} (held-out {len(args.seeds)} x {n_held} views, trained "
          f"{minutes:.1f} min, untrained 3D25 {untrained.loc['mean', '3D25']:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
