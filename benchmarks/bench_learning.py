"""Show that it learns: the small CPU recipe end to end on fresh renders, scored on held-out views.

    python benchmarks/bench_learning.py [--recipe configs/train/cpu_small.yaml] [--train-scenes 1000]
                                        [--val-scenes 20] [--threads N] [key=value ...]
    python benchmarks/bench_learning.py --fit [--fit-views 64]

Default: renders a training set (seed 1000) and a held-out set (seed 2000) at the recipe's size,
scores the untrained network, trains the recipe (validating on the first held-out views as it
goes), scores the last checkpoint on the whole held-out set, and writes the section "Learning
(bench_learning.py)" of benchmarks/RESULTS.md: time, throughput, the validation curve, per-class
tables of the trained and the untrained network, and the paper recipe's training throughput.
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
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402
from fastposecnn.config import model_kwargs, train_config  # noqa: E402
from fastposecnn.model import build_model  # noqa: E402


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


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--recipe", default=lr.RECIPE)
    p.add_argument("--train-scenes", type=int, default=1000)
    p.add_argument("--val-scenes", type=int, default=20)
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
    train_dir, held_dir = os.path.join(args.out, "train"), os.path.join(args.out, "heldout")
    t_render = lr.render(train_dir, args.train_scenes, size, 1000)
    t_render += lr.render(held_dir, args.val_scenes, size, 2000)
    run = os.path.join(args.out, "run")
    shutil.rmtree(run, ignore_errors=True)
    overrides = args.overrides + [f"data.train={train_dir}", f"data.val={held_dir}"]
    min_area = recipe["val"]["min_instance_area"]
    torch.manual_seed(recipe["seed"])
    untrained = lr.score(build_model(model_kwargs(recipe)), held_dir, size, min_area)
    cfg, summary, seconds = lr.train_run(run, overrides, args.recipe)
    table = lr.score(lr.load_model(run), held_dir, size, min_area)
    mean, umean = table.loc["mean"], untrained.loc["mean"]
    n_views = 10 * args.val_scenes
    aims = mean["3D25"] >= 30 and mean["10°10cm"] >= 20
    load = os.getloadavg()[0]
    crop = cfg["data"]["crop"]
    body = (
        f"Recipe `configs/train/{os.path.basename(args.recipe)}` ({size[0]}x{size[1]} views"
        + (f", trained on random {crop[0]}x{crop[1]} crops" if crop else "")
        + f", batch {cfg['optim']['batch_size']}, {summary['steps']} steps: {cfg['schedule']['stage1_steps']} "
        f"mask-only + {cfg['schedule']['stage2_steps']} full, {cfg['optim']['lr_schedule']} learning rate; "
        f"no pretrained encoder) on {10 * args.train_scenes} freshly rendered training views (seed 1000); "
        f"scored on {n_views} held-out views (seed 2000) the model never saw, last checkpoint, "
        f"reference 3D IoU, pose-only AP, mean over classes in percent, decoding min_area {min_area}.\n\n"
        f"Training time {seconds / 60:.1f} min on the CPU with {cfg['threads'] or 'all'} torch thread(s), "
        f"{lr.median_speed(run):.1f} images/s median over the logged intervals (forward + losses + "
        f"backward + step); 1-minute load average {load:.1f} at the end; "
        + (f"rendering took {t_render / 60:.1f} min." if t_render else "the renders in the output folder were reused.")
        + f"\n\nValidation curve (first {cfg['data']['max_val_views']} held-out views, in-process):\n\n"
        + "\n".join(lr.curve_lines(run)) + "\n\n"
        f"Trained network, held-out views:\n\n{lr.table_md(table)}\n\n"
        f"Untrained network (same initialisation), held-out views:\n\n{lr.table_md(untrained)}\n\n"
        f"Aim (mean 3D25 >= 30 and 10°10cm >= 20): {'met' if aims else 'not met'}. "
        f"Curves: `{os.path.relpath(os.path.join(run, 'curves.png'), lr.ROOT)}`.")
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
        update_section("Learning (bench_learning.py)", body)
    else:
        print(body)
    print(f"learning: 3D25 {mean['3D25']:.1f} 3D50 {mean['3D50']:.1f} 5°5cm {mean['5°5cm']:.1f} "
          f"10°10cm {mean['10°10cm']:.1f} (held-out {n_views} views, trained {seconds / 60:.0f} min, "
          f"untrained 3D25 {umean['3D25']:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
