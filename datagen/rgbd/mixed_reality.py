"""Scenes on real RGB-D table tops (CAMERA's context-aware mixed reality).

A scene is one set of instances (models, sizes, materials; inst_id 1..N) and `views` frames of
one capture. A frame is one real camera, so each view places the scene's instances anew on that
frame's support plane: upright (+y along the plane normal), resting on it, inside the plane's
visible region (the footprint circle lands on visible plane pixels inside the image), without
overlap. An instance that does not fit in a frame is absent from that view (its meta line stays).
Each view is lit from the direction and at the level estimated from its photo
(datagen.rgbd.photo_lighting); an instance keeps its heading relative to that key light from view to
view (its yaw is the light's azimuth plus a per-scene offset), so its baked shading is shared by
the scene's views. Everything is drawn from the scene's Generator, so a scene depends on
(run seed, scene index) and the frames only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from datagen.scene.materials import object_materials
from datagen.rgbd.photo_lighting import photo_lights, sample_light_shape, sample_view_light
from datagen.scene.sampling import (MeshSource, ScaleSampler, footprint_radius_m, resting_pose, sample_candidates,
                                    scene_rng)
from datagen.scene.description import Scene, SceneObject
from nocs.type_aliases import Array

if TYPE_CHECKING:
    from datagen.rgbd.frames import FrameAnalysis, RGBDFrameSource

FOOTPRINT_SAMPLES = 12  # points checked on a footprint's circle (plus its centre)


@dataclass(frozen=True)
class FrameView:
    """One view: the frame it is composited on and the Scene the renderer draws (one camera)."""

    frame: FrameAnalysis   # datagen.rgbd.frames.FrameAnalysis
    scene: Scene


@dataclass(frozen=True)
class MixedRealityScene:
    """A scene of the RGB-D mode: its instances (identity pose) and its views."""

    index: int
    seed: tuple
    objects: tuple   # every instance of the scene, SceneObject with R = I, t = 0
    views: tuple     # FrameView per view
    shadow_strength: float = 0.0

    @property
    def cam2world(self) -> tuple[Array, ...]:
        return tuple(v.scene.cam2world[0] for v in self.views)


def ray_plane_xz(pixels_uv: Array, K_inv: Array, cam2world: Array) -> tuple[Array, Array]:
    """(N, 2) pixels -> (N, 2) world (x, z) where their rays meet the plane y = 0, and (N,) bool
    for rays that meet it in front of the camera. K_inv: (3, 3) inverse intrinsics."""
    rays = np.concatenate([pixels_uv, np.ones((len(pixels_uv), 1))], 1) @ (cam2world[:3, :3] @ K_inv).T
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = -cam2world[1, 3] / rays[:, 1]
    hit = np.isfinite(lam) & (lam > 0)
    points = cam2world[:3, 3] + np.where(hit, lam, 0)[:, None] * rays
    return points[:, [0, 2]], hit


_ANGLES = np.arange(FOOTPRINT_SAMPLES) * (2 * np.pi / FOOTPRINT_SAMPLES)
UNIT_FOOTPRINT = np.concatenate([[[0.0, 0.0]], np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], 1)])


def footprints_on_region(centres_xz: Array, radius_m: float, region: Array, world_to_image: Array) -> Array:
    """(N,) bool: for each (N, 2) centre, whether its footprint circle of `radius_m` on the plane
    and the centre itself project inside the image onto `region` (H, W) bool.
    world_to_image: (3, 4) K [R | t] of the view."""
    xz = centres_xz[:, None, :] + radius_m * UNIT_FOOTPRINT[None]            # (N, P, 2)
    world = np.stack([xz[..., 0], np.zeros(xz.shape[:2]), xz[..., 1], np.ones(xz.shape[:2])], -1)
    uvw = world @ world_to_image.T
    ok = np.all(uvw[..., 2] > 0.05, axis=1)
    w = np.where(uvw[..., 2] > 0.05, uvw[..., 2], 1.0)
    u, v = np.rint(uvw[..., 0] / w).astype(np.int64), np.rint(uvw[..., 1] / w).astype(np.int64)
    h, wd = region.shape
    inside = (u >= 0) & (u < wd) & (v >= 0) & (v < h)
    ok &= np.all(inside, axis=1)
    on = np.zeros(u.shape, bool)
    on[inside] = region[v[inside], u[inside]]
    return ok & np.all(on, axis=1)


PLACEMENT_BATCH = 16  # candidate centres drawn and tested at once


def place_on_frame(instances: Sequence[SceneObject], frame: FrameAnalysis, rng: np.random.Generator, K: Array,
                   gap_m: float, tries: int, yaw_rad: Mapping[int, float]) -> list[SceneObject]:
    """The instances that fit on the frame's plane, posed on it (new SceneObjects, plane frame);
    yaw_rad: {inst_id: yaw about the plane normal}. Each instance tries up to `tries` centres
    (visible plane pixels, drawn PLACEMENT_BATCH at a time) and takes the first that fits."""
    pixels, width = frame.region_pixels, frame.region.shape[1]
    K_inv = np.linalg.inv(K)
    world_to_image = np.asarray(K) @ np.linalg.inv(frame.cam2world)[:3]
    centres, radii, out = np.zeros((0, 2)), np.zeros(0), []
    for obj in instances:
        radius = footprint_radius_m(obj.extents, obj.scale_m)
        for start in range(0, int(tries), PLACEMENT_BATCH):
            n = min(PLACEMENT_BATCH, int(tries) - start)
            k = pixels[rng.integers(len(pixels), size=n)]
            uv = np.stack([k % width, k // width], 1).astype(float) + rng.uniform(-0.5, 0.5, size=(n, 2))
            xz, ok = ray_plane_xz(uv, K_inv, frame.cam2world)
            if len(centres):
                gaps = np.linalg.norm(xz[:, None] - centres[None], axis=2) - radii[None] - radius
                ok &= np.all(gaps >= gap_m, axis=1)
            ok[ok] = footprints_on_region(xz[ok], radius, frame.region, world_to_image)
            if ok.any():
                centre = xz[int(np.argmax(ok))]
                R, t = resting_pose(obj.extents, obj.scale_m, centre, yaw_rad[obj.inst_id])
                centres, radii = np.vstack([centres, centre]), np.append(radii, radius)
                out.append(SceneObject(obj.inst_id, obj.class_id, obj.synset, obj.model_id, obj.parts,
                                       obj.extents, obj.scale_m, R, t, obj.materials))
                break
    return out


def sample_mixed_reality_scene(index: int, cfg: dict[str, Any], mesh_source: MeshSource,
                               scale_sampler: ScaleSampler, frames: RGBDFrameSource) -> MixedRealityScene:
    """Sample scene `index` on the RGB-D frames of `frames` (datagen.rgbd.frames.RGBDFrameSource)."""
    rng = scene_rng(cfg["seed"], index)
    sc = cfg["scene"]
    instances: list[SceneObject] = []
    for cid, synset, model_id, parts, extents, scale in sample_candidates(rng, cfg, mesh_source,
                                                                          scale_sampler):
        materials = object_materials(rng, parts, cid, cfg["materials"])
        instances.append(SceneObject(len(instances) + 1, cid, synset, model_id, parts, extents,
                                     float(scale), np.eye(3), np.zeros(3), materials))
    shadow_strength = float(rng.uniform(*cfg["shadows"]["strength"]))
    shape = sample_light_shape(rng, cfg["rgbd"])
    yaw_offsets = {o.inst_id: float(rng.uniform(0, 2 * np.pi)) for o in instances}
    K = frames.intrinsics.K
    views = []
    for frame in frames.pick_views(rng, int(sc["views"])):
        azimuth, gain = sample_view_light(rng, frame.lighting, cfg["rgbd"])
        yaws = {i: azimuth + offset for i, offset in yaw_offsets.items()}
        objects = place_on_frame(instances, frame, rng, K, sc["gap_m"], sc["placement_tries"], yaws)
        lights, ambient = photo_lights(shape, azimuth)
        views.append(FrameView(frame, Scene(
            index=int(index), seed=(int(cfg["seed"]), int(index)), objects=tuple(objects),
            table_size_m=None, table_texture=None, table_material=None, lights=lights,
            ambient=ambient, background=frame.rgb, cam2world=(frame.cam2world,),
            shadow_strength=shadow_strength, light_gain=gain)))
    return MixedRealityScene(int(index), (int(cfg["seed"]), int(index)), tuple(instances),
                             tuple(views), shadow_strength)
