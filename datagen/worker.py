"""One scene, top to bottom: set up, sample, render, composite, label, write.

A SceneWorker holds what is expensive to make (GL context, mesh source, backgrounds or RGB-D
frames) and is created once per process from the run's datagen.config.RenderSetup;
`render_scene(index)` depends only on the setup and the index. Two background modes: images (a
synthetic textured table in front of a picture) and RGB-D frames (objects on the real support
plane of captures, datagen.rgbd.mixed_reality).
"""

from __future__ import annotations

import collections
import functools
import os
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, overload

import numpy as np

from datagen.config import MeshFolderSpec, RenderSetup
from datagen.interrupts import interrupts_deferred, raise_if_interrupted
from datagen.meshes import FolderMeshSource, ProceduralMeshSource, sample_metric_scale_m
from datagen.output.obj_models import MODEL_FILE_NAMES, model_dir, write_obj_models
from datagen.output.writer import view_files, write_scene
from datagen.render.composite import compose_over_frame, over_background
from datagen.render.depth_noise import sensor_depth
from datagen.render.labels import view_labels
from datagen.render.shadows import ShadowStamp, apply_contact_shadows, shadow_occlusion_box, shadow_stamp
from datagen.rgbd.frames import RGBDFrameSource
from datagen.rgbd.mixed_reality import MixedRealityScene, sample_mixed_reality_scene
from datagen.scene.backgrounds import BackgroundSource
from datagen.scene.description import Scene, SceneObject
from datagen.scene.sampling import sample_scene
from nocs.categories import NOCS, CategoryTable
from nocs.type_aliases import Array, StrPath

if TYPE_CHECKING:
    from datagen.render.renderer import SceneRenderer

ViewOutput = tuple[Array, dict[str, Array], Sequence[SceneObject], Array]
"""One view as rendered: (rgb, passes, drawn objects, cam2world)."""

DEPTH_NOISE_STREAM = 0xD3  # a view's depth-noise Generator: (scene seed..., view, this)

@overload
def mesh_source_of(spec: MeshFolderSpec, table: CategoryTable = NOCS) -> FolderMeshSource: ...
@overload
def mesh_source_of(spec: None, table: CategoryTable = NOCS) -> ProceduralMeshSource: ...
@overload
def mesh_source_of(spec: MeshFolderSpec | None,
                   table: CategoryTable = NOCS) -> FolderMeshSource | ProceduralMeshSource: ...
def mesh_source_of(spec: MeshFolderSpec | None,
                   table: CategoryTable = NOCS) -> FolderMeshSource | ProceduralMeshSource:
    """The user's mesh folder of a datagen.config.MeshFolderSpec, or the embedded procedural
    meshes when `spec` is None, of the categories of `table`."""
    if spec is not None:
        return FolderMeshSource(spec.directory, on_error=spec.on_error, up_axis=spec.up_axis,
                                units=spec.units, table=table)
    return ProceduralMeshSource(table)


class StageClock:
    """CPU seconds of the calling thread per named stage (time.thread_time), for benchmarks."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = collections.Counter()  # type: ignore[assignment]  # typeshed: int counts

    @property
    def stamp(self) -> float:
        return time.thread_time()

    def add(self, stage: str, since: float) -> float:
        now = time.thread_time()
        self.seconds[stage] += now - since
        return now


class SceneWorker:
    """Renders and writes whole scenes of one run (a datagen.config.RenderSetup) into `out`."""

    def __init__(self, setup: RenderSetup, out: StrPath) -> None:
        self.setup, self.out, self.table = setup, out, setup.table
        self.kind = setup.background_kind
        self.meshes = mesh_source_of(setup.meshes, setup.table)
        self.scale_sampler = functools.partial(sample_metric_scale_m, table=setup.table)
        if self.kind == "rgbd":
            self.frames = RGBDFrameSource(setup.frames, setup.config["rgbd"])
        else:
            self.backgrounds = BackgroundSource(setup.width_px, setup.height_px, setup.background_images,
                                                setup.background_photos)
        self.intrinsics = setup.intrinsics
        self.clock = StageClock()
        self._renderer: SceneRenderer | None = None

    def close(self) -> None:
        """Release the GL context now (not in pyrender's __del__ at interpreter exit, which fails
        noisily once EGL is torn down or when Ctrl-C lands in it)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    @property
    def renderer(self) -> SceneRenderer:
        if self._renderer is None:
            setup = self.setup
            with interrupts_deferred():
                from datagen.render.renderer import SceneRenderer  # imports pyrender / opens GL only here
                self._renderer = SceneRenderer(setup.width_px, setup.height_px, setup.intrinsics,
                                               setup.znear_m, setup.zfar_m, setup.shading)
        return self._renderer

    def sample(self, index: int) -> Scene | MixedRealityScene:
        """The Scene (or MixedRealityScene) of index `index` (plain data, no GL)."""
        if self.kind == "rgbd":
            return sample_mixed_reality_scene(index, self.setup.config, self.meshes, self.scale_sampler,
                                              self.frames)
        return sample_scene(index, self.setup.config, self.meshes, self.scale_sampler, self.backgrounds,
                            self.intrinsics.K)

    def _stamps(self, objects: Sequence[SceneObject], strength: float) -> dict[int, ShadowStamp] | None:
        if not self.setup.shadows:
            return None
        return {o.inst_id: shadow_stamp(o.parts, o.scale_m, strength, self.setup.shadow_softness)
                for o in objects if not o.flying}

    def _shadowed(self, rgb: Array, stamps: dict[int, ShadowStamp] | None, objects: Sequence[SceneObject],
                  cam2world: Array, surface: Array) -> Array:
        objects = [o for o in objects if not o.flying]  # contact shadows: objects on the surface only
        if stamps is None or not objects:
            return rgb
        occlusion, box = shadow_occlusion_box([stamps[o.inst_id] for o in objects], objects, cam2world,
                                              self.intrinsics.K, rgb.shape[1], rgb.shape[0])
        # occlusion and box: both None (no shadow in view) or neither
        return rgb if occlusion is None else apply_contact_shadows(rgb, occlusion, surface, box)

    def _views_on_table(self, scene: Scene) -> Iterator[ViewOutput]:
        """Yield (rgb, passes, drawn objects, cam2world) of every view of a synthetic-table scene."""
        clock, t = self.clock, self.clock.stamp
        stamps = self._stamps(scene.objects, scene.shadow_strength)
        t = clock.add("shadows", t)
        for passes, cam2world in zip(self.renderer.render(scene), scene.cam2world):
            t = clock.add("raster", t)
            rgb = over_background(passes["rgba"], scene.background)
            t = clock.add("composite", t)
            rgb = self._shadowed(rgb, stamps, scene.objects, cam2world,
                                 passes["table"] & (passes["instance"] == 0))
            clock.add("shadows", t)
            yield rgb, passes, scene.objects, cam2world
            t = clock.stamp

    def _views_on_frames(self, scene: MixedRealityScene) -> Iterator[ViewOutput]:
        """Yield (rgb, passes, drawn objects, cam2world) of every view of an RGB-D scene: each
        view's objects rendered alone, composited over its frame, shadowed on its plane."""
        clock, t = self.clock, self.clock.stamp
        stamps = self._stamps(scene.objects, scene.shadow_strength)
        t = clock.add("shadows", t)
        for view in scene.views:
            frame, cam2world = view.frame, view.scene.cam2world[0]
            passes = next(self.renderer.render(view.scene))
            t = clock.add("raster", t)
            rgb, passes = compose_over_frame(passes, frame.rgb, frame.depth_m,
                                             self.setup.occlusion_margin_m)
            t = clock.add("composite", t)
            rgb = self._shadowed(rgb, stamps, view.scene.objects, cam2world,
                                 frame.surface & (passes["instance"] == 0))
            clock.add("shadows", t)
            yield rgb, passes, view.scene.objects, cam2world
            t = clock.stamp

    def view_outputs(self, scene: Scene | MixedRealityScene) -> Iterator[tuple[Array, dict[str, Array], dict[str, Any]]]:
        """Yield (rgb, passes, labels) of every view of `scene`."""
        K = self.intrinsics.K
        min_handle = self.setup.min_handle_pixels
        views: Callable[[Any], Iterator[ViewOutput]] = (self._views_on_frames if self.kind == "rgbd"
                                                        else self._views_on_table)   # the scene sample() made
        for rgb, passes, objects, cam2world in views(scene):
            t = self.clock.stamp
            labels = view_labels(passes, objects, cam2world, K, min_handle, scene.objects, self.table)
            self.clock.add("labels", t)
            raise_if_interrupted()     # a Ctrl-C held during the view (datagen.interrupts)
            yield rgb, passes, labels

    def _written_depth(self, scene: Scene | MixedRealityScene, view_index: int, rgb: Array,
                       passes: dict[str, Array]) -> Array:
        """The depth a view's file gets: exact, or with output.depth_noise's sensor errors (seeded
        from the scene's seed and the view; on an RGB-D frame the objects' pixels only)."""
        if self.setup.depth_noise is None:
            return passes["depth_m"]
        rng = np.random.default_rng([*scene.seed, view_index, DEPTH_NOISE_STREAM])
        where = passes["instance"] > 0 if self.kind == "rgbd" else None
        return sensor_depth(passes["depth_m"], rgb, self.intrinsics.K, rng, self.setup.depth_noise, where)

    def _timed_files(self, view_index: int, labels: dict[str, Any], depth_m: Array, rgb: Array) -> dict[str, bytes]:
        t = time.thread_time()
        files = view_files(view_index, labels, depth_m, rgb, self.setup.png_compression)
        self.clock.seconds["encode (writer thread)"] += time.thread_time() - t
        return files

    def _timed_models(self, root: StrPath, subset: str, objects: Sequence[SceneObject]) -> None:
        t = time.thread_time()
        write_obj_models(root, subset, objects)
        self.clock.seconds["obj_models (writer thread)"] += time.thread_time() - t

    def render_scene(self, index: int) -> int:
        """Sample, render, label and atomically write scene `index`; returns its view count.

        The scene's models go to obj_models/ before its folder appears (first on the writer
        thread), so a finished scene always has its models.
        """
        t = self.clock.stamp
        scene = self.sample(index)
        self.clock.add("sample", t)
        models, model_files = [], ()
        subset = self.setup.obj_models_subset
        if subset is not None:
            models = [functools.partial(self._timed_models, os.path.join(self.out, "obj_models"),
                                        subset, scene.objects)]
            model_files = sorted({os.path.join(model_dir("obj_models", subset, o.synset, o.model_id), name)
                                  for o in scene.objects for name in MODEL_FILE_NAMES})
        jobs = (functools.partial(self._timed_files, v, labels, self._written_depth(scene, v, rgb, passes), rgb)
                for v, (rgb, passes, labels) in enumerate(self.view_outputs(scene)))
        write_scene(self.out, scene, jobs,
                    self.setup.backgrounds_dir if self.kind == "rgbd" else None, models, model_files)
        return len(scene.cam2world)

