"""The decoding ceiling: labels -> dense targets -> oracle raw outputs -> decode -> evaluation.

Renders fresh views with `datagen render`, feeds the oracle's outputs through the same
post-processing as the network's (fastposecnn.postprocess.decode) and scores them with
metrics.evaluate. Aim: mean 3D50 and 5°2cm >= 90. Each GT missed at 3D50 is explained:
merged (its detection's mask also covers another GT of its class: touching same-class
objects), dropped (no detection over it: fewer than min_area pixels), or pose (detected but the
recovered box is off). Writes the section "Decoding ceiling (bench_oracle.py)" of RESULTS.md.

    python benchmarks/bench_oracle.py [--scenes 10] [--size 640x480] [--min-area 64]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.results_md import update_section
from metrics.report.markdown import markdown_table
from fastposecnn.data import NocsViews, collate
from fastposecnn.inference.oracle import oracle_outputs
from nocs import categories
from nocs.results_io import result_record
from fastposecnn.config import DECODE, DECODE_FALLBACK
from fastposecnn.postprocess import decode
from fastposecnn.training.validate import gt_from_instances

METRICS = ("3D25", "3D50", "5°2cm", "5°5cm", "10°5cm", "10°10cm")


def render(out, scenes, size, seed):
    exe = os.path.join(os.path.dirname(sys.executable), "datagen")
    subprocess.run([exe, "render", "--scenes", str(scenes), "--out", out, "--size", size, "--seed",
                    str(seed), "--workers", "2", "--quiet"], check=True)


def classify_misses(results, detections, instances):
    """Reasons GTs are not matched at 3D IoU 0.5 -> counts {merged, dropped, pose} and examples."""
    from metrics.iou3d import iou_3d

    counts = {"merged": 0, "dropped": 0, "pose": 0}
    for res, det, inst in zip(results, detections, instances):
        gt_masks = inst["masks"].numpy()
        pred_masks = det.masks.cpu().numpy() if det.masks is not None else np.zeros((0,) + gt_masks.shape[1:], bool)
        for g in range(len(res["gt_class_ids"])):
            same = res["pred_class_ids"] == res["gt_class_ids"][g]
            ious = np.zeros(len(same))
            if same.any():
                sym = np.full(int(same.sum()), categories.is_symmetric(res["gt_class_ids"][g],
                                                                       res["gt_handle_visibility"][g] != 0))
                ious[same] = iou_3d(res["pred_RTs"][same], res["pred_scales"][same],
                                    np.repeat(res["gt_RTs"][g:g + 1], same.sum(), 0),
                                    np.repeat(res["gt_scales"][g:g + 1], same.sum(), 0), sym, "reference")
            if ious.size and ious.max() > 0.5:
                continue
            overlap = (pred_masks & gt_masks[g][None]).sum((1, 2)) if len(pred_masks) else np.zeros(0)
            if overlap.size == 0 or overlap.max() == 0:
                counts["dropped"] += 1
                continue
            j = int(overlap.argmax())
            covered = [(pred_masks[j] & gt_masks[k]).sum() > 0 for k in range(len(gt_masks))
                       if k != g and res["gt_class_ids"][k] == res["gt_class_ids"][g]]
            counts["merged" if any(covered) else "pose"] += 1
    return counts


def run(scenes, size, min_area, seed, data_dir=None):
    tmp = None
    if data_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_oracle_")
        data_dir = os.path.join(tmp.name, "val")
        t0 = time.perf_counter()
        render(data_dir, scenes, size, seed)
        print(f"rendered {scenes} scenes in {time.perf_counter() - t0:.0f} s", flush=True)
    ds = NocsViews(data_dir)
    loader = torch.utils.data.DataLoader(ds, batch_size=4, collate_fn=collate, num_workers=1)
    results, dets_all, inst_all = [], [], []
    t0 = time.perf_counter()
    for batch in loader:
        dets = decode(oracle_outputs(batch), batch["K"], min_area=min_area, masks=True)
        for det, inst, view in zip(dets, batch["instances"], batch["views"]):
            results.append(result_record(view, view + "_color.png", gt_from_instances(inst), det.numpy()))
        dets_all += dets
        inst_all += batch["instances"]
    decode_s = time.perf_counter() - t0
    from metrics.evaluate import evaluate

    table = evaluate(results).summary()
    misses = classify_misses(results, dets_all, inst_all)
    n_gt = sum(len(r["gt_class_ids"]) for r in results)
    cli_table = cli_oracle(data_dir, min_area)
    if tmp is not None:
        tmp.cleanup()
    return table, misses, n_gt, len(results), decode_s, cli_table


def cli_oracle(data_dir, min_area):
    """The same check through the command line: `fpc-infer --oracle` then metrics.evaluate."""
    import glob

    from metrics.evaluate import evaluate

    with tempfile.TemporaryDirectory(prefix="oracle_cli_") as out:
        exe = os.path.join(os.path.dirname(sys.executable), "fpc-infer")
        subprocess.run([exe, "--oracle", "--dataset", data_dir, "--out", out, "--intrinsics", "camera",
                        "--batch", "4", "--no-overlays", "--set", f"min_area={min_area}"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return evaluate(sorted(glob.glob(os.path.join(out, "results_*.pkl")))).summary()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenes", type=int, default=10)
    p.add_argument("--size", default="640x480")
    p.add_argument("--min-area", type=int, default=DECODE_FALLBACK["min_area"])
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--dataset", help="score this NOCS-layout folder instead of fresh renders")
    args = p.parse_args(argv)
    table, misses, n_gt, n_views, decode_s, cli_table = run(args.scenes, args.size, args.min_area, args.seed, args.dataset)
    cols = [c for c in METRICS if c in table.columns]
    md = markdown_table(table[cols], digits=1)
    mean = table.loc["mean"]
    ok = mean["3D50"] >= 90 and mean["5°2cm"] >= 90
    body = (f"Oracle raw outputs (the dense targets built from the labels: one-hot logits, exact "
            f"quaternion, unit vectors, log z, sizes) through `fastposecnn.postprocess.decode` "
            f"(min_area {args.min_area}) and `metrics.evaluate` (reference 3D IoU variant, pose-only AP) "
            f"on {n_views} {'freshly rendered ' if not args.dataset else ''}views at {args.size} "
            f"({n_gt} GT instances, seed {args.seed}); decode took {decode_s:.1f} s on the CPU.\n\n"
            f"{md}\n\n"
            f"Mean 3D50 {mean['3D50']:.1f}, 5°2cm {mean['5°2cm']:.1f}: aim (>= 90 each) "
            f"{'met' if ok else 'NOT met'}.\n\n"
            f"GTs missed at 3D IoU 0.5 ({sum(misses.values())} of {n_gt}): {misses['merged']} merged with a "
            f"touching same-class object by mask breaking, {misses['dropped']} dropped (smaller than "
            f"min_area or no pixels after decoding), {misses['pose']} detected with a wrong box "
            f"(partly merged or occluded so the voted centre / mean depth of the component is off).\n\n"
            f"The same views through the command line (`fpc-infer --oracle --dataset DIR`, then "
            f"metrics.evaluate): mean 3D50 {cli_table.loc['mean', '3D50']:.1f}, "
            f"5°2cm {cli_table.loc['mean', '5°2cm']:.1f}.")
    update_section("Decoding ceiling (bench_oracle.py)", body)
    print(table[cols].round(1).to_string())
    print(f"misses at 3D50: {misses}")
    print(f"oracle: 3D50 {mean['3D50']:.1f} 5°2cm {mean['5°2cm']:.1f} ({n_views} views, {n_gt} GT)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
