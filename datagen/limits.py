"""What a datagen command may ask for: counts the NOCS layout can name, a frame GL can draw, and
the memory and disk a run needs against what the machine has (checked before any work, one line
each, stating the limit or the estimate).

The estimates are lower bounds of what this renderer was measured to use (baked shading,
640x480 to 2560x1920: about 130 bytes of process memory per pixel over a 270 MB base, and 1.1-1.9
bytes of files per pixel per view), so a refused run would not fit, and one that fits is not
refused. Models (obj_models/) are not counted: user meshes are shared between scenes.
"""

from __future__ import annotations

import os
import shutil

from nocs.errors import ConfigError, DataError
from nocs.limits import available_memory_bytes
from nocs.type_aliases import StrPath

MAX_SCENES = 100_000         # scene folders are <scene:05d>
MAX_VIEWS_PER_SCENE = 10_000  # view files are <view:04d>_*
MAX_INSTANCES = 254          # instance ids of one scene in the uint8 mask (255 = background)
MAX_TRIES = 100_000          # sampling tries and RANSAC iterations: beyond, a hang, not a result
MAX_PREVIEW_VIEWS = 100      # preview rows of about 250 px: a sheet under matplotlib's 65536 px
MAX_SIDE_PX = 16_384         # the largest GL framebuffer of Mesa's llvmpipe (and of most GPUs)
MEMORY_BASE_BYTES = 250e6    # a render process before its frame buffers (Python, GL, meshes)
MEMORY_BYTES_PER_PIXEL = 100  # passes, labels, encoders and GL buffers of one frame
FILE_BYTES_PER_PIXEL = 0.5   # the six files of one view, compressed
FILE_BYTES_PER_VIEW = 2_500  # label, meta and PNG headers


def _gb(n_bytes: float) -> str:
    return f"{n_bytes / 1e9:,.1f} GB" if n_bytes >= 1e8 else f"{n_bytes / 1e6:,.2f} MB"


def check_scene_count(n_scenes: int) -> None:
    """ValueError unless 1 <= n_scenes <= MAX_SCENES."""
    if not 1 <= int(n_scenes) <= MAX_SCENES:
        raise ValueError(f"{n_scenes} scenes: expected 1..{MAX_SCENES} (scene folders are named "
                         "<scene:05d>, as CAMERA's)")


def check_side_px(width: int, height: int) -> None:
    """ValueError unless both sides are at most MAX_SIDE_PX."""
    if max(int(width), int(height)) > MAX_SIDE_PX:
        raise ValueError(f"size {width}x{height}: width and height must be at most {MAX_SIDE_PX} px "
                         "(the largest frame GL renders on Mesa's llvmpipe and most GPUs)")


def render_memory_bytes(width: int, height: int) -> float:
    """Lower estimate of one render process's memory at width x height."""
    return MEMORY_BASE_BYTES + MEMORY_BYTES_PER_PIXEL * int(width) * int(height)


def view_file_bytes(width: int, height: int) -> float:
    """Lower estimate of the bytes of one view's files at width x height."""
    return FILE_BYTES_PER_VIEW + FILE_BYTES_PER_PIXEL * int(width) * int(height)


def free_disk_bytes(path: StrPath) -> int:
    """Free bytes (for an unprivileged user) on the file system that holds or will hold `path`."""
    existing = os.path.abspath(os.fspath(path))
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    return shutil.disk_usage(existing).free


def check_render_budget(width: int, height: int, views_per_scene: int, out: StrPath, n_pending_scenes: int,
                        workers: int) -> None:
    """ConfigError when `workers` render processes at width x height px cannot fit in the available
    memory, DataError when the pending scenes' files cannot fit on out's disk (estimates stated)."""
    need = render_memory_bytes(width, height) * max(1, int(workers))
    have = available_memory_bytes()
    if have is not None and need > have:
        raise ConfigError(f"image size {width}x{height} with {workers} worker(s): a render needs at "
                          f"least {_gb(need)} of memory ({MEMORY_BYTES_PER_PIXEL} bytes per pixel per "
                          f"worker), this machine has {_gb(have)} available: use a smaller --size or "
                          "fewer --workers")
    views = int(n_pending_scenes) * int(views_per_scene)
    need = views * view_file_bytes(width, height)
    try:
        have = free_disk_bytes(out)
    except OSError:
        return                      # the output's own checks name the path and the reason
    if need > have:
        raise DataError(out, f"{n_pending_scenes} scenes x {views_per_scene} views at {width}x{height} "
                             f"need at least {_gb(need)} ({_gb(view_file_bytes(width, height))} per view), "
                             f"and the disk has {_gb(have)} free: render fewer scenes or views, or "
                             "free some space")
