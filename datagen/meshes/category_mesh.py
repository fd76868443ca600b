"""The mesh record every source returns, the source protocol, and normalisation into the NOCS frame."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
import trimesh

from nocs.categories import CategoryTable
from nocs.type_aliases import Array, ArrayLike



@dataclass(frozen=True, eq=False)
class CategoryMesh:
    """One object model in the NOCS frame (tight box centred at the origin, diagonal 1, +y up).

    class_id: an id of the category table (nocs.categories). model_name: unique per model, no whitespace.
    model_id: its `_meta.txt` / obj_models id when the source chose one (a mesh folder keeps them
    unique), else None: derived from model_name (model_id_of).
    parts: tuple of (part_name, trimesh.Trimesh) in the NOCS frame; the mug's handle is "handle".
    extents: (3,) tight box extents of all parts together, NOCS units, norm 1.
    diagonal_m: the model's true box diagonal in metres when its file's unit is known, else None
    (the scene then samples a plausible size, datagen.meshes.scale).
    The base of an upright model is the plane y = -extents[1] / 2. Treat the meshes as read-only
    (sources may cache and share them); copy before modifying.
    """

    class_id: int
    model_name: str
    parts: tuple
    extents: np.ndarray
    diagonal_m: float | None = None
    model_id: str | None = None

    @cached_property
    def mesh(self) -> trimesh.Trimesh:
        """All parts concatenated into one Trimesh."""
        return trimesh.util.concatenate([m for _, m in self.parts])

    @property
    def part_names(self) -> tuple[str, ...]:
        """Names of the parts, in order."""
        return tuple(name for name, _ in self.parts)

    def part(self, name: str) -> trimesh.Trimesh:
        """The Trimesh of the part called `name`; KeyError if there is none."""
        for part_name, mesh in self.parts:
            if part_name == name:
                return mesh
        raise KeyError(f"{self.model_name} has no part {name!r} (parts: {', '.join(self.part_names)})")


def derived_model_id(model_name: str, synset: str) -> str:
    """A model_name's id in `_meta.txt` and obj_models/<synset>/: without the leading
    '<synset>/' folder, '/' and spaces as '_' ('box/s1/m' -> 's1/m' -> 's1_m')."""
    return model_name.removeprefix(synset + "/").replace("/", "_").replace(" ", "_")


def model_id_of(mesh: CategoryMesh, synset: str) -> str:
    """The id of a CategoryMesh of category `synset`: its own model_id, else derived_model_id."""
    return mesh.model_id if mesh.model_id is not None else derived_model_id(mesh.model_name, synset)


class MeshSource(Protocol):
    """Anything that hands out category meshes: procedural generators or a user's mesh folder.
    `table`: the category table (nocs.categories.CategoryTable) its class ids belong to."""

    table: CategoryTable

    def sample(self, class_id: int, rng: np.random.Generator) -> CategoryMesh:
        """A model of class `class_id`, chosen (or made) with `rng`."""

    def class_ids(self) -> list:
        """Class ids of the table this source can sample, ascending."""


def tight_bounds(meshes: Iterable[trimesh.Trimesh]) -> Array:
    """(2, 3) min and max corner of the vertices of all meshes together."""
    vertices = np.concatenate([np.asarray(m.vertices) for m in meshes])
    return np.stack([vertices.min(0), vertices.max(0)])


# Box diagonals a model file may have, in its own units (metres, millimetres, unit boxes...):
# outside this range a file is a broken export, and its coordinates lose precision in scaling.
DIAGONAL_RANGE = (1e-9, 1e9)


def box_problem(extents: ArrayLike) -> str | None:
    """None if a tight box of these (3,) extents (any units) can be normalised, else a phrase.

    The diagonal is computed without squaring the extents, so a box at 1e-200 or 1e200 gets its
    true size in the message rather than 0 or infinity.
    """
    extents = np.asarray(extents, dtype=np.float64)
    if not np.all(np.isfinite(extents)):
        return f"non-finite bounding box extents {extents.tolist()}"
    largest = float(extents.max())
    if largest <= 0:
        return "zero extent along every axis (all vertices at one point)"
    diagonal = largest * float(np.linalg.norm(extents / largest))
    if not DIAGONAL_RANGE[0] <= diagonal <= DIAGONAL_RANGE[1]:
        side = "small" if diagonal < DIAGONAL_RANGE[0] else "large"
        return (f"bounding box diagonal {diagonal:.3g} is too {side} to normalise (usable: "
                f"{DIAGONAL_RANGE[0]:g} to {DIAGONAL_RANGE[1]:g} in the file's units)")
    flat = [axis for axis, e in zip("xyz", extents) if e <= 1e-9 * diagonal]
    if flat:
        return f"zero extent along {', '.join(flat)} (a flat mesh; box {extents.tolist()})"
    return None


def normalise_parts(parts: Sequence[tuple[str, trimesh.Trimesh]]) -> tuple[tuple[tuple[str, trimesh.Trimesh], ...], Array]:
    """Parts moved and scaled together so their tight box is centred with diagonal 1.

    parts: sequence of (name, Trimesh) in any frame with the NOCS orientation. Returns
    (tuple of (name, new Trimesh), extents (3,)); the inputs are not modified. ValueError naming
    the problem (box_problem) if the box has a zero, non-finite, tiny or huge extent.
    """
    low, high = tight_bounds([m for _, m in parts])
    extents = high - low
    problem = box_problem(extents)
    if problem is not None:
        raise ValueError(problem)
    largest = float(extents.max())
    diagonal = largest * float(np.linalg.norm(extents / largest))
    centre = low / 2 + high / 2  # halves first: (low + high) overflows near the float limit
    out = []
    for name, mesh in parts:
        moved = mesh.copy()
        moved.vertices = (np.asarray(mesh.vertices) - centre) / diagonal
        out.append((name, moved))
    return tuple(out), extents / diagonal
