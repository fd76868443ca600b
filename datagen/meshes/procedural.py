"""The embedded default mesh source: a new procedural model of the category on every call."""

import numpy as np

from datagen.meshes.bottle import bottle_parts
from datagen.meshes.bowl import bowl_parts
from datagen.meshes.camera import camera_parts
from datagen.meshes.can import can_parts
from datagen.meshes.category_mesh import CategoryMesh, normalise_parts
from datagen.meshes.laptop import laptop_parts
from datagen.meshes.mug import mug_parts
from nocs.categories import by_id, by_name

# category name -> function(rng) -> list of (part_name, Trimesh) in the NOCS orientation, any size
GENERATORS = {
    "bottle": bottle_parts,
    "bowl": bowl_parts,
    "camera": camera_parts,
    "can": can_parts,
    "laptop": laptop_parts,
    "mug": mug_parts,
}


def procedural_mesh(class_id, seed):
    """The procedural model of class_id 1..6 made from an integer seed (same seed, same model).

    Its model_name is 'procedural/<category>/<seed as 16 hex digits>'.
    """
    name = by_id(class_id).name
    seed = int(seed)
    parts, extents = normalise_parts(GENERATORS[name](np.random.default_rng(seed)))
    return CategoryMesh(class_id=by_name(name).id, model_name=f"procedural/{name}/{seed:016x}",
                        parts=parts, extents=extents)


class ProceduralMeshSource:
    """MeshSource generating a fresh model per call: one 64-bit seed drawn from the caller's rng."""

    def sample(self, class_id, rng):
        """A new model of class_id; consumes one integer draw of `rng`."""
        return procedural_mesh(class_id, rng.integers(0, 2 ** 63, dtype=np.int64))

    def class_ids(self):
        """All six object classes."""
        return sorted(by_name(name).id for name in GENERATORS)
