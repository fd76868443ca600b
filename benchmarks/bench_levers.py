"""What moves learning on the CPU: one change at a time to the small recipe, each at the same
budget (BUDGET_STEPS training steps of batch 8), trained on 640x480 renders reduced by the
preprocessing fpc-infer uses, and scored the way a user runs the network: on 640x480 held-out
renders (another seed) at CAMERA's focal length and at fx = fy = 900 and 400 -> the section
"Learning levers (bench_levers.py)" of benchmarks/RESULTS.md.

    python benchmarks/bench_levers.py [--levers baseline mnv2_imagenet ...] [--jobs 2] [--data DIR]

Each lever trains with 1 torch thread (so that --jobs 2 runs two side by side on 2 cores); the
result is deterministic in the steps, so the table does not depend on the machine's load, and
each lever's wall-clock time is reported as measured. Finished levers are kept (lever.json) and
not rerun; a killed lever resumes. (The 2026-12-13 lever table in RESULTS.md was made by this
script at commit 94ebe7e, from configs/train/cpu_small_2026-12-13.yaml.)
"""

import argparse
import glob
import os
import subprocess
import sys
from dataclasses import dataclass

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks import learning_runs as lr  # noqa: E402
from benchmarks.results_md import update_section  # noqa: E402

BASELINE = os.path.join(lr.ROOT, "configs", "train", "cpu_small_2026-12-15.yaml")
BUDGET_STEPS = 800
TRAIN = ("train640", 100, 1000, ())                         # folder, scenes, seed, datagen overrides
HELD_OUT = {"default": ("held640", 20, 2000, ()),
            "fx900": ("held640_f900", 10, 2100, ("camera.intrinsics=900,900,319.5,239.5",)),
            "fx400": ("held640_f400", 10, 2200, ("camera.intrinsics=400,400,319.5,239.5",))}
MNV2 = ("model.backbone=mobilenet_v2", "backbone_weights=imagenet")
CANONICAL = ("model.depth=canonical",)


@dataclass(frozen=True)
class Lever:
    what: str
    overrides: tuple = ()
    size: tuple = (160, 120)           # the training and scoring size (views reduced from 640x480)


LEVERS = {
    "baseline": Lever("the 2026-12-15 cpu_small recipe: ResNet18 from scratch, metric depth"),
    "mnv2_imagenet": Lever("MobileNetV2 encoder from the packaged ImageNet weights", MNV2),
    "mnv2_canonical": Lever("+ canonical depth (log z f_c / f)", MNV2 + CANONICAL),
    "mnv2_canonical_zoom": Lever("+ zoom augmentation 1-1.6x (longer focal lengths)",
                                 MNV2 + CANONICAL + ("data.zoom=[1.0,1.6]",)),
}


def render_set(data_root, spec):
    folder, scenes, seed, overrides = spec
    out = os.path.join(data_root, folder)
    lr.render(out, scenes, (640, 480), seed, overrides=overrides)
    return out


def held_out_sets(data_root):
    """{name: folder} of the held-out renders (made when missing; finished scenes are kept)."""
    return {name: render_set(data_root, spec) for name, spec in HELD_OUT.items()}


def run_lever(name, out_root, data_root):
    """Train and score one lever -> its result dict (also saved as <out>/<name>/lever.json)."""
    lever = LEVERS[name]
    out = os.path.join(out_root, name)
    os.makedirs(out, exist_ok=True)
    train_dir = render_set(data_root, TRAIN)
    overrides = [f"data.train={train_dir}", f"data.val={render_set(data_root, HELD_OUT['default'])}",
                 f"data.max_train_views={TRAIN[1] * 10}", "threads=1",
                 f"data.size=[{lever.size[0]},{lever.size[1]}]", "schedule.stage1_steps=0",
                 f"schedule.stage2_steps={BUDGET_STEPS}", "data.max_val_views=100",
                 "schedule.val_every_steps=400"] + list(lever.overrides)
    cfg, summary, seconds = lr.train_run(os.path.join(out, "run"), overrides, BASELINE)
    model = lr.load_model(os.path.join(out, "run"))
    min_area = cfg["val"]["min_instance_area"]
    results = score_all(model, data_root, lever.size, min_area)
    resumes = sorted(int(f[len("run_resume_"):-len(".json")]) for f in os.listdir(os.path.join(out, "run"))
                     if f.startswith("run_resume_"))
    record = {"name": name, "overrides": overrides, "train_s": seconds, "steps": summary["steps"],
              "resumed_at_step": resumes[-1] if resumes else None,
              "images_per_s": lr.median_speed(os.path.join(out, "run")),
              "eval_min_area": min_area, "results": results}
    lr.save_json(os.path.join(out, "lever.json"), record)
    return record


def score_all(model, data_root, size, min_area):
    """{held-out set: mean metrics, "<set>_classes": per-class table} of a model."""
    results = {}
    for held_name, folder in held_out_sets(data_root).items():
        table = lr.score(model, folder, size, min_area)
        results[held_name] = {k: float(v) for k, v in table.loc["mean"].items()}
        results[f"{held_name}_classes"] = table.round(2).to_dict()
    return results


def score_interim(name, out_root, data_root, checkpoint):
    """Score a checkpoint of a lever before its budget's end (e.g. best.pt while it trains: the
    model of its latest validation, every 400 steps) -> <out>/<name>/interim_step<N>.json."""
    from fastposecnn.checkpoint import load_checkpoint

    model, ckpt = load_checkpoint(os.path.join(out_root, name, "run", checkpoint))
    cfg = ckpt["extra"]["train_config"]
    step = int(ckpt["extra"]["step"])
    record = {"name": name, "step": step, "interim": True,
              "results": score_all(model, data_root, tuple(cfg["data"]["size"]), cfg["val"]["min_instance_area"])}
    lr.save_json(os.path.join(out_root, name, f"interim_step{step}.json"), record)
    return record


def _minutes(record):
    """Training minutes as measured; a lever killed and resumed only knows its last part."""
    if record.get("resumed_at_step") is None:
        return f"{record['train_s'] / 60:.0f}"
    return f"{record['train_s'] / 60:.0f} (steps {record['resumed_at_step']}-{record['steps']} only: resumed)"


def table_body(out_root):
    import json

    rows = ["| lever | what changes | 3D25 | 3D50 | 5°5cm | 10°5cm | 10°10cm | 3D25 at fx 900 / 400 | train min (1 thread) |",
            "|---|---|---|---|---|---|---|---|---|"]
    for name, lever in LEVERS.items():
        folder = os.path.join(out_root, name)
        found = sorted(glob.glob(os.path.join(folder, "interim_step*.json")),
                       key=lambda f: int(f.rsplit("step", 1)[1][:-5]))
        found += [os.path.join(folder, "lever.json")] if os.path.isfile(os.path.join(folder, "lever.json")) else []
        if not found:
            rows.append(f"| {name} | {lever.what} | not run | | | | | | |")
        for path in found:
            rec = json.load(open(path))
            main = rec["results"]["default"]
            when = (f"step {rec['step']} of {BUDGET_STEPS} (interim)" if rec.get("interim") else _minutes(rec))
            rows.append(f"| {name} | {lever.what} | " + " | ".join(f"{main[m]:.1f}" for m in lr.TABLE)
                        + f" | {rec['results']['fx900']['3D25']:.1f} / {rec['results']['fx400']['3D25']:.1f}"
                        + f" | {when} |")
    return (f"One change at a time, each trained for the same {BUDGET_STEPS} steps of batch 8 on the "
            "1,000 views (100 scenes) of a fresh 640x480 render (seed 1000) reduced to the training size by the "
            "preprocessing fpc-infer uses, scored with the last checkpoint on 640x480 held-out views "
            "through the same reduction: 200 views at CAMERA's focal length (seed 2000) and 100 each "
            "rendered with fx = fy = 900 and 400 (seeds 2100, 2200); mean AP over the six classes, %, "
            "reference 3D IoU, pose-only, decoding min_area 10. Runs used 1 torch thread each, side "
            "by side with other work on the machine: the minutes are as measured, the steps are the "
            "budget. An interim row scores a checkpoint saved before the budget's end (`--interim`: "
            "the model of a validation, every 400 steps), at equal steps across levers.\n\n" + "\n".join(rows))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--levers", nargs="+", default=list(LEVERS), choices=list(LEVERS))
    p.add_argument("--jobs", type=int, default=2, help="levers trained side by side")
    p.add_argument("--out", default=os.path.join(lr.ROOT, "out", "bench_levers"))
    p.add_argument("--data", default=os.path.join(lr.ROOT, "out", "bench_levers", "data"),
                   help="renders: train640 and the held-out sets (made when missing)")
    p.add_argument("--only", help=argparse.SUPPRESS)
    p.add_argument("--interim", metavar="CHECKPOINT", nargs="?", const="checkpoints/best.pt",
                   help="score this checkpoint of each lever's run folder (default: best.pt, the "
                        "model of its latest validation) and write the table")
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args(argv)
    if args.only:
        run_lever(args.only, args.out, args.data)
        return 0
    if args.interim:
        for name in args.levers:
            if os.path.isfile(os.path.join(args.out, name, "run", args.interim)):
                score_interim(name, args.out, args.data, args.interim)
        body = table_body(args.out)
        print(body)
        if not args.no_write:
            update_section("Learning levers (bench_levers.py)", body)
        return 0
    render_set(args.data, TRAIN)
    held_out_sets(args.data)
    unfinished = [n for n in args.levers if not os.path.isfile(os.path.join(args.out, n, "lever.json"))]
    os.makedirs(args.out, exist_ok=True)
    procs = []
    for name in unfinished:
        if len(procs) >= args.jobs:
            procs.pop(0).wait()
        with open(os.path.join(args.out, f"{name}.log"), "w") as log:
            procs.append(subprocess.Popen([sys.executable, os.path.abspath(__file__), "--only", name,
                                           "--out", args.out, "--data", args.data],
                                          stdout=log, stderr=subprocess.STDOUT,
                                          env=dict(os.environ, OMP_NUM_THREADS="1")))
    for proc in procs:
        proc.wait()
    body = table_body(args.out)
    print(body)
    if not args.no_write:
        update_section("Learning levers (bench_levers.py)", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
