"""The embedded default mesh source: a new procedural model of the category on every call."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

from datagen.meshes.bottle import bottle_parts
from datagen.meshes.bowl import bowl_parts
from datagen.meshes.camera import camera_parts
from datagen.meshes.can import can_parts
from datagen.meshes.category_mesh import CategoryMesh, normalise_parts
from datagen.meshes.laptop import laptop_parts
from datagen.meshes.mug import mug_parts
from nocs.categories import NOCS, CategoryTable
from nocs.errors import ConfigError

# generator name (a category table's `generator`) -> function(rng) -> list of (part_name,
# Trimesh) in the NOCS orientation, any size
GENERATORS: dict[str, Callable[[np.random.Generator], list[tuple[str, trimesh.Trimesh]]]] = {
    "bottle": bottle_parts,
    "bowl": bowl_parts,
    "camera": camera_parts,
    "can": can_parts,
    "laptop": laptop_parts,
    "mug": mug_parts,
}


def check_generators(table: CategoryTable, origin: str) -> None:
    """ConfigError naming `origin` and the entry when a category names an unknown generator."""
    for i, c in enumerate(table.categories):
        if c.generator is not None and c.generator not in GENERATORS:
            raise ConfigError(f"{origin}: categories[{i}].generator = {c.generator!r}: expected one "
                              f"of {', '.join(GENERATORS)} (or null: meshes from --meshes only)")


def procedural_mesh(class_id: int, seed: int | np.integer, table: CategoryTable = NOCS) -> CategoryMesh:
    """The procedural model of class_id (its table entry's generator) made from an integer seed
    (same seed, same model). Its model_name is 'procedural/<category>/<seed as 16 hex digits>'.
    """
    category = table.by_id(class_id)
    seed = int(seed)
    parts, extents = normalise_parts(GENERATORS[category.generator](np.random.default_rng(seed)))
    return CategoryMesh(class_id=category.id, model_name=f"procedural/{category.name}/{seed:016x}",
                        parts=parts, extents=extents)


class ProceduralMeshSource:
    """MeshSource generating a fresh model per call: one 64-bit seed drawn from the caller's rng."""

    def __init__(self, table: CategoryTable = NOCS) -> None:
        self.table = table

    def sample(self, class_id: int, rng: np.random.Generator) -> CategoryMesh:
        """A new model of class_id; consumes one integer draw of `rng`."""
        return procedural_mesh(class_id, rng.integers(0, 2 ** 63, dtype=np.int64), self.table)

    def class_ids(self) -> list[int]:
        """The classes of the table with a generator (the NOCS six: all)."""
        return [c.id for c in self.table.categories if c.generator in GENERATORS]
