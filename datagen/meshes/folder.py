"""Mesh folders a user already has: indexed at construction, loaded on first use, kept in an LRU cache.

Layouts (the category of a file is found from its path, nearest folder first):
- NOCS / ShapeNet: `<root>/.../<synset>/<model_id>/model.obj` (synset as in nocs.categories);
  model_name '<synset>/<model_id>'. These files hold the model with z negated relative to the NOCS
  frame, as CAMERA's release does (NOCS's and SPD's loaders negate z on reading, and so does
  this one; datagen's own obj_models/ trees are written that way, datagen.obj_models).
- Category folders: `<root>/.../<category_name>/<anything>.<ext>`; model_name '<category>/<path>'.
- NOCS REAL models: `<root>/.../<category_name>_<anything>.<ext>`; model_name '<file stem>'.
Formats: .obj .ply .glb .gltf .stl .off (trimesh.load, forced to one mesh). Meshes are taken to be
in the NOCS orientation already (+y up, headings as in nocs.categories; after the z flip above for
the synset layout) and are only centred and scaled (tight box diagonal 1); each becomes one part
named "model".
"""

import os
import warnings
from collections import OrderedDict

import numpy as np
import trimesh

from datagen.meshes.category_mesh import CategoryMesh, box_problem, normalise_parts
from nocs.categories import CATEGORIES, by_id
from nocs.dataset_io import walk_folders
from nocs.errors import DataError

MESH_EXTENSIONS = (".obj", ".ply", ".glb", ".gltf", ".stl", ".off")
_BY_FOLDER = {c.name: c for c in CATEGORIES} | {c.synset: c for c in CATEGORIES}


def _category_of(rel_path):
    """(category, model_name) of a path relative to the root, or None when no category applies."""
    folders = rel_path.split(os.sep)[:-1]
    stem, _ = os.path.splitext(os.path.basename(rel_path))
    for depth in range(len(folders) - 1, -1, -1):
        category = _BY_FOLDER.get(folders[depth])
        if category is not None:
            rest = folders[depth + 1:] + ([] if stem == "model" and depth < len(folders) - 1 else [stem])
            return category, "/".join([folders[depth]] + rest)
    for category in CATEGORIES:
        if stem.startswith(category.name + "_"):
            return category, stem
    return None


def index_mesh_folder(root):
    """{class_id: [(path, model_name), ...]} of the mesh files under root, sorted by path.

    Files whose category cannot be told from the path are left out. model_names are unique and
    contain no whitespace (a clash falls back to the path relative to root).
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
            found = _category_of(rel)
            if found is not None:
                entries.append((found[0].id, path, found[1], os.path.splitext(rel)[0]))
    names = [e[2] for e in entries]
    index = {}
    for class_id, path, model_name, rel in entries:
        if names.count(model_name) > 1:
            model_name = rel.replace(os.sep, "/")
        index.setdefault(class_id, []).append((path, "_".join(model_name.split())))
    return index


def in_release_frame(model_name, class_id):
    """True for a model of the NOCS / ShapeNet synset layout (its file stores z negated)."""
    return model_name.split("/", 1)[0] == by_id(class_id).synset


def load_normalised_mesh(path, flip_z=False):
    """(Trimesh in the NOCS frame, extents (3,)) of one mesh file; DataError(path, problem) if unusable.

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
    if flip_z:
        mesh = trimesh.Trimesh(np.asarray(mesh.vertices) * [1.0, 1.0, -1.0], faces[:, ::-1], process=False)
    used = np.asarray(mesh.vertices)[np.unique(faces)]
    mesh.remove_unreferenced_vertices()
    problem = box_problem(used.max(0) - used.min(0))
    if problem is not None:
        raise DataError(path, problem)
    parts, extents = normalise_parts([("model", mesh)])
    return parts[0][1], extents


class FolderMeshSource:
    """MeshSource over a user's mesh folder (see the module docstring for the layouts).

    root: the folder. on_error: "skip" warns once per broken file and draws another model,
    "raise" raises nocs.errors.DataError(path, problem). cache_size: models kept loaded (LRU).
    Sampling is a function of the rng alone: a uniform draw over all indexed files of the class,
    redrawn while the file is broken, so results do not depend on what was loaded before.
    """

    def __init__(self, root, on_error="skip", cache_size=64):
        if on_error not in ("skip", "raise"):
            raise ValueError(f"on_error must be 'skip' or 'raise', got {on_error!r}")
        self.root = os.fspath(root)
        if not os.path.isdir(self.root):
            raise DataError(self.root, "mesh folder not found")
        self.on_error = on_error
        self.cache_size = int(cache_size)
        self._index = index_mesh_folder(self.root)
        if not self._index:
            raise DataError(self.root, "no mesh files (" + " ".join(MESH_EXTENSIONS)
                            + ") under a category or synset folder")
        self._cache = OrderedDict()
        self._broken = {}  # path -> problem

    def class_ids(self):
        """Class ids with at least one indexed file, ascending."""
        return sorted(self._index)

    def model_names(self, class_id):
        """model_names of the indexed files of class_id, in index order."""
        return [name for _, name in self._index.get(class_id, [])]

    def __len__(self):
        return sum(len(v) for v in self._index.values())

    def _load(self, class_id, entry):
        """CategoryMesh of an index entry (cached), or None if the file is broken and skipped."""
        path, model_name = entry
        if path in self._broken:
            return None
        if path in self._cache:
            self._cache.move_to_end(path)
            return self._cache[path]
        try:
            mesh, extents = load_normalised_mesh(path, in_release_frame(model_name, class_id))
        except DataError as err:
            if self.on_error == "raise":
                raise
            self._broken[path] = err.problem
            warnings.warn(f"skipping mesh {err}", stacklevel=3)
            return None
        item = CategoryMesh(class_id=class_id, model_name=model_name, parts=(("model", mesh),),
                            extents=extents)
        self._cache[path] = item
        if len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)
        return item

    def sample(self, class_id, rng):
        """A model of class_id drawn uniformly with rng among its usable files.

        DataError(root, ...) when the folder has no usable model of the class.
        """
        entries = self._index.get(int(class_id), [])
        if not entries:
            raise DataError(self.root, f"no mesh of class {class_id} in the folder")
        while True:
            if all(path in self._broken for path, _ in entries):
                raise DataError(self.root, f"no usable mesh of class {class_id} "
                                f"(all {len(entries)} files broken)")
            item = self._load(int(class_id), entries[int(rng.integers(len(entries)))])
            if item is not None:
                return item

    def check_all(self):
        """Load every indexed file once: {path: problem} of the broken ones (raises in "raise" mode)."""
        for class_id, entries in self._index.items():
            for entry in entries:
                self._load(class_id, entry)
        return dict(self._broken)
