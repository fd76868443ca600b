"""`datagen render` as a library call: shards, workers, resume, the dataset manifest, progress."""

import json
import multiprocessing as mp
import os
import shutil
import signal
import tempfile

import cv2
from tqdm import tqdm

import nocs
from datagen.config import render_setup
from datagen.interrupts import interrupts_remembered, raise_if_interrupted
from datagen.limits import check_render_budget, check_scene_count
from datagen.worker import SceneWorker
from datagen.output.writer import damaged_model_files, remove_stale_temporaries, scene_damage, scene_dir
from nocs import categories
from nocs.atomic import atomic_write_bytes
from nocs.config import check_same_settings
from nocs.dataset_io import MANIFEST_NAME
from nocs.errors import DataError
from nocs.output_folder import mark_shared_folder

COMMAND = "datagen render"


def shard_indices(n_scenes, shard, n_shards):
    """Scene indices of shard `shard` (0-based) of `n_shards`: a contiguous block of range(n)."""
    if not 0 <= shard < n_shards:
        raise ValueError(f"shard {shard + 1}/{n_shards}: expected 1..{n_shards}")
    per = -(-n_scenes // n_shards)
    return list(range(shard * per, min(n_scenes, (shard + 1) * per)))


def manifest_of(setup, n_scenes):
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


def has_scenes(out):
    """True when `out` holds at least one finished scene folder (<scene:05d>)."""
    return any(len(name) == 5 and name.isdigit() and os.path.isdir(os.path.join(out, name))
               for name in os.listdir(out))


def write_or_check_manifest(out, setup, n_scenes):
    """Create the manifest, or check that an existing one was made with the same settings.

    The check applies once the folder holds a finished scene: a manifest left by a run that
    failed (or was killed) before its first scene blocks nothing and is simply rewritten. A
    dataset may be extended (more scenes, same settings): the manifest then records the larger
    count.
    """
    path = os.path.join(out, MANIFEST_NAME)
    new = manifest_of(setup, n_scenes)
    os.makedirs(out, exist_ok=True)
    if os.path.exists(path) and has_scenes(out):
        try:
            with open(path) as f:
                old = json.load(f)
        except (OSError, json.JSONDecodeError) as err:
            raise DataError(path, f"unreadable manifest ({err})") from None
        if not isinstance(old, dict):
            raise DataError(path, "unreadable manifest (not a JSON object)")
        check_same_settings(path, old, new, "the folder holds data made with other settings",
                            "resume with the same arguments or choose another --out", ignore=("scenes",))
        new["scenes"] = max(int(old.get("scenes", 0)), int(n_scenes))
    atomic_write_bytes(path, (json.dumps(new, indent=1, sort_keys=True) + "\n").encode())


_WORKER = None


def _init_worker(setup, out, workers):
    global _WORKER
    # Mesa's llvmpipe rasterises with one thread per core in every process, and OpenCV runs its
    # own pool: share the cores between the workers instead of oversubscribing them (unless the
    # user chose LP_NUM_THREADS).
    share = max(1, (os.cpu_count() or 1) // workers)
    os.environ.setdefault("LP_NUM_THREADS", str(share))
    cv2.setNumThreads(share)
    _WORKER = SceneWorker(setup, out)


def _render_one(index):
    return _WORKER.render_scene(index)


def set_damaged_aside(out, index):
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


def _pool_without_sigint(ctx, n_proc, setup, out):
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


def _render_pending(setup, out, pending, workers, bar):
    """Render the scenes `pending` (one process, or a pool of `workers`) -> views made."""
    made = 0
    if workers <= 1 or len(pending) <= 1:
        worker = SceneWorker(setup, out)
        try:
            with interrupts_remembered():
                for i in pending:
                    n = worker.render_scene(i)
                    made += n
                    bar.update(n)
                    raise_if_interrupted()       # a Ctrl-C that trimesh swallowed mid-scene
        finally:
            worker.close()
        return made
    ctx = mp.get_context("spawn")
    n_proc = min(workers, len(pending))
    with _pool_without_sigint(ctx, n_proc, setup, out) as pool:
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


def render_dataset(cfg, out, n_scenes, workers=1, shard=0, n_shards=1, progress=True, log=None,
                   table=categories.NOCS):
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
    setup = render_setup(cfg, out, table)       # the config resolved once (frames read here)
    indices = shard_indices(n_scenes, shard, n_shards)
    views = setup.views_per_scene
    n_new = sum(not os.path.isdir(scene_dir(out, i)) for i in indices)
    check_render_budget(setup.width_px, setup.height_px, views, out, n_new, min(workers, max(1, n_new)))
    mark_shared_folder(out, COMMAND)             # its run marker (nocs.output_folder)
    write_or_check_manifest(out, setup, n_scenes)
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
