"""Scene sampling: objects resting on the table without overlap, materials, lights, camera views.

Every function takes an explicit numpy Generator; a scene's Generator is seeded from
(run seed, scene index) so any scene can be made alone, in any process, byte for byte.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from datagen.meshes.category_mesh import model_id_of
from datagen.scene.clutter import sample_clutter_shape
from datagen.scene.distractors import DISTRACTOR_SYNSET, sample_distractor
from datagen.scene.materials import (object_materials, sample_table_material, table_texture,
                                     varied_table_texture)
from datagen.scene.description import Light, Scene, SceneObject
from nocs.pose import project, rotation_x, rotation_y
from datagen.meshes.category_mesh import MeshSource
from datagen.scene.backgrounds import BackgroundSource
from nocs.type_aliases import Array

if TYPE_CHECKING:
    import trimesh

Candidate = tuple[int, str, str, tuple, Array, float]
"""(class_id, synset, model_id, parts, extents (3,), scale_m): an object a scene may hold."""
ScaleSampler = Callable[[int, np.random.Generator], float]
"""(class_id, rng) -> box diagonal in metres."""


def scene_rng(run_seed: int, scene_index: int) -> np.random.Generator:
    """The Generator of one scene, derived from the run seed and the scene index."""
    return np.random.default_rng(np.random.SeedSequence([int(run_seed), int(scene_index)]))


def footprint_radius_m(extents: Array, scale_m: float) -> float:
    """Radius (m) of the circle around the object's x-z box footprint, whatever its yaw."""
    return 0.5 * scale_m * float(np.hypot(extents[0], extents[2]))


def place_on_table(radii_m: Sequence[float], rng: np.random.Generator, gap_m: float,
                   tries: int) -> list[Array | None]:
    """Centres (x, z) on the table for discs of the given radii, none overlapping (gap_m apart).

    Positions are drawn in a disc that grows with every failed try, so scenes stay compact.
    Returns a list with an (2,) array per disc, or None where a disc could not be placed.
    """
    placed: list[tuple[Array, float]] = []
    centres: list[Array | None] = []
    for r in radii_m:
        spot = None
        for k in range(tries):
            spread = 0.05 + r + 0.01 * k
            rho, phi = spread * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
            c = np.array([rho * np.cos(phi), rho * np.sin(phi)])
            if all(np.linalg.norm(c - pc) >= r + pr + gap_m for pc, pr in placed):
                spot = c
                break
        if spot is not None:
            placed.append((spot, r))
        centres.append(spot)
    return centres


def place_mixed(radii_m: Sequence[float], rng: np.random.Generator, cfg_scene: dict[str, Any]) -> list[Array | None]:
    """place_on_table in a random order (scene.interleave_distractors): distractors then find
    spots among, in front of and behind the objects instead of only around them. Returns the
    centres in the order of `radii_m`."""
    order = rng.permutation(len(radii_m))
    spots = place_on_table([radii_m[i] for i in order], rng, cfg_scene["gap_m"], int(cfg_scene["placement_tries"]))
    out: list[Array | None] = [None] * len(radii_m)
    for i, spot in zip(order, spots):
        out[i] = spot
    return out


def look_at_cam2world(eye: Array, target: Array, roll_rad: float) -> Array:
    """(4, 4) OpenCV camera-to-world pose at `eye` looking at `target`, world +y up, rolled."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross([0.0, -1.0, 0.0], z)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=1)
    c, s = np.cos(roll_rad), np.sin(roll_rad)
    R = R @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, eye
    return T


def centres_in_view(cam2world: Array, points_world: Array, K: Array, width: int, height: int,
                    margin: float) -> int:
    """Number of world points projecting inside the image (margin: fraction of the size)."""
    world2cam = np.linalg.inv(cam2world)
    p = points_world @ world2cam[:3, :3].T + world2cam[:3, 3]
    front = p[:, 2] > 0.05
    uv = project(K, np.where(front[:, None], p, [0.0, 0.0, 1.0]))  # points behind: don't divide
    inside = ((uv[:, 0] >= margin * width) & (uv[:, 0] <= (1 - margin) * width)
              & (uv[:, 1] >= margin * height) & (uv[:, 1] <= (1 - margin) * height))
    return int(np.sum(front & inside))


def sample_views(rng: np.random.Generator, objects: Sequence[SceneObject], cfg_camera: dict[str, Any],
                 n_views: int, K: Array, width: int, height: int) -> tuple[Array | None, ...]:
    """One OpenCV camera-to-world pose per view, looking down at the objects.

    Each view tries `tries` random poses and keeps the first that sees every object centre,
    else the one that sees the most (camera.aim_at_distractors false: the category objects' only).
    """
    if not cfg_camera["aim_at_distractors"]:
        objects = [o for o in objects if o.class_id > 0] or objects
    centres = np.array([o.t_obj2world_m for o in objects]) if objects else np.zeros((1, 3))
    middle = centres.mean(axis=0)
    poses = []
    for _ in range(n_views):
        best, best_count = None, -1
        for _ in range(int(cfg_camera["tries"])):
            d = rng.uniform(*cfg_camera["distance_m"])
            el = np.deg2rad(rng.uniform(*cfg_camera["elevation_deg"]))
            az = rng.uniform(0, 2 * np.pi)
            target = middle + np.r_[rng.normal(0, cfg_camera["look_at_jitter_m"], 3) * [1, 0.3, 1]]
            eye = target + d * np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
            pose = look_at_cam2world(eye, target, np.deg2rad(rng.uniform(*cfg_camera["roll_deg"])))
            count = centres_in_view(pose, centres, K, width, height, cfg_camera["in_view_margin"])
            if count > best_count:
                best, best_count = pose, count
            if count == len(centres):
                break
        poses.append(best)
    return tuple(poses)


def sample_lights(rng: np.random.Generator, cfg_light: dict[str, Any]) -> tuple[Light, ...]:
    """Directional lights from the upper hemisphere and point lights above the table."""
    lights = []
    for _ in range(int(rng.integers(cfg_light["directional"][0], cfg_light["directional"][1] + 1))):
        pose = np.eye(4)
        # Directional lights shine along their local -z: tilt -z downwards.
        pose[:3, :3] = rotation_y(rng.uniform(0, 2 * np.pi)) @ rotation_x(-rng.uniform(0.3, 1.4))
        lights.append(Light("directional", tuple(1.0 - 0.15 * rng.random(3)),
                            float(rng.uniform(*cfg_light["directional_intensity"])), pose))
    for _ in range(int(rng.integers(cfg_light["point"][0], cfg_light["point"][1] + 1))):
        pose = np.eye(4)
        pose[:3, 3] = [rng.uniform(-1, 1), rng.uniform(0.5, 1.5), rng.uniform(-1, 1)]
        lights.append(Light("point", tuple(1.0 - 0.15 * rng.random(3)),
                            float(rng.uniform(*cfg_light["point_intensity"])), pose))
    return tuple(lights)


def resting_pose(extents: Array, scale_m: float, xz: Array, yaw: float) -> tuple[Array, Array]:
    """(R_obj2world, t_obj2world_m) of an upright object standing on the plane y = 0 at (x, z)."""
    R = rotation_y(yaw)
    t = np.array([xz[0], 0.5 * scale_m * extents[1], xz[1]])
    return R, t


def random_rotation(rng: np.random.Generator) -> Array:
    """(3, 3) rotation uniform over SO(3) (a normalised Gaussian quaternion)."""
    w, x, y, z = (q := rng.normal(size=4)) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def sample_flying(rng: np.random.Generator, candidates: Sequence[Candidate],
                  cfg_scene: dict[str, Any]) -> list[tuple[Array, float] | None]:
    """Per candidate: None (it stands on the table) or (R_obj2world (3, 3), height_m) of a
    distractor floating, randomly turned, its bounding sphere height_m above the table, with
    probability scene.flying_distractors. Draws nothing when that is 0 (the default)."""
    probability = float(cfg_scene["flying_distractors"])
    if probability <= 0:
        return [None] * len(candidates)
    out = []
    for candidate in candidates:
        hit, R = rng.uniform() < probability, random_rotation(rng)
        height = float(rng.uniform(*cfg_scene["flying_height_m"]))
        out.append((R, height) if hit and candidate[0] == 0 else None)
    return out


def flying_pose(fly: tuple[Array, float], scale_m: float, xz: Array) -> tuple[Array, Array]:
    """(R_obj2world, t_obj2world_m) of a flying distractor (sample_flying's (R, height_m)) above
    (x, z): its centre is its bounding sphere's (box diagonal scale_m) radius above that height."""
    R, height_m = fly
    return R, np.array([xz[0], height_m + 0.5 * scale_m, xz[1]])


def sample_distractor_shape(rng: np.random.Generator, shapes: str) -> tuple[str, trimesh.Trimesh]:
    """(model_id, normalised mesh) of a distractor: scene.distractor_shapes 'simple' or 'varied'."""
    return sample_clutter_shape(rng) if shapes == "varied" else sample_distractor(rng)


def sample_candidates(rng: np.random.Generator, cfg: dict[str, Any], mesh_source: MeshSource,
                      scale_sampler: ScaleSampler) -> list[Candidate]:
    """The objects a scene may hold, before placement: a list of
    (class_id, synset, model_id, parts, extents (3,), scale_m), category objects then distractors."""
    sc = cfg["scene"]
    available = [c for c in sc["classes"] if c in mesh_source.class_ids()]
    n_obj = int(rng.integers(sc["objects"][0], sc["objects"][1] + 1))
    n_dis = int(rng.integers(sc["distractors"][0], sc["distractors"][1] + 1))
    candidates = []
    for _ in range(n_obj):
        cid = int(rng.choice(available))
        mesh = mesh_source.sample(cid, rng)
        synset = mesh_source.table.by_id(cid).synset
        model_id = model_id_of(mesh, synset)
        scale_m = scale_sampler(cid, rng)  # drawn always: a known size does not shift later draws
        candidates.append((cid, synset, model_id, mesh.parts, np.asarray(mesh.extents, float),
                           scale_m if mesh.diagonal_m is None else float(mesh.diagonal_m)))
    for _ in range(n_dis):
        model_id, mesh = sample_distractor_shape(rng, sc["distractor_shapes"])
        candidates.append((0, DISTRACTOR_SYNSET, model_id, (("body", mesh),),
                           mesh.extents.astype(float), float(rng.uniform(*sc["distractor_scale_m"]))))
    return candidates


def sample_scene(index: int, cfg: dict[str, Any], mesh_source: MeshSource, scale_sampler: ScaleSampler,
                 backgrounds: BackgroundSource, K: Array) -> Scene:
    """Sample scene `index` of a run: objects, distractors, table, lights, background, views.

    cfg: the resolved datagen config; mesh_source.sample(class_id, rng) -> CategoryMesh;
    scale_sampler(class_id, rng) -> box diagonal in metres; K (3, 3) intrinsics.
    """
    rng = scene_rng(cfg["seed"], index)
    sc = cfg["scene"]
    candidates = sample_candidates(rng, cfg, mesh_source, scale_sampler)
    flying = sample_flying(rng, candidates, sc)
    radii = [0.5 * c[5] if fly is not None else footprint_radius_m(c[4], c[5])
             for c, fly in zip(candidates, flying)]
    spots = place_mixed(radii, rng, sc) if sc["interleave_distractors"] else \
        place_on_table(radii, rng, sc["gap_m"], int(sc["placement_tries"]))
    objects: list[SceneObject] = []
    for (cid, synset, model_id, parts, extents, scale), spot, fly in zip(candidates, spots, flying):
        # yaw and materials are drawn before an object that found no spot is dropped, so that
        # every candidate consumes the same random numbers: whether one object fits does not
        # change the draws (and so the look) of the objects after it.
        yaw = rng.uniform(0, 2 * np.pi)
        materials = object_materials(rng, parts, cid, cfg["materials"])
        if spot is None:
            continue
        R, t = resting_pose(extents, scale, spot, yaw) if fly is None else flying_pose(fly, scale, spot)
        objects.append(SceneObject(len(objects) + 1, cid, synset, model_id, parts, extents,
                                   float(scale), R, t, materials, flying=fly is not None))
    width, height = cfg["image"]["width"], cfg["image"]["height"]
    table = (float(rng.uniform(*sc["table_size_m"])), float(rng.uniform(*sc["table_size_m"])))
    texture = varied_table_texture(rng) if sc["table_textures"] == "varied" else table_texture(rng)
    table_material = sample_table_material(rng)
    lights = sample_lights(rng, cfg["lighting"])
    ambient = float(rng.uniform(*cfg["lighting"]["ambient"]))
    background = backgrounds.sample(rng)
    views = sample_views(rng, objects, cfg["camera"], int(sc["views"]), K, width, height)
    shadow_strength = float(rng.uniform(*cfg["shadows"]["strength"]))
    return Scene(index=int(index), seed=(int(cfg["seed"]), int(index)), objects=tuple(objects),
                 table_size_m=table, table_texture=texture, table_material=table_material,
                 lights=lights, ambient=ambient, background=background, cam2world=views,
                 shadow_strength=shadow_strength)
