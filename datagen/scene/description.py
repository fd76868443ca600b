"""A scene as plain data: what the sampler produces and the renderer consumes (no GL here).

World frame: metres, +y up, the table top is the plane y = 0 centred at the origin (with an RGB-D
background: the fitted real plane, datagen.rgbd.plane_fit.plane_frame_cam2world).
Camera poses are camera-to-world in OpenCV axes (x right, y down, z forward).
"""

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Material:
    """PBR material: base colour RGBA in [0, 1] floats, metallic and roughness in [0, 1].

    `vertex_bands` optionally paints horizontal bands: tuple of (y_low, y_high, rgb) in the
    part's NOCS-centred coordinates. `from_mesh`: the part is drawn with its mesh's own look
    (datagen.meshes.looks: texture or vertex colours, times base_color). `pattern`: () or
    (kind, seed) of a procedural texture wrapped around the part (datagen.scene.materials.PATTERNS).
    """

    base_color: tuple
    metallic: float
    roughness: float
    vertex_bands: tuple = ()
    from_mesh: bool = False
    pattern: tuple = ()


@dataclass(frozen=True)
class SceneObject:
    """One object: instance id (= mask value), class id (0 = distractor), its mesh and pose."""

    inst_id: int
    class_id: int
    synset: str
    model_id: str
    parts: tuple                 # ((part_name, trimesh.Trimesh in the normalised frame), ...)
    extents: np.ndarray          # (3,) NOCS-unit box extents
    scale_m: float               # s: metres per NOCS unit (box diagonal in metres)
    R_obj2world: np.ndarray      # (3, 3)
    t_obj2world_m: np.ndarray    # (3,)
    materials: tuple             # one Material per part
    flying: bool = False         # floats above the table, turned at random (no contact shadow)


@dataclass(frozen=True)
class Light:
    kind: str                    # 'directional' | 'point'
    color: tuple                 # RGB floats
    intensity: float
    pose_world: np.ndarray       # (4, 4) OpenGL-style light pose (directional lights shine along -z)


@dataclass(frozen=True)
class Scene:
    """Everything needed to render every view of one scene, reproducibly."""

    index: int
    seed: tuple                  # (run seed, scene index): the entropy of the scene's Generator
    objects: tuple
    table_size_m: tuple | None   # (x, z) side lengths, or None: no synthetic table (RGB-D frames)
    table_texture: np.ndarray | None  # (h, w, 3) uint8 (None without a table)
    table_material: Material | None
    lights: tuple
    ambient: float
    background: np.ndarray       # (H, W, 3) uint8 RGB
    cam2world: tuple = field(default_factory=tuple)  # one (4, 4) OpenCV camera-to-world per view
    shadow_strength: float = 0.0  # contact-shadow darkening under the objects (datagen.render.shadows)
    light_gain: float = 1.0      # scales the lights' effect on the objects (RGB-D views: the photo's level)
