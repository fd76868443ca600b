"""The camera each view of a training or validation folder is read with, and where it came from.

Each render folder (the nearest `manifest.json` or `intrinsics.txt` at or above a view:
nocs.dataset_io.camera_folder, so a pool of linked renders keeps each render's camera) states
its camera, or the layout rule gives one per view (REAL's for `scene_<n>` folders, else CAMERA's,
also in a pool of both). An
override (data.intrinsics) replaces every folder's; where it replaces a camera a folder states,
the caller announces it (`overridden`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from collections.abc import Sequence
from typing import Any

from nocs import dataset_io
from nocs.cameras import Intrinsics, check_principal_point, parse_intrinsics, same_camera
from nocs.errors import DataError
from nocs.type_aliases import StrPath

STATED_BY_FILE = (dataset_io.MANIFEST_NAME, dataset_io.INTRINSICS_FILE_NAME)


@dataclass
class FolderCamera:
    """One render folder's views and the Intrinsics they are read with (`used`, at the stored
    size); `source` says where `used` came from; `stated` / `stated_by`: the folder's own camera
    and its rule (a file name, or the layout rule's phrase)."""

    folder: str
    used: Intrinsics
    source: str
    stated: Intrinsics
    stated_by: str
    views: int = 0

    @property
    def overridden(self) -> bool:
        """True when an override replaced a camera that the folder's own file states."""
        return self.stated_by in STATED_BY_FILE and not same_camera(self.used, self.stated)

    def record(self) -> dict[str, Any]:
        """JSON-ready: folder, views, intrinsics used (fx, fy, cx, cy, width, height), source;
        with an override, the folder's own camera too."""
        out = {"folder": self.folder, "views": self.views, "intrinsics": self.used.as_dict(),
               "source": self.source}
        if self.source != self.stated_by:
            out["stated"] = {"intrinsics": self.stated.as_dict(), "by": self.stated_by}
        return out

    def line(self, role: str) -> str:
        """One line for the run's output: which camera the `role` (train | val) views are read with."""
        k = self.used
        return (f"fpc-train: {role} views of {self.folder} ({self.views}): intrinsics {k.text()} at "
                f"{k.width}x{k.height} ({self.source})")

    def warning(self, role: str) -> str:
        """The one `warning:` line of an override of a stated camera."""
        s, k = self.stated, self.used
        return (f"warning: {self.source} overrides the camera that "
                f"{os.path.join(self.folder, self.stated_by)} states ({s.text()} at {s.width}x{s.height}): "
                f"the {role} views there are read with {k.text()} at {k.width}x{k.height}")


def view_cameras(root: StrPath, prefixes: Sequence[str], size: tuple[int, int],
                 override: str | None = None) -> tuple[list[FolderCamera], dict[str, FolderCamera]]:
    """-> ([FolderCamera], {prefix: its FolderCamera}): one per render folder under `root` holding
    any of `prefixes`, in order of first view. size: (W, H) of the stored views (what presets and
    bare numbers describe); override: data.intrinsics ('camera' | 'real' | 'fx,fy,cx,cy[@WxH]') or None. DataError naming
    the folder when a camera's principal point lies outside the image."""
    used = None
    if override is not None:
        try:
            used = parse_intrinsics(str(override), *size)
        except ValueError as err:
            raise DataError(root, f"data.intrinsics: {err}") from None
    cameras, of_view = {}, {}
    for prefix in prefixes:
        folder = dataset_io.camera_folder(prefix, root)
        if folder not in cameras:
            stated, stated_by = dataset_io.dataset_intrinsics(folder, None, size, with_source=True)
            cameras[folder] = FolderCamera(folder, stated if used is None else used,
                                           stated_by if used is None else f"data.intrinsics={override}",
                                           stated, stated_by)
            try:
                check_principal_point(cameras[folder].used, cameras[folder].source)
            except ValueError as err:
                raise DataError(folder, str(err)) from None
        cameras[folder].views += 1
        of_view[prefix] = cameras[folder]
    return list(cameras.values()), of_view
