"""`datagen render` as a library call: shards, workers, resume, the dataset manifest, progress."""

from __future__ import annotations

import multiprocessing as mp
import os
import shutil
import signal
import tempfile
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import cv2
from tqdm import tqdm

import nocs
from datagen.config import DEFAULTS, RenderSetup, render_setup
from datagen.interrupts import interrupts_deferred, interrupts_raised, raise_if_interrupted
from datagen.limits import check_render_budget, check_scene_count
from datagen.shards import shard_indices
from datagen.worker import SceneWorker
from datagen.output.manifest import claim_manifest
from datagen.output.writer import damaged_model_files, remove_stale_temporaries, scene_damage, scene_dir
from nocs import categories
from nocs.output_folder import mark_shared_folder
from nocs.type_aliases import StrPath

if TYPE_CHECKING:
    import multiprocessing.context
    import multiprocessing.pool

COMMAND = "datagen render"


def manifest_of(setup: RenderSetup, n_scenes: int) -> dict[str, Any]:
    """The dataset manifest of a run's datagen.config.RenderSetup: resolved config, seed,
    intrinsics, categories, version (no run details such as workers or shards, so every way of
    making the same data writes the same)."""
    return {
        "format": "NOCS layout (CAMERA style): <scene:05d>/<view:04d>_{color,mask,coord,depth}.png, _meta.txt, _label.pkl",
        "generator": f"datagen {nocs.__version__}",
        "scenes": int(n_scenes),
        "views_per_scene": setup.views_per_scene,
        "seed": setup.seed,
        "intrinsics": setup.intrinsics.as_dict(),
        "backgrounds": setup.background_kind,
        "depth_unit": "mm",
        "obj_models": (None if setup.obj_models_subset is None
                       else f"obj_models/{setup.obj_models_subset}"),
        "categories": setup.table.manifest_entries(),
        "config": setup.config,
    }


_WORKER: SceneWorker | None = None    # a pool process's (_init_worker)


def _init_worker(setup: RenderSetup, out: StrPath, workers: int) -> None:
    global _WORKER
    # Mesa's llvmpipe rasterises with one thread per core in every process, and OpenCV runs its
    # own pool: share the cores between the workers instead of oversubscribing them (unless the
    # user chose LP_NUM_THREADS).
    share = max(1, (os.cpu_count() or 1) // workers)
    os.environ.setdefault("LP_NUM_THREADS", str(share))
    cv2.setNumThreads(share)
    _WORKER = SceneWorker(setup, out)


def _render_one(index: int) -> int:
    assert _WORKER is not None, "a pool process renders after _init_worker"
    return _WORKER.render_scene(index)


def set_damaged_aside(out: StrPath, index: int) -> None:
    """Move a damaged scene folder out of the way (then delete it, and its model files of another
    size, which the new scene writes again): the scene is pending again. A folder another run
    moved first is simply gone."""
    stale = damaged_model_files(out, index)
    aside = tempfile.mkdtemp(prefix=f".tmp-{index:05d}-damaged-", dir=out)
    try:
        os.replace(scene_dir(out, index), aside)
    except FileNotFoundError:
        pass
    shutil.rmtree(aside, ignore_errors=True)
    for path in stale:
        os.remove(path)


def _pool_without_sigint(ctx: multiprocessing.context.SpawnContext, n_proc: int, setup: RenderSetup,
                         out: StrPath) -> multiprocessing.pool.Pool:
    """A spawn Pool whose workers ignore SIGINT (its disposition at their start, which they keep):
    Ctrl-C reaches the main process alone, which stops them (no tracebacks from the workers). A
    Ctrl-C while the pool starts stays pending (blocked) and is raised once it has started."""
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    old_handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return ctx.Pool(n_proc, initializer=_init_worker, initargs=(setup, out, n_proc))
    finally:
        signal.signal(signal.SIGINT, old_handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)


def _render_pending(setup: RenderSetup, out: StrPath, pending: Sequence[int], workers: int, bar: tqdm) -> int:
    """Render the scenes `pending` (one process, or a pool of `workers`) -> views made."""
    made = 0
    if workers <= 1 or len(pending) <= 1:
        # SIGINT held from the worker's start to its GL context's release (a Ctrl-C raised in
        # trimesh, or in pyrender's __del__ on close, would be lost): raised between views and
        # scenes, or once the context is released
        with interrupts_deferred():
            worker = SceneWorker(setup, out)
            try:
                for i in pending:
                    n = worker.render_scene(i)
                    made += n
                    bar.update(n)
                    raise_if_interrupted()
            finally:
                worker.close()
        return made
    ctx = mp.get_context("spawn")
    n_proc = min(workers, len(pending))
    with interrupts_raised(), _pool_without_sigint(ctx, n_proc, setup, out) as pool:
        try:
            for n in pool.imap_unordered(_render_one, pending):
                made += n
                bar.update(n)
        except KeyboardInterrupt:
            pool.terminate()
            pool.join()                          # the workers are gone: drop their scenes in progress
            remove_stale_temporaries(out, pending)
            raise
    return made


def render_dataset(cfg: dict[str, Any], out: StrPath, n_scenes: int, workers: int = 1, shard: int = 0, n_shards: int = 1,
                   progress: bool = True, log: Callable[[str], object] | None = None,
                   table: categories.CategoryTable = categories.NOCS) -> dict[str, Any]:
    """Render scenes of `range(n_scenes)` belonging to the shard into `out`, skipping finished ones
    and rendering again (byte-identical) finished ones whose files do not match their done-record.

    Returns {"rendered": scenes made now, "skipped": scenes already there, "views": views made now,
    "repaired": [(scene index, why)]}. Output is byte-identical whatever `workers` and the
    sharding. ValueError / ConfigError / DataError for settings that cannot make a dataset (no
    scene, no view, more than memory or disk can hold), before anything is written. log: called
    with one line per scene found damaged (e.g. print). table: the category table of the classes
    (nocs.categories; the manifest records it).
    """
    if int(workers) < 1:
        raise ValueError(f"workers {workers}: must be at least 1")
    check_scene_count(n_scenes)
    # SIGINT held over the whole run (a Ctrl-C raised in a library or a finalizer, such as an
    # import's module-lock callback, would be lost): raised where the run can stop
    with interrupts_deferred():
        setup = render_setup(cfg, out, table)       # the config resolved once (frames read here)
        raise_if_interrupted()
        indices = shard_indices(n_scenes, shard, n_shards)
        views = setup.views_per_scene
        n_new = sum(not os.path.isdir(scene_dir(out, i)) for i in indices)
        check_render_budget(setup.width_px, setup.height_px, views, out, n_new, min(workers, max(1, n_new)))
        # held while this run renders; a folder rendered before a setting existed holds its default
        claim = claim_manifest(out, manifest_of(setup, n_scenes), added_defaults={"config": DEFAULTS})
        try:
            mark_shared_folder(out, COMMAND)   # its run marker (nocs.output_folder), once the folder is its
            raise_if_interrupted()
            return _render_claimed(setup, out, indices, workers, progress, log)
        finally:
            claim.release()


def _render_claimed(setup: RenderSetup, out: StrPath, indices: Sequence[int], workers: int, progress: bool,
                    log: Callable[[str], object] | None) -> dict[str, Any]:
    """render_dataset's work once the folder's settings are claimed."""
    views = setup.views_per_scene
    remove_stale_temporaries(out, indices)
    finished = [i for i in indices if os.path.isdir(scene_dir(out, i))]
    repaired = [(i, why) for i in finished if (why := scene_damage(out, i, views))]
    for i, why in repaired:
        if log is not None:
            log(f"datagen: scene {i:05d} is damaged ({why}): rendering it again")
        set_damaged_aside(out, i)
    pending = [i for i in indices if not os.path.isdir(scene_dir(out, i))]
    bar = tqdm(total=len(indices) * views, initial=(len(indices) - len(pending)) * views, unit="view",
               desc=f"render {out}", disable=not progress, smoothing=0.1)
    with bar:                                    # closed (its last line drawn) before any error
        made = _render_pending(setup, out, pending, workers, bar)
    return {"rendered": len(pending), "skipped": len(indices) - len(pending), "views": made,
            "repaired": repaired}
