"""What a NOCS-layout folder holds: this project's renders, a split of the NOCS release, or other.

The one rule (fpc-train records its training data with it, fpc-infer what a run scored, and
fpc-metrics / compare read those records):
  1. a `manifest.json` in the folder (a datagen render)                      -> "renders";
  2. REAL's `scene_<n>` layout (nocs.dataset_io.looks_like_real_layout) and REAL's intrinsics
     (nocs.dataset_io.dataset_intrinsics: the layout's, or an intrinsics.txt of REAL's numbers)
                                                                               -> "REAL test" /
     "REAL train" by the folder's name (`Real/test`, `real_test`; a `scene_<n>`: its parent's),
     else "REAL";
  3. CAMERA's layout (five-digit scene folders of `<view:04d>_color.png`, in the folder or the
     folder itself) and CAMERA's intrinsics -> "CAMERA val" / "CAMERA train" by the folder's
     name (`CAMERA/val`, `val25K`, `camera_train`; a scene folder: its parent's), else "CAMERA";
  4. anything else -> "other".
The test set of a kind (TEST_SETS): CAMERA val is the field's CAMERA25, REAL test its REAL275.
A pool (a folder of links to several datasets) is described by its parts (dataset_parts).
"""

from __future__ import annotations

import os
import re

from nocs.cameras import CAMERA, REAL
from nocs.dataset_io import MANIFEST_NAME, dataset_intrinsics, looks_like_real_layout
from nocs.errors import DataError
from nocs.type_aliases import StrPath

KINDS = ("renders", "CAMERA train", "CAMERA val", "CAMERA", "REAL train", "REAL test", "REAL", "other")
KIND_TEXT = {"renders": "this project's renders", "CAMERA val": "CAMERA val (CAMERA25)",
             "REAL test": "REAL test (REAL275)"}
TEST_SETS = {"CAMERA val": "CAMERA25", "REAL test": "REAL275", "renders": "own renders"}
"""kind -> the test set a run scored on it is (any other kind: 'other')."""
SOURCES = ("CAMERA", "REAL", "own renders", "other")
"""Training-data families, in the order a combination is written ('CAMERA+REAL')."""
_CAMERA_SCENE = re.compile(r"^\d{5}$")
_REAL_SCENE = re.compile(r"^scene_\d+$")
_CAMERA_VIEW = re.compile(r"^\d{4}_color\.png$")


def _split(path: StrPath, scene: re.Pattern[str], names: dict[str, str]) -> str | None:
    """The split ({split: regex} of `names`) the folder's name says, or for a single scene
    folder (its name matches `scene`) its parent's name; None when it says none."""
    path = os.path.normpath(os.path.abspath(os.fspath(path)))
    name = os.path.basename(path)
    if scene.match(name):
        name = os.path.basename(os.path.dirname(path))
    for split, pattern in names.items():
        if re.search(pattern, name.lower()):
            return split
    return None


def _is_camera_scene(folder: str) -> bool:
    try:
        return any(_CAMERA_VIEW.match(e.name) for e in os.scandir(folder) if e.is_file())
    except OSError:
        return False


def _has_camera_scenes(folder: str) -> bool:
    try:
        scenes = sorted(e.path for e in os.scandir(folder) if e.is_dir() and _CAMERA_SCENE.match(e.name))
    except OSError:
        return False
    return any(_is_camera_scene(s) for s in scenes[:3])


def _looks_like_camera_layout(root: str) -> bool:
    """True when `root` is a CAMERA scene folder, holds some, or a folder in it does (`CAMERA/`
    with train/ and val/, a pool); a level of more than 64 other folders is not looked into."""
    if _CAMERA_SCENE.match(os.path.basename(os.path.normpath(root))) and _is_camera_scene(root):
        return True
    if _has_camera_scenes(root):
        return True
    try:
        others = [e.path for e in os.scandir(root) if e.is_dir() and not _CAMERA_SCENE.match(e.name)
                  and not e.name.startswith(".")]
    except OSError:
        return False
    return len(others) <= 64 and any(_has_camera_scenes(o) for o in others)


def dataset_kind(root: StrPath) -> str:
    """The kind (one of KINDS) of the NOCS-layout folder `root`, by the rule above."""
    root = os.fspath(root)
    if os.path.isfile(os.path.join(root, MANIFEST_NAME)):
        return "renders"
    try:
        intrinsics = dataset_intrinsics(root, None, (640, 480))
    except DataError:
        return "other"
    real, camera = looks_like_real_layout(root), _looks_like_camera_layout(root)
    if real and camera:             # a pool of both: described by its parts
        return "other"
    if real and intrinsics == REAL:
        split = _split(root, _REAL_SCENE, {"test": r"(^|[_-])test($|[_-])", "train": r"(^|[_-])train($|[_-])"})
        return f"REAL {split}" if split else "REAL"
    if camera and intrinsics == CAMERA:
        split = _split(root, _CAMERA_SCENE, {"val": r"(^|[_-])val", "train": r"(^|[_-])train($|[_-])"})
        return f"CAMERA {split}" if split else "CAMERA"
    return "other"


def kind_test_set(kind: str) -> str:
    """A dataset kind -> the test set of the runs scored on it: CAMERA25, REAL275, own renders or other."""
    return TEST_SETS.get(kind, "other")


def source(kind: str) -> str:
    """A dataset kind -> its training-data family (one of SOURCES)."""
    if kind == "renders":
        return "own renders"
    family = kind.split()[0]
    return family if family in ("CAMERA", "REAL") else "other"


def sources_text(kinds: list[str]) -> str:
    """Kinds -> their families joined in SOURCES order, e.g. 'CAMERA+REAL'."""
    families = {source(k) for k in kinds}
    return "+".join(s for s in SOURCES if s in families)


def dataset_parts(root: StrPath) -> list[dict[str, str]]:
    """[{"path": absolute path, "kind": kind}] of the data under `root`: `root` itself when its
    kind is known; else each folder in it (links followed) of a known kind (a pool, e.g. links
    to CAMERA/train and Real/train); else `root` as "other"."""
    root = os.path.abspath(os.fspath(root))
    kind = dataset_kind(root)
    if kind != "other":
        return [{"path": root, "kind": kind}]
    try:
        folders = sorted(e.path for e in os.scandir(root) if e.is_dir() and not e.name.startswith("."))
    except OSError:
        folders = []
    parts = [{"path": f, "kind": k} for f in folders if (k := dataset_kind(f)) != "other"]
    return parts or [{"path": root, "kind": "other"}]


def dataset_record(root: StrPath, n_views: int) -> dict[str, object]:
    """What a run over the dataset `root` of `n_views` views records of it: {"path" (absolute),
    "kind", "test_set", "views"}."""
    kind = dataset_kind(root)
    return {"path": os.path.abspath(os.fspath(root)), "kind": kind, "test_set": kind_test_set(kind),
            "views": int(n_views)}
