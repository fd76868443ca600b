"""Mesh folders a user already has: indexed at construction, loaded on first use, kept in an LRU cache.

Layouts (the category of a file is found from its path, nearest folder first):
- NOCS / ShapeNet: `<root>/.../<synset>/<model_id>/model.obj` (synset as in nocs.categories);
  model_name '<synset>/<model_id>'. These files hold the model with z negated relative to the NOCS
  frame, as CAMERA's release does (NOCS's and SPD's loaders negate z on reading, and so does
  this one; datagen's own obj_models/ trees are written that way, datagen.output.obj_models).
- Category folders: `<root>/.../<category_name>/<anything>.<ext>`; model_name '<category>/<path>'.
- NOCS REAL models: `<root>/.../<category_name>_<anything>.<ext>`; model_name '<file stem>'.
Formats: .obj .ply .glb .gltf .stl .off (trimesh.load, forced to one mesh, with its materials:
datagen.meshes.looks). Up axis and units (datagen.meshes.orientation): `up_axis` y | z | auto and
`units` m | cm | mm | auto, from the nearest `meshes.yaml` in the file's folder or above (keys
`up_axis`, `units`), else the source's defaults (config `meshes.up_axis`, `meshes.units`); the
synset layout is +y up and normalised (auto keeps it so). A z-up mesh is turned y-up; then the
mesh is centred and scaled (tight box diagonal 1) and becomes one part named "model", its true
size (when the unit is known) in CategoryMesh.diagonal_m. In a category with the handle rule
(nocs.categories), a GLB/glTF file whose meshes or nodes named `handle...` hold the handle gives
two parts, "model" and "handle" (the handle's pixels decide its visibility, as for procedural
mugs). `describe()` gives one line per mesh folder saying what was assumed. The categories and
their folder names (name and synset) are those of the source's category table (default: NOCS).
"""

from __future__ import annotations

import collections
import hashlib
import os
import warnings
from collections.abc import Sequence

import numpy as np
import trimesh
import yaml

from datagen.meshes.category_mesh import CategoryMesh, box_problem, derived_model_id, normalise_parts
from datagen.meshes.looks import attach_look, unused_obj_assets
from datagen.meshes.orientation import (UNITS, UP_AXES, Decision, decide_units, decide_up_axis,
                                        turn_y_up)
from nocs.categories import NOCS, Category, CategoryTable
from nocs.dataset_io import walk_folders
from nocs.errors import DataError, SkippedInput
from nocs.load_cache import LoadCache
from nocs.type_aliases import StrPath

IndexEntry = tuple[str, str, str, str | None]
"""One indexed mesh file: (path, model_name, mesh folder relative to the root, model_id or None)."""

MESH_EXTENSIONS = (".obj", ".ply", ".glb", ".gltf", ".stl", ".off")
SETTINGS_FILE = "meshes.yaml"          # per-folder up_axis / units
_SETTINGS = {"up_axis": UP_AXES, "units": UNITS}
HANDLE_FORMATS = (".glb", ".gltf")   # formats whose named meshes mark a handle part
LOOKED_AT_PER_FOLDER = 8               # meshes describe() loads per folder to report on


def _category_of(rel_path: str, table: CategoryTable = NOCS) -> tuple[Category, str, str] | None:
    """(category, model_name, mesh folder) of a path relative to the root, or None when no
    category of `table` applies; the mesh folder is the one naming the category (or the file's
    folder)."""
    folders = rel_path.split(os.sep)[:-1]
    stem, _ = os.path.splitext(os.path.basename(rel_path))
    by_folder = {c.name: c for c in table.categories} | {c.synset: c for c in table.categories}
    for depth in range(len(folders) - 1, -1, -1):
        category = by_folder.get(folders[depth])
        if category is not None:
            rest = folders[depth + 1:] + ([] if stem == "model" and depth < len(folders) - 1 else [stem])
            return category, "/".join([folders[depth]] + rest), os.sep.join(folders[:depth + 1])
    for category in table.categories:
        if stem.startswith(category.name + "_"):
            return category, stem, os.sep.join(folders)
    return None


def index_mesh_folder(root: StrPath, table: CategoryTable = NOCS,
                      left_out: list[str] | None = None) -> dict[int, list[IndexEntry]]:
    """{class_id: [(path, model_name, mesh folder, model_id or None), ...]} of the mesh files under
    root, sorted by path (mesh folder relative to root, see _category_of).

    Files whose category cannot be told from the path are left out (and their paths relative to
    root appended to the list `left_out`, when given). model_names are unique and
    contain no whitespace (a clash falls back to the path relative to root). model_ids (the
    `_meta.txt` and obj_models id, derived_model_id) are unique per class: ids that two files
    would share ('box/s1/m.obj' and 'box/s1_m.obj' -> 's1_m') each get '-' and 8 hex digits of
    their path's sha256, so every other id stays as derived (model_id None: derived on sampling).
    """
    root = os.fspath(root)
    entries = []
    for folder, dirs, files in walk_folders(root):  # no folder twice (symlink loops)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in sorted(files):
            if name.startswith(".") or not name.lower().endswith(MESH_EXTENSIONS):
                continue
            path = os.path.join(folder, name)
            rel = os.path.relpath(path, root)
            found = _category_of(rel, table)
            if found is not None:
                entries.append((found[0].id, path, found[1], os.path.splitext(rel)[0], found[2]))
            elif left_out is not None:
                left_out.append(rel)
    names = collections.Counter(e[2] for e in entries)
    index: dict[int, list[tuple[str, str, str]]] = {}
    for class_id, path, model_name, rel, group in entries:
        if names[model_name] > 1:
            model_name = rel.replace(os.sep, "/")
        index.setdefault(class_id, []).append((path, "_".join(model_name.split()), group))
    return {class_id: _with_unique_ids(root, files, table.by_id(class_id).synset)
            for class_id, files in index.items()}


def _with_unique_ids(root: str, files: Sequence[tuple[str, str, str]], synset: str) -> list[IndexEntry]:
    """[(path, model_name, group, model_id)] of one class's [(path, model_name, group)]: model_id
    None (the derived id) but for ids two files share, made unique by their relative path's
    digest; DataError naming both files if two still share one."""
    derived = [derived_model_id(name, synset) for _, name, _ in files]
    shared = collections.Counter(derived)
    out: list[IndexEntry] = []
    owner: dict[str, str] = {}
    for (path, name, group), model_id in zip(files, derived):
        chosen = None
        if shared[model_id] > 1:
            rel = os.path.relpath(path, root).replace(os.sep, "/")
            model_id = chosen = model_id + "-" + hashlib.sha256(rel.encode()).hexdigest()[:8]
        if model_id in owner:
            raise DataError(path, f"model id {model_id!r} is also {owner[model_id]}'s: rename one")
        owner[model_id] = path
        out.append((path, name, group, chosen))
    return out


def read_folder_settings(path: str) -> dict[str, str]:
    """{key: value} of one meshes.yaml (keys up_axis, units); DataError(path, problem) if bad."""
    try:
        with open(path) as f:
            settings = yaml.safe_load(f) or {}
    except (OSError, yaml.YAMLError) as err:
        raise DataError(path, f"unreadable ({type(err).__name__})") from None
    if not isinstance(settings, dict):
        raise DataError(path, "expected a mapping such as 'up_axis: z'")
    for key, value in settings.items():
        if key not in _SETTINGS:
            raise DataError(path, f"unknown key {key!r} (known: {', '.join(_SETTINGS)})")
        if value not in _SETTINGS[key]:
            raise DataError(path, f"{key} {value!r}: expected one of {', '.join(_SETTINGS[key])}")
    return settings


def in_release_frame(model_name: str, class_id: int, table: CategoryTable = NOCS) -> bool:
    """True for a model of the NOCS / ShapeNet synset layout (its file stores z negated)."""
    category = table.by_id(class_id)
    return category.synset != category.name and model_name.split("/", 1)[0] == category.synset


def handle_split(path: str, mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, trimesh.Trimesh] | None:
    """(body, handle) Trimeshes of a GLB/glTF file whose meshes or nodes named 'handle...' hold a
    handle, in the frame of `mesh` (read_checked_mesh's, which holds both), or None when the
    file has no such part. The split is by face count: the file's scene, dumped in its order,
    gives the faces of `mesh` in the same order."""
    if not path.lower().endswith(HANDLE_FORMATS):
        return None
    try:
        scene = trimesh.load(path, force="scene", process=False)
    except Exception:  # read_checked_mesh read it: a failure here only means no parts
        return None
    flags = []
    for node in scene.graph.nodes_geometry:
        geometry = scene.graph[node][1]
        n = len(scene.geometry[geometry].faces)
        flags.append(np.full(n, node.lower().startswith("handle") or geometry.lower().startswith("handle")))
    flags = np.concatenate(flags) if flags else np.zeros(0, bool)
    if len(flags) != len(mesh.faces) or not flags.any() or flags.all():
        return None
    body, handle = (mesh.submesh([np.nonzero(sel)[0]], append=True) for sel in (~flags, flags))
    return body, handle


def read_checked_mesh(path: str, flip_z: bool = False) -> trimesh.Trimesh:
    """The Trimesh of one mesh file (file units, its visuals kept), checked; DataError(path,
    problem) if unusable.

    flip_z: the file stores the model with z negated (CAMERA's ShapeNet files): negate it back
    (and reverse the face winding, so normals stay outward).

    Unusable: unreadable or unparsable, no faces, face indices out of range, non-finite vertices,
    a zero extent, a box diagonal outside DIAGONAL_RANGE (1e-9 to 1e9 file units).
    """
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as err:  # trimesh raises many types on malformed files
        raise DataError(path, f"unreadable mesh ({type(err).__name__}: {err})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DataError(path, "no triangles in the mesh")
    faces = np.asarray(mesh.faces)
    if faces.min() < 0 or faces.max() >= len(mesh.vertices):
        raise DataError(path, "face indices out of range")
    if not np.all(np.isfinite(mesh.vertices)):
        raise DataError(path, "non-finite (NaN or inf) vertex coordinates")
    if flip_z:  # vertices and faces in place: uv and vertex colours stay with their vertices
        mesh.vertices = np.asarray(mesh.vertices) * [1.0, 1.0, -1.0]
        mesh.faces = faces[:, ::-1]
    used = np.asarray(mesh.vertices)[np.unique(faces)]
    mesh.remove_unreferenced_vertices()
    problem = box_problem(used.max(0) - used.min(0))
    if problem is not None:
        raise DataError(path, problem)
    return mesh


def load_normalised_mesh(path: str, flip_z: bool = False, up_axis: str = "y") -> tuple[trimesh.Trimesh, np.ndarray]:
    """(Trimesh in the NOCS frame, extents (3,)) of one mesh file (read_checked_mesh), turned
    y-up when up_axis is 'z', centred, diagonal 1."""
    mesh = turn_y_up(read_checked_mesh(path, flip_z), up_axis)
    parts, extents = normalise_parts([("model", mesh)])
    return parts[0][1], extents


class FolderMeshSource:
    """MeshSource over a user's mesh folder (see the module docstring for the layouts).

    root: the folder. on_error: "skip" warns once per broken file and draws another model,
    "raise" raises nocs.errors.DataError(path, problem). cache_size: models kept loaded (LRU).
    Sampling is a function of the rng alone: a uniform draw over all indexed files of the class,
    redrawn while the file is broken, so results do not depend on what was loaded before.
    """

    def __init__(self, root: StrPath, on_error: str = "skip", cache_size: int = 64, up_axis: str = "auto",
                 units: str = "auto", table: CategoryTable = NOCS) -> None:
        if on_error not in ("skip", "raise"):
            raise ValueError(f"on_error must be 'skip' or 'raise', got {on_error!r}")
        if up_axis not in UP_AXES or units not in UNITS:
            raise ValueError(f"up_axis {up_axis!r} / units {units!r}: expected one of "
                             f"{', '.join(UP_AXES)} / {', '.join(UNITS)}")
        self.defaults = {"up_axis": up_axis, "units": units}
        self.table = table
        self.root = os.fspath(root)
        if not os.path.isdir(self.root):
            raise DataError(self.root, "mesh folder not found")
        self.on_error = on_error
        self.cache_size = int(cache_size)
        self.left_out: list[str] = []     # mesh files (relative to root) of no category of the table
        self._index = index_mesh_folder(self.root, table, self.left_out)
        if not self._index:
            raise DataError(self.root, "no mesh files (" + " ".join(MESH_EXTENSIONS)
                            + ") under a category or synset folder")
        self._cache = LoadCache(cache_size)   # path -> CategoryMesh; .skipped: path -> problem
        self._decisions: dict[str, tuple[Decision, Decision, float | None]] = {}  # path -> (up Decision, units Decision, diagonal_m)
        self._folder_settings: dict[str, dict[str, str]] = {}  # folder -> {key: value} of its meshes.yaml, or {}
        for entries in self._index.values():  # every meshes.yaml checked before any rendering
            for entry in entries:
                self.settings_of(entry[0])

    def settings_of(self, path: str) -> dict[str, str]:
        """{'up_axis', 'units'} of a mesh file: the nearest meshes.yaml per key, else the defaults."""
        out: dict[str, str] = {}
        folder = os.path.dirname(os.path.abspath(path))
        top = os.path.abspath(self.root)
        while True:
            if folder not in self._folder_settings:
                found = os.path.join(folder, SETTINGS_FILE)
                self._folder_settings[folder] = read_folder_settings(found) if os.path.isfile(found) else {}
            out = self._folder_settings[folder] | out
            if folder == top or os.path.dirname(folder) == folder:
                return self.defaults | out
            folder = os.path.dirname(folder)

    def class_ids(self) -> list[int]:
        """Class ids with at least one indexed file, ascending."""
        return sorted(self._index)

    def model_names(self, class_id: int) -> list[str]:
        """model_names of the indexed files of class_id, in index order."""
        return [entry[1] for entry in self._index.get(class_id, [])]

    def __len__(self) -> int:
        return sum(len(v) for v in self._index.values())

    def coverage_warnings(self, classes: Sequence[int]) -> list[str]:
        """Lines saying what of the folder and of `classes` (the class ids a render asks for) goes
        unused: one per top folder holding mesh files of no category of the table (left out), one
        per class with no mesh (never rendered). DataError when no class of `classes` has one."""
        names = ", ".join(self.table.names)
        lines = []
        by_top = collections.Counter(rel.split(os.sep, 1)[0] if os.sep in rel else "." for rel in self.left_out)
        for top, n in sorted(by_top.items()):
            lines.append(f"{os.path.join(self.root, top)}{os.sep}: {n} mesh file{'s' * (n > 1)} of no "
                         f"category (no folder named by one of the table's, nor a file name '<category>_...': "
                         f"{names}): left out")
        missing = [c for c in classes if c not in self._index]
        if len(missing) == len(classes):
            raise DataError(self.root, "no meshes of any category asked for ("
                            + ", ".join(self.table.by_id(c).name for c in classes)
                            + "): put them in folders named by the category")
        lines += [f"{self.root}: no meshes of category {self.table.by_id(c).name}: it is not rendered"
                  for c in missing]
        return lines

    def _load(self, class_id: int, entry: IndexEntry) -> CategoryMesh | None:
        """CategoryMesh of an index entry (cached), or None if the file is broken and skipped."""
        path, model_name, _, model_id = entry
        if path in self._cache.skipped:
            return None
        if path in self._cache:
            return self._cache.get(path)
        release = in_release_frame(model_name, class_id, self.table)
        settings = self.settings_of(path)  # a bad meshes.yaml is an error, not a broken mesh
        try:
            mesh = read_checked_mesh(path, release)
        except DataError as err:
            if self.on_error == "raise":
                raise
            self._cache.skip(path, err.problem, f"skipping mesh {err}", stacklevel=4)
            return None
        if release and settings["up_axis"] == "auto":
            up = Decision("y", "NOCS obj_models layout")
        else:
            up = decide_up_axis(mesh, settings["up_axis"])
        v = np.asarray(turn_y_up(mesh, up.value).vertices)
        diagonal = float(np.linalg.norm(v.max(0) - v.min(0)))
        unit = decide_units(diagonal, class_id, settings["units"], normalised_layout=release,
                            table=self.table)
        category = self.table.by_id(class_id)
        split = handle_split(path, mesh) if category.handle else None
        if category.handle and split is None:
            warnings.warn(f"{path}: category {category.name} has the handle rule but this mesh has no "
                          "handle part (a GLB/glTF mesh or node named 'handle...'): no handle "
                          "information, so every view labels it handle visible (symmetry none, as "
                          "CAMERA's labels do)", SkippedInput)
        pieces = [("model", mesh)] if split is None else [("model", split[0]), ("handle", split[1])]
        parts, extents = normalise_parts(pieces)    # `mesh` was turned y-up in place above
        for name, why in unused_obj_assets(path):
            warnings.warn(f"{path}: its material file or texture {name} is {why}: rendered "
                          "without it", SkippedInput)     # here: once per process whoever loads it
        for _, part in parts:
            attach_look(part, path)
        diagonal_m = None if unit.value is None else diagonal * unit.value
        self._decisions[path] = (up, unit, diagonal_m)
        item = CategoryMesh(class_id=class_id, model_name=model_name, parts=parts, extents=extents,
                            diagonal_m=diagonal_m, model_id=model_id)
        return self._cache.put(path, item)

    def sample(self, class_id: int, rng: np.random.Generator) -> CategoryMesh:
        """A model of class_id drawn uniformly with rng among its usable files.

        DataError(root, ...) when the folder has no usable model of the class.
        """
        entries = self._index.get(int(class_id), [])
        if not entries:
            raise DataError(self.root, f"no mesh of class {class_id} in the folder")
        while True:
            if all(entry[0] in self._cache.skipped for entry in entries):
                raise DataError(self.root, f"no usable mesh of class {class_id} "
                                f"(all {len(entries)} files broken)")
            item = self._load(int(class_id), entries[int(rng.integers(len(entries)))])
            if item is not None:
                return item

    def check_all(self) -> dict[str, str]:
        """Load every indexed file once: {path: problem} of the broken ones (raises in "raise" mode)."""
        for class_id, entries in self._index.items():
            for entry in entries:
                self._load(class_id, entry)
        return dict(self._cache.skipped)

    def describe(self) -> list[str]:
        """One line per mesh folder: its file count and what was assumed (up axis, units), from
        up to LOOKED_AT_PER_FOLDER of its meshes (loaded here; the others decide alike on load)."""
        groups: collections.defaultdict[str, list[tuple[int, IndexEntry]]] = collections.defaultdict(list)
        for class_id, entries in sorted(self._index.items()):
            for entry in entries:
                groups[entry[2]].append((class_id, entry))
        lines = []
        for group, members in sorted(groups.items()):
            looked = members[:LOOKED_AT_PER_FOLDER]
            for class_id, entry in looked:
                self._load(class_id, entry)
            decided = [self._decisions[e[0]] for _, e in looked if e[0] in self._decisions]
            counts = [collections.Counter(_said(d[0]) for d in decided),
                      collections.Counter(_said(d[1]) for d in decided)]
            said = ["; ".join(f"{text}" + (f" x{n}" if len(c) > 1 else "") for text, n in c.items())
                    or "none readable" for c in counts]
            sizes = [d[2] for d in decided if d[2] is not None]
            if sizes:
                said[1] += f", diagonals {min(sizes):.3g}-{max(sizes):.3g} m"
            name = (group or ".") + "/"
            lines.append(f"meshes {name}: {len(members)} files ({len(looked)} looked at): "
                         f"up {said[0]}; units {said[1]}")
        return lines


def _said(decision: Decision) -> str:
    """'z (auto: round about z)' for an up axis, the reason itself for units; GUESSED if one."""
    text = f"{decision.value} ({decision.why})" if isinstance(decision.value, str) else decision.why
    return text + (" GUESSED" if decision.guessed else "")
