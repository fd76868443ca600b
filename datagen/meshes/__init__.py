"""Category meshes in the NOCS frame from two sources behind one interface (MeshSource).

ProceduralMeshSource: the embedded default, a new procedural model per call.
FolderMeshSource: a user's mesh folder (NOCS obj_models layout or category folders).
sample_metric_scale_m: a plausible metric box diagonal per category.
"""

from datagen.meshes.category_mesh import CategoryMesh, MeshSource, normalise_parts
from datagen.meshes.folder import FolderMeshSource, load_normalised_mesh
from datagen.meshes.procedural import GENERATORS, ProceduralMeshSource, procedural_mesh
from datagen.meshes.scale import METRIC_DIAGONAL_RANGE_M, sample_metric_scale_m

__all__ = [
    "CategoryMesh", "MeshSource", "normalise_parts", "FolderMeshSource", "load_normalised_mesh",
    "GENERATORS", "ProceduralMeshSource", "procedural_mesh", "METRIC_DIAGONAL_RANGE_M",
    "sample_metric_scale_m",
]
