"""Mutation testing (cosmic-ray) of nocs/, metrics/ and fastposecnn/postprocess/ against the tests
that cover each module -> the section "Mutation testing (bench_mutation.py)" of benchmarks/RESULTS.md.

    python benchmarks/bench_mutation.py [--paths nocs/safe_pickle.py metrics/ ...] [--timeout S]
                                        [--work DIR] [--recheck-survivors] [--no-record]

Not part of CI: one module takes minutes to hours (one pytest run per mutant, one process).
cosmic-ray is pinned in requirements-bench.txt (`make bench-mutation-setup` installs it into
.venv). Each module is mutated in a copy of the checkout's tracked files (the checkout itself is
never touched), and each mutant runs the module's covering tests (COVERING_TESTS, else the mirror
rule tests/<package>/test_<module>.py) with -x; a module with no covering test is listed, not run.
A mutant is killed when the tests fail, timed out when they run past --timeout (cosmic-ray counts
that as killed; counted apart here), survived when they pass. Sessions are kept in --work, so a
run stopped part-way resumes with the same --work; --recheck-survivors runs a kept session's
survivors again against the checkout's current tests (after tests were added for them). Survivors reviewed as harmless are explained
in REVIEWED_SURVIVORS (by module, line and mutation); others are listed as "not reviewed". The
section keeps the rows (and survivors) of modules recorded earlier and not run this time.
"""

import argparse
import filecmp
import glob
import os
import re
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.results_md import RESULTS_PATH, update_section  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REQUIREMENTS = "requirements-bench.txt"
DEFAULT_PATHS = ("nocs", "metrics", "fastposecnn/postprocess")
SECTION = "Mutation testing (bench_mutation.py)"

# module or folder (longest prefix wins) -> the test files that cover it
_POSTPROCESS_TESTS = ("tests/fastposecnn/postprocess/test_postprocess_voting.py",
                      "tests/fastposecnn/postprocess/test_postprocess_aggregate.py",
                      "tests/fastposecnn/postprocess/test_postprocess_components.py")
COVERING_TESTS = {
    "fastposecnn/postprocess/": _POSTPROCESS_TESTS,
    # only the aggregate tests call these (the voting and component tests would run first, ~1 s
    # per mutant for nothing)
    "fastposecnn/postprocess/aggregate.py": ("tests/fastposecnn/postprocess/test_postprocess_aggregate.py",),
    "fastposecnn/postprocess/compress.py": ("tests/fastposecnn/postprocess/test_postprocess_aggregate.py",),
    "fastposecnn/postprocess/pose.py": ("tests/fastposecnn/postprocess/test_postprocess_aggregate.py",),
    "nocs/label_io.py": ("tests/nocs/test_label_io.py", "tests/nocs/test_dataset_io.py"),
    "nocs/cameras.py": ("tests/nocs/test_dataset_io.py", "tests/nocs/test_cli_args.py"),
    "metrics/iou3d.py": ("tests/metrics/test_iou3d.py", "tests/metrics/test_symmetry_folds.py"),
    "metrics/ap.py": ("tests/metrics/test_ap.py",),
    "metrics/pose_errors.py": ("tests/metrics/test_pose_errors.py", "tests/metrics/test_symmetry_folds.py"),
    "metrics/matching.py": ("tests/metrics/test_matching.py",),
    "metrics/evaluate.py": ("tests/metrics/test_evaluate.py", "tests/metrics/test_symmetry_folds.py"),
}

# cosmic-ray operators left out: they put random values in place of variables (a new mutant set
# every `init`, so scores would not compare between runs)
EXCLUDED_OPERATORS = ("core/VariableReplacer", "core/VariableInserter")

_AP_BLOCKS = ("equivalent: the bound on a block's temporaries only sets how many columns (thresholds) "
              "one block takes, at least 1, and the columns are independent, so every bound gives the "
              "same APs (test_ap.py checks blocks of 3 columns and of 1)")
_ANNOTATION = ("equivalent: an annotation of a module with `from __future__ import annotations` is never "
               "evaluated (mypy checks it: tests/test_types.py)")
_NEGATIVE_RESHAPE = "equivalent: numpy's reshape infers the one negative length, -2 (or ~1) as -1"
_NO_EARLY_RETURN = ("equivalent: without the early return, no pairs go through the general path "
                    "to the same two empty float64 arrays (test_empty_input)")
_FOLD_ONE = ("equivalent: the fold counts taken now also include 1 (or those of continuous-symmetric "
             "rows, which the rows' own mask drops); one turn of 1 fold is the identity, the plain "
             "error")
_SYMMETRIC_ROWS = ("equivalent: the rows this also selects are continuous-symmetric ones, whose error "
                   "is taken from the y axes (cos_y), not from the cos_full the loop writes")
_ZERO_UNION = ("equivalent: union = v1 + v2 - intersection >= max(v1, v2) >= 0, and where it is 0 "
               "the intersection is 0 too, so each guard gives 0 there")
_AP_EXTRA_STEPS = ("equivalent: the recall increments past the n_gt-th are never looked up (a class has "
                   "at most n_gt true positives, so the TP count indexing them stops at n_gt)")

# (module, line, operator) -> why the surviving mutant is harmless (an equivalent mutant, or one
# whose difference no input of the module's contract reaches)
REVIEWED_SURVIVORS = {
    ("nocs/safe_pickle.py", 26, "core/ReplaceBinaryOperator_BitOr_BitXor"):
        "equivalent: the builtins pairs and these pairs are disjoint sets, so ^ is |",
    ("nocs/safe_pickle.py", 27, "core/ReplaceBinaryOperator_BitOr_BitXor"):
        "equivalent: the numpy core pairs are disjoint from the others, so ^ is |",
    ("nocs/safe_pickle.py", 31, "core/AddNot"):
        "equivalent with numpy 2.x, which still has numpy.core as an alias of numpy._core (the "
        "same functions either way; a DeprecationWarning at most, once per process)",
    ("nocs/safe_pickle.py", 44, "core/NumberReplacer"):
        "equivalent: the first '.' after 'numpy.' lies at index 10 ('numpy.core.') or 11, so a "
        "search from 5, 6 or 7 finds the same one",
    ("fastposecnn/postprocess/compress.py", 29, "core/ReplaceComparisonOperator_Gt_NotEq"):
        "equivalent: the class map is an argmax index, never negative, so != 0 is > 0",
    ("fastposecnn/postprocess/compress.py", 51, "core/ReplaceComparisonOperator_Eq_LtE"):
        "equivalent: a per-pixel table is (N,) or (N, n), never 0-d",
    ("metrics/ap.py", 18, "core/NumberReplacer"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_Add"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_BitAnd"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_BitOr"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_BitXor"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_Div"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_FloorDiv"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_Mod"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_Mul"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_Pow"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_RShift"): _AP_BLOCKS,
    ("metrics/ap.py", 18, "core/ReplaceBinaryOperator_LShift_Sub"): _AP_BLOCKS,
    ("metrics/ap.py", 28, "core/ReplaceBinaryOperator_Add_LShift"): _AP_EXTRA_STEPS,
    ("metrics/ap.py", 28, "core/NumberReplacer"): _AP_EXTRA_STEPS,
    ("metrics/ap.py", 42, "core/ReplaceComparisonOperator_Eq_LtE"):
        "equivalent: n_gt is a count of ground truths, never negative",
    ("metrics/ap.py", 44, "core/ReplaceComparisonOperator_Eq_LtE"):
        "equivalent: N is a row count, never negative",
    ("metrics/ap.py", 48, "core/NumberReplacer"): _AP_BLOCKS,
    ("metrics/ap.py", 58, "core/NumberReplacer"):
        "equivalent: the value put at non-TP rows is multiplied by their weight 0 (no recall step), and "
        "a TP row's running maximum is a precision > 0, above any value <= 0 put there",
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_Add"): _AP_BLOCKS,
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_BitAnd"): _AP_BLOCKS,
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_BitOr"): _AP_BLOCKS,
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_BitXor"): _AP_BLOCKS,
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_LShift"): _AP_BLOCKS,
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_Mod"): _AP_BLOCKS,
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_Mul"): _AP_BLOCKS,
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_Pow"): _AP_BLOCKS,
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_RShift"): _AP_BLOCKS,
    ("metrics/ap.py", 48, "core/ReplaceBinaryOperator_FloorDiv_Sub"): _AP_BLOCKS,
    ("metrics/ap.py", 67, "core/ReplaceComparisonOperator_Eq_LtE"):
        "equivalent: tp is (N,) or (T, N); a 0-d tp is no table of predictions either way",
    ("fastposecnn/postprocess/aggregate.py", 5, "core/NumberReplacer"):
        "harmless: 11 or 13 power steps instead of 12 give the same mean quaternion to float32 "
        "(measured on 500 noisy copies, sigma 0.05 and 0.3) and differ (< 1e-5 at sigma 0.6, "
        "1e-3 near-uniform) only where the eigen-gap is small, i.e. no mean rotation is defined",
    ("fastposecnn/postprocess/aggregate.py", 18, "core/NumberReplacer"):
        "equivalent: gathering rows instead of columns of the symmetric sum of q q^T, or index "
        "-1 (or a repeated index column) of a 1-wide gather, takes the same start vector",
    ("fastposecnn/postprocess/aggregate.py", 20, "core/NumberReplacer"):
        "equivalent: [..., -1] of the (count, 4, 1) product is [..., 0]",
    ("fastposecnn/postprocess/aggregate.py", 22, "core/ReplaceComparisonOperator_Lt_LtE"):
        "equivalent: flipping a quaternion with w = 0 keeps w = 0 and the rotation (q and -q)",
    ("fastposecnn/postprocess/aggregate.py", 37, "core/NumberReplacer"):
        "equivalent for clamp(min=0): every instance break_masks or instances_from_map makes has at "
        "least one pixel, so the clamp only guards an empty instance no caller makes (min=2 is "
        "killed by the one-pixel instance of test_aggregate_equals_per_instance_loop)",
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_Add"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_BitAnd"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_BitXor"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_Div"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_FloorDiv"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_LShift"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_Mod"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_Mul"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_Pow"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_RShift"): _ANNOTATION,
    ("nocs/resize.py", 18, "core/ReplaceBinaryOperator_BitOr_Sub"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_Add"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_BitAnd"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_BitXor"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_Div"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_FloorDiv"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_LShift"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_Mod"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_Mul"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_Pow"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_RShift"): _ANNOTATION,
    ("nocs/resize.py", 28, "core/ReplaceBinaryOperator_BitOr_Sub"): _ANNOTATION,
    **{("metrics/pose_errors.py", line, op): _NEGATIVE_RESHAPE for line, op in (
        (37, "core/NumberReplacer"), (38, "core/NumberReplacer"), (39, "core/NumberReplacer"),
        (37, "core/ReplaceUnaryOperator_USub_Invert"), (38, "core/ReplaceUnaryOperator_USub_Invert"),
        (39, "core/ReplaceUnaryOperator_USub_Invert"), (47, "core/NumberReplacer"),
        (47, "core/ReplaceUnaryOperator_USub_Invert"))},
    ("metrics/pose_errors.py", 40, "core/ReplaceComparisonOperator_Eq_LtE"):
        "equivalent: a length is never negative",
    **{("metrics/pose_errors.py", 40, op): _NO_EARLY_RETURN
       for op in ("core/NumberReplacer", "core/ReplaceComparisonOperator_Eq_Lt")},
    ("metrics/pose_errors.py", 44, "core/ReplaceBinaryOperator_Mul_Pow"):
        "equivalent: the y columns of rotations_of's rotations have norm 1 (to rounding), and 1 ** 1 "
        "= 1 * 1",
    **{("metrics/pose_errors.py", 48, op): _FOLD_ONE for op in (
        "core/ReplaceBinaryOperator_BitAnd_Add", "core/ReplaceBinaryOperator_BitAnd_BitOr",
        "core/NumberReplacer")},
    ("metrics/pose_errors.py", 48, "core/ReplaceBinaryOperator_BitAnd_Mul"):
        "equivalent: * of two bool arrays is &",
    ("metrics/pose_errors.py", 49, "core/ReplaceBinaryOperator_BitAnd_Mul"):
        "equivalent: * of two bool arrays is &",
    **{("metrics/pose_errors.py", 49, "core/ReplaceBinaryOperator_BitAnd_" + op): _SYMMETRIC_ROWS
       for op in ("Div", "FloorDiv", "Pow", "LShift")},
    ("metrics/pose_errors.py", 49, "core/ReplaceComparisonOperator_Eq_GtE"):
        "equivalent: fold counts are taken in increasing order, so a row of m folds, also given "
        "each smaller count's minimum, is last written by its own m",
    ("metrics/pose_errors.py", 49, "core/NumberReplacer"):
        "equivalent: np.nonzero of a 1-d array is a 1-tuple, so [-1] is [0]",
    ("metrics/iou3d.py", 26, "core/NumberReplacer"):
        "equivalent: the block size of pairs only bounds the temporaries; the pairs are "
        "independent (test_iou3d.py checks blocks of 2)",
    ("metrics/iou3d.py", 46, "core/ReplaceBinaryOperator_Mul_Div"):
        "equivalent: the corner signs are +-1, so 0.5 / s is 0.5 * s",
    ("metrics/iou3d.py", 65, "core/ReplaceComparisonOperator_GtE_Gt"):
        "equivalent: an overlap extent of exactly 0 makes the product 0 either way",
    ("metrics/iou3d.py", 68, "core/NumberReplacer"):
        "equivalent for the guards' constants (union > -1, or 0 or 2 in place of the divisor 1): a "
        "union is never negative, where it is 0 the intersection is 0 too and the outer where "
        "gives 0 whatever the guarded division gave (a zero union giving 1 is killed by "
        "test_boxes_of_no_volume_give_zero_not_nan)",
    **{("metrics/iou3d.py", 83, "core/ReplaceBinaryOperator_BitOr_" + op): _ANNOTATION
       for op in "Add BitAnd BitXor Div FloorDiv LShift Mod Mul Pow RShift Sub".split()},
    **{("metrics/iou3d.py", line, op): _NEGATIVE_RESHAPE for line in (91, 92, 93, 94, 95, 98)
       for op in ("core/NumberReplacer", "core/ReplaceUnaryOperator_USub_Invert")},
    **{("metrics/iou3d.py", 100, op): (
        "equivalent: the fold counts taken now also include 1 (or those of continuous-symmetric "
        "rows, which the rows' own mask drops); the rows of 1 fold are then written again by the "
        "plain block") for op in ("core/ReplaceBinaryOperator_BitAnd_BitOr",
                                  "core/ReplaceBinaryOperator_BitAnd_Add", "core/NumberReplacer")},
    **{("metrics/iou3d.py", line, "core/ReplaceBinaryOperator_BitAnd_Mul"):
       "equivalent: * of two bool arrays is &" for line in (99, 100, 101)},
    ("metrics/iou3d.py", 101, "core/ReplaceBinaryOperator_BitAnd_FloorDiv"):
        "equivalent: // of two bool arrays is & (numpy gives 0 for a division by False)",
    ("metrics/iou3d.py", 46, "core/ReplaceBinaryOperator_Mul_Mod"):
        "equivalent: the corner signs are +-1, and 0.5 % 1 = 0.5, 0.5 % -1 = -0.5 (the sign of the "
        "divisor), so 0.5 % s is 0.5 * s",
    ("metrics/iou3d.py", 47, "core/NumberReplacer"):
        "equivalent: a 4 x 4 matrix has no column past 3, so [3:5] is [3:4]",
    ("metrics/iou3d.py", 47, "core/ReplaceBinaryOperator_Add_Sub"):
        "equivalent: R c - t is minus (R (-c) + t): both boxes of a pair reflected through the "
        "origin (their corners in another order, the same for both), which keeps each overlap and "
        "extent (hi - lo), so the IoU, in both variants",
    ("metrics/iou3d.py", 74, "core/NumberReplacer"):
        "equivalent: tiling the identity into (n, 4, 8) adds columns 4-7 that are never read "
        "(the corners take [:3, :3] and [:3, 3:4])",
    ("metrics/iou3d.py", 46, "core/NumberReplacer"):
        "equivalent for -0.5: the negated corner signs are the same 8 corners in another order, "
        "the same order for both boxes of a pair, and IoU (in both variants) is a product over the "
        "corner indices, which does not depend on their order",
    ("metrics/iou3d.py", 68, "core/ReplaceComparisonOperator_Gt_NotEq"): _ZERO_UNION,
    ("metrics/iou3d.py", 68, "core/ReplaceComparisonOperator_Gt_GtE"): _ZERO_UNION,
    ("metrics/iou3d.py", 79, "core/NumberReplacer"):
        "equivalent: the IoUs are >= 0 already (iou_from_bounds never gives NaN), so a floor at -1 "
        "or at 0 changes nothing",
    ("metrics/iou3d.py", 101, "core/ReplaceComparisonOperator_Eq_GtE"):
        "equivalent: fold counts are taken in increasing order, so a row of m folds, also given "
        "each smaller count's best, is last written by its own m",
    ("metrics/iou3d.py", 101, "core/NumberReplacer"):
        "equivalent: np.nonzero of a 1-d array is a 1-tuple, so [-1] is [0]",
    ("metrics/iou3d.py", 109, "core/NumberReplacer"):
        "equivalent: np.nonzero of a 1-d array is a 1-tuple, so [-1] is [0]",
    ("nocs/resize.py", 32, "core/NumberReplacer"):
        "equivalent: values are (H, W) (ids, depth), whose shape[:3] is shape[:2]",
}


def covering_tests(module):
    """Test files covering `module` (a path relative to the root) -> tuple (empty: none)."""
    best = max((p for p in COVERING_TESTS if module == p or (p.endswith("/") and module.startswith(p))),
               key=len, default=None)
    if best is not None:
        return COVERING_TESTS[best]
    package, name = os.path.split(module)
    mirror = os.path.join("tests", package, "test_" + name)
    return (mirror,) if os.path.isfile(os.path.join(ROOT, mirror)) else ()


def modules_under(paths):
    """Files and folders (relative to the root) -> the .py modules they hold, sorted (no __init__)."""
    out = set()
    for path in paths:
        path = os.path.relpath(os.path.abspath(path), ROOT) if os.path.isabs(path) else path.rstrip("/")
        if os.path.isdir(os.path.join(ROOT, path)):
            found = glob.glob(os.path.join(ROOT, path, "**", "*.py"), recursive=True)
            out.update(os.path.relpath(f, ROOT) for f in found if not f.endswith("__init__.py")
                       and "/testing/" not in f)
        elif path.endswith(".py") and os.path.isfile(os.path.join(ROOT, path)):
            out.add(path)
        else:
            sys.exit(f"error: {path}: not a Python module or folder of the project")
    return sorted(out)


def copy_checkout(dest):
    """The tracked files of the checkout (with their working-tree contents) -> dest."""
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in filter(None, files.decode().split("\0")):
        src = os.path.join(ROOT, rel)
        if os.path.isfile(src) and not os.path.islink(src):
            os.makedirs(os.path.dirname(os.path.join(dest, rel)), exist_ok=True)
            shutil.copy2(src, os.path.join(dest, rel))


def _config(module, tests, timeout):
    test_command = (f"{sys.executable} -m pytest -x -q -p no:cacheprovider "
                    + " ".join(tests))
    excluded = ", ".join(f'"{op}"' for op in EXCLUDED_OPERATORS)
    return (f'[cosmic-ray]\nmodule-path = "{module}"\ntimeout = {timeout}\nexcluded-modules = []\n'
            f'test-command = "{test_command}"\n\n[cosmic-ray.distributor]\nname = "local"\n\n'
            f'[cosmic-ray.filters.operators-filter]\nexclude-operators = [{excluded}]\n')


def _tool(name):
    path = os.path.join(os.path.dirname(sys.executable), name)
    if not os.path.isfile(path):
        sys.exit(f"error: {path}: not installed; install the pins of {REQUIREMENTS} "
                 "(make bench-mutation-setup)")
    return path


def recheck_survivors(module, tree, session):
    """Refresh the copy `tree` from the checkout and make the session's survivors pending again.

    The mutants are positions in the module's text, so the module must be the one mutated.
    """
    if not filecmp.cmp(os.path.join(ROOT, module), os.path.join(tree, module), shallow=False):
        sys.exit(f"error: {module}: changed since its session in {os.path.dirname(tree)} was made; "
                 "start a new session (another --work) to mutate the new text")
    copy_checkout(tree)
    with sqlite3.connect(session) as db:
        db.execute("DELETE FROM work_results WHERE test_outcome = 'SURVIVED'")


def run_module(module, work, timeout, env, recheck=False):
    """Mutate one module in a copy under `work` -> dict of counts and survivors.

    recheck: run the survivors of a kept session again against the checkout's current tests.
    """
    tests = covering_tests(module)
    row = {"module": module, "tests": tests, "killed": 0, "survived": 0, "timeout": 0,
           "incompetent": 0, "survivors": [], "seconds": 0.0}
    if not tests:
        return row
    tag = module.replace("/", "_")[:-3]
    tree, session, config = (os.path.join(work, tag + s) for s in ("-tree", ".sqlite", ".toml"))
    if not os.path.isdir(tree):
        copy_checkout(tree + ".part")
        os.replace(tree + ".part", tree)
    with open(config, "w") as f:
        f.write(_config(module, tests, timeout))
    start = time.perf_counter()
    if not os.path.exists(session):
        subprocess.run([_tool("cosmic-ray"), "init", config, session + ".part"], cwd=tree, env=env, check=True)
        subprocess.run([_tool("cr-filter-operators"), session + ".part", config], cwd=tree, env=env, check=True)
        os.replace(session + ".part", session)
    elif recheck:
        recheck_survivors(module, tree, session)
    subprocess.run([_tool("cosmic-ray"), "exec", config, session], cwd=tree, env=env, check=True)
    spent = session + ".seconds"        # summed over the runs that worked on this session
    row["seconds"] = time.perf_counter() - start + (float(open(spent).read()) if os.path.exists(spent) else 0)
    with open(spent, "w") as f:
        f.write(str(row["seconds"]))
    from cosmic_ray.work_db import WorkDB, use_db
    with use_db(session, WorkDB.Mode.open) as db:
        for item, result in db.completed_work_items:
            if result.worker_outcome.value == "skipped":
                continue
            outcome = result.test_outcome.value if result.test_outcome else "incompetent"
            if outcome == "killed" and (result.output or "").strip() == "timeout":
                outcome = "timeout"
            row[outcome] += 1
            if outcome == "survived":
                spec = item.mutations[0]
                changed = [l[1:].strip() for l in (result.diff or "").splitlines()
                           if l.startswith("+") and not l.startswith("+++")]
                row["survivors"].append((spec.start_pos[0], spec.operator_name, changed[0] if changed else ""))
    row["survivors"].sort()
    return row


_ROW = re.compile(r"^\| `(?P<module>[^`]+)` \| (?P<tests>[^|]*) \| (?P<killed>\d+) \| (?P<survived>\d+) "
                  r"\| (?P<timeout>\d+) \| (?P<incompetent>\d+) \| [^|]* \| (?P<minutes>[\d.]+) \|"
                  r"(?: (?P<date>\d{4}-\d\d-\d\d \d\d:\d\d) UTC \|)?$")


def recorded_rows(path=RESULTS_PATH):
    """The rows of this section in RESULTS.md -> {module: row}, each with its survivor lines as
    written (`kept`: True), so that a run of some modules keeps the others' earlier results."""
    text = open(path).read() if os.path.exists(path) else ""
    section = re.search(rf"<!-- begin {re.escape(SECTION)} -->.*?<!-- end {re.escape(SECTION)} -->", text, re.S)
    if section is None:
        return {}
    stamp = re.search(r"date: (\d{4}-\d\d-\d\d \d\d:\d\d) UTC", section.group(0))
    rows = {}
    for line in section.group(0).splitlines():
        row = _ROW.match(line)
        survivor = re.match(r"^- `([^`:]+):\d+` ", line)
        if row:
            rows[row["module"]] = dict(
                {k: int(row[k]) for k in ("killed", "survived", "timeout", "incompetent")},
                module=row["module"], tests=row["tests"], seconds=60 * float(row["minutes"]),
                date=row["date"] or (stamp.group(1) if stamp else "?"), survivors=[], kept=True)
        elif survivor and survivor.group(1) in rows:
            rows[survivor.group(1)]["survivors"].append(line)
    return rows


def _survivor_lines(row):
    if row.get("kept"):
        return row["survivors"]
    return [f"- `{row['module']}:{line}` {op.split('/')[-1]}: `{text}`: "
            + REVIEWED_SURVIVORS.get((row["module"], line, op), "not reviewed")
            for line, op, text in row["survivors"]]


def markdown(rows, timeout):
    """Rows (this run's, and kept ones of earlier runs) -> the section's Markdown."""
    rows = sorted(rows, key=lambda r: r["module"])
    run = [r for r in rows if r["tests"]]
    wall = sum(r["seconds"] for r in run)
    not_run = sorted(set(modules_under(DEFAULT_PATHS)) - {r["module"] for r in rows})
    tot = {k: sum(r[k] for r in run) for k in ("killed", "survived", "timeout", "incompetent")}
    scored = tot["killed"] + tot["timeout"] + tot["survived"]
    lines = [f"cosmic-ray 8.9.0, one process, each mutant against its module's covering tests "
             f"(`pytest -x`), {timeout:g} s timeout per mutant; {wall / 60:.0f} min in all. "
             "Score = (killed + timeout) / (killed + timeout + survived); incompetent mutants "
             "(not valid code) are not scored. Date: when the module's row was recorded; a row older "
             "than this record is kept from an earlier run (its module not mutated again since).", "",
             "| module | covering tests | killed | survived | timeout | incompetent | score | minutes | date |",
             "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    now = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M")
    for r in rows:
        if not r["tests"]:
            lines.append(f"| `{r['module']}` | none | | | | | not run | | |")
            continue
        n = r["killed"] + r["timeout"] + r["survived"]
        score = f"{100 * (r['killed'] + r['timeout']) / n:.1f} %" if n else "-"
        tests = r["tests"] if r.get("kept") else ", ".join(f"`{os.path.basename(t)}`" for t in r["tests"])
        lines.append(f"| `{r['module']}` | {tests} | {r['killed']} | {r['survived']} | {r['timeout']} "
                     f"| {r['incompetent']} | {score} | {r['seconds'] / 60:.1f} | {r.get('date', now)} UTC |")
    if scored:
        lines.append(f"| all | | {tot['killed']} | {tot['survived']} | {tot['timeout']} | "
                     f"{tot['incompetent']} | {100 * (tot['killed'] + tot['timeout']) / scored:.1f} % | | |")
    lines += ["", "Survivors (line, cosmic-ray operator, the mutated line) and why each is harmless:", ""]
    survivors = [line for r in run for line in _survivor_lines(r)]
    lines += survivors or ["- none"]
    if not_run:
        lines += ["", f"Not run in this record ({len(not_run)} modules): "
                  + ", ".join(f"`{m}`" for m in not_run) + "."]
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--paths", nargs="+", default=list(DEFAULT_PATHS),
                    help="modules or folders, relative to the root (default: %(default)s)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per mutant's test run")
    ap.add_argument("--work", help="folder for the copies and sessions (kept; default: a temporary one)")
    ap.add_argument("--recheck-survivors", action="store_true",
                    help="run the survivors of the sessions in --work again against the current tests")
    ap.add_argument("--no-record", action="store_true", help="print the table only")
    args = ap.parse_args()
    if args.recheck_survivors and not args.work:
        ap.error("--recheck-survivors needs the --work folder of the sessions to recheck")
    modules = modules_under(args.paths)
    work = args.work or tempfile.mkdtemp(prefix="bench_mutation-")
    os.makedirs(work, exist_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS="1", PYOPENGL_PLATFORM="egl")
    rows = []
    for module in modules:
        print(f"mutating {module} (tests: {' '.join(covering_tests(module)) or 'none'})", flush=True)
        rows.append(run_module(module, work, args.timeout, dict(env, PYTHONPATH=os.path.join(
            work, module.replace("/", "_")[:-3] + "-tree")), recheck=args.recheck_survivors))
    kept = recorded_rows()
    existing = set(modules_under(DEFAULT_PATHS))
    rows += [row for module, row in kept.items() if module in existing and module not in modules]
    body = markdown(rows, args.timeout)
    print(body)
    if not args.no_record:
        update_section(SECTION, body)
    if not args.work:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
