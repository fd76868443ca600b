"""One scene, top to bottom: set up, sample, render, composite, label, write.

A SceneWorker holds what is expensive to make (GL context, mesh source, backgrounds) and is
created once per process; `render_scene(index)` depends only on the config and the index.
Two background modes: images (a synthetic textured table in front of a picture) and RGB-D frames
(objects on the real support plane of captures, datagen.rgbd.mixed_reality).
"""

import collections
import functools
import os
import time

from datagen.scene.backgrounds import BackgroundSource
from datagen.render.composite import compose_over_frame, over_background
from datagen.interrupts import interrupts_deferred
from datagen.render.labels import view_labels
from datagen.limits import MAX_INSTANCES
from datagen.meshes import FolderMeshSource, ProceduralMeshSource, sample_metric_scale_m
from datagen.rgbd.mixed_reality import sample_mixed_reality_scene
from datagen.output.obj_models import MODEL_FILE_NAMES, model_dir, write_obj_models
from datagen.rgbd.frames import RGBDFrameSource, is_rgbd_folder
from datagen.scene.sampling import sample_scene
from datagen.render.shadows import apply_contact_shadows, shadow_occlusion_box, shadow_stamp
from datagen.output.writer import view_files, write_scene
from nocs.cameras import parse_intrinsics
from nocs.categories import NOCS
from nocs.errors import ConfigError

BACKGROUND_KINDS = ("auto", "images", "rgbd")


def background_kind(cfg):
    """'images' or 'rgbd': backgrounds.kind, with 'auto' = rgbd when the folder holds colour +
    depth pairs (datagen.rgbd.frames layouts), else images."""
    kind, directory = cfg["backgrounds"]["kind"], cfg["backgrounds"]["dir"]
    if kind not in BACKGROUND_KINDS:
        raise ConfigError(f"backgrounds.kind {kind!r}: expected one of {', '.join(BACKGROUND_KINDS)}")
    if kind == "rgbd" and not directory:
        raise ConfigError("backgrounds.kind 'rgbd' needs a folder (--backgrounds DIR)")
    if kind == "auto":
        return "rgbd" if directory and is_rgbd_folder(directory) else "images"
    return kind


def rgbd_source_of(cfg):
    """The RGBDFrameSource of an RGB-D run (frames resized to the render size)."""
    return RGBDFrameSource(cfg["backgrounds"]["dir"], cfg["image"]["width"], cfg["image"]["height"],
                           cfg["rgbd"])


FOCAL_RANGE = (0.1, 10.0)  # fx / width and fy / height: fields of view of about 157 to 6 degrees


def check_render_intrinsics(intrinsics, source):
    """ConfigError unless fx and fy are FOCAL_RANGE x the image's width and height and the principal
    point lies inside the image (pixel centres at integers: -0.5 .. W - 0.5)."""
    k, (lo, hi) = intrinsics, FOCAL_RANGE
    w, h = k.width, k.height
    if not (lo * w <= k.fx <= hi * w and lo * h <= k.fy <= hi * h
            and -0.5 <= k.cx <= w - 0.5 and -0.5 <= k.cy <= h - 0.5):
        raise ConfigError(f"{source} {k.text()} at {w}x{h}: expected fx in {lo * w:g}..{hi * w:g} and fy "
                          f"in {lo * h:g}..{hi * h:g} px ({lo:g}-{hi:g} x the image width and height) "
                          f"and the principal point inside the image (cx in -0.5..{w - 0.5:g}, cy in "
                          f"-0.5..{h - 0.5:g})")
    return intrinsics


def intrinsics_of(cfg):
    """The Intrinsics of the rendered images: the RGB-D frames' (resized to the render size), or
    camera.intrinsics (named ones resized to the image size); ConfigError for values no camera
    renders with (check_render_intrinsics)."""
    if background_kind(cfg) == "rgbd":
        return check_render_intrinsics(rgbd_source_of(cfg).intrinsics,
                                       "the RGB-D frames' intrinsics (rgbd.intrinsics)")
    return check_render_intrinsics(
        parse_intrinsics(str(cfg["camera"]["intrinsics"]), cfg["image"]["width"], cfg["image"]["height"]),
        "camera.intrinsics")


def mesh_source_of(cfg, table=NOCS):
    """The embedded procedural meshes, or the user's mesh folder when meshes.dir is set, of the
    categories of `table`."""
    if cfg["meshes"]["dir"]:
        m = cfg["meshes"]
        return FolderMeshSource(m["dir"], on_error=m["on_error"], up_axis=m["up_axis"], units=m["units"],
                                table=table)
    return ProceduralMeshSource(table)


def obj_models_subset(cfg, out):
    """The subset folder of obj_models/: output.obj_models_subset, else the --out folder's name."""
    return cfg["output"]["obj_models_subset"] or os.path.basename(os.path.normpath(os.path.abspath(out)))


class StageClock:
    """CPU seconds of the calling thread per named stage (time.thread_time), for benchmarks."""

    def __init__(self):
        self.seconds = collections.Counter()

    @property
    def stamp(self):
        return time.thread_time()

    def add(self, stage, since):
        now = time.thread_time()
        self.seconds[stage] += now - since
        return now


class SceneWorker:
    """Renders and writes whole scenes of one run into `out` (categories of `table`)."""

    def __init__(self, cfg, out, table=NOCS):
        self.cfg, self.out, self.table = cfg, out, table
        self.kind = background_kind(cfg)
        self.meshes = mesh_source_of(cfg, table)
        self.scale_sampler = functools.partial(sample_metric_scale_m, table=table)
        if self.kind == "rgbd":
            self.frames = rgbd_source_of(cfg)
            self.intrinsics = self.frames.intrinsics
        else:
            self.backgrounds = BackgroundSource(cfg["image"]["width"], cfg["image"]["height"],
                                                cfg["backgrounds"]["dir"])
            self.intrinsics = intrinsics_of(cfg)
        self.clock = StageClock()
        self._renderer = None

    def close(self):
        """Release the GL context now (not in pyrender's __del__ at interpreter exit, which fails
        noisily once EGL is torn down or when Ctrl-C lands in it)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    @property
    def renderer(self):
        if self._renderer is None:
            cam = self.cfg["camera"]
            with interrupts_deferred():
                from datagen.render.renderer import SceneRenderer  # imports pyrender / opens GL only here
                self._renderer = SceneRenderer(self.cfg["image"]["width"], self.cfg["image"]["height"],
                                               self.intrinsics, cam["znear_m"], cam["zfar_m"],
                                               self.cfg["lighting"]["shading"])
        return self._renderer

    def sample(self, index):
        """The Scene (or MixedRealityScene) of index `index` (plain data, no GL)."""
        if self.kind == "rgbd":
            return sample_mixed_reality_scene(index, self.cfg, self.meshes, self.scale_sampler,
                                              self.frames)
        return sample_scene(index, self.cfg, self.meshes, self.scale_sampler, self.backgrounds,
                            self.intrinsics.K)

    def _stamps(self, objects, strength):
        sh = self.cfg["shadows"]
        if not sh["enabled"]:
            return None
        return {o.inst_id: shadow_stamp(o.parts, o.scale_m, strength, sh["softness"]) for o in objects}

    def _shadowed(self, rgb, stamps, objects, cam2world, surface):
        if stamps is None or not objects:
            return rgb
        occlusion, box = shadow_occlusion_box([stamps[o.inst_id] for o in objects], objects, cam2world,
                                              self.intrinsics.K, rgb.shape[1], rgb.shape[0])
        return rgb if box is None else apply_contact_shadows(rgb, occlusion, surface, box)

    def _views_on_table(self, scene):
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

    def _views_on_frames(self, scene):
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
                                             self.cfg["rgbd"]["occlusion_margin_m"])
            t = clock.add("composite", t)
            rgb = self._shadowed(rgb, stamps, view.scene.objects, cam2world,
                                 frame.surface & (passes["instance"] == 0))
            clock.add("shadows", t)
            yield rgb, passes, view.scene.objects, cam2world
            t = clock.stamp

    def view_outputs(self, scene):
        """Yield (rgb, passes, labels) of every view of `scene`."""
        K = self.intrinsics.K
        min_handle = self.cfg["labels"]["min_handle_pixels"]
        views = self._views_on_frames if self.kind == "rgbd" else self._views_on_table
        for rgb, passes, objects, cam2world in views(scene):
            t = self.clock.stamp
            labels = view_labels(passes, objects, cam2world, K, min_handle, scene.objects, self.table)
            self.clock.add("labels", t)
            yield rgb, passes, labels

    def _timed_files(self, view_index, labels, depth_m, rgb):
        t = time.thread_time()
        files = view_files(view_index, labels, depth_m, rgb, self.cfg["output"]["png_compression"])
        self.clock.seconds["encode (writer thread)"] += time.thread_time() - t
        return files

    def _timed_models(self, root, subset, objects):
        t = time.thread_time()
        write_obj_models(root, subset, objects)
        self.clock.seconds["obj_models (writer thread)"] += time.thread_time() - t

    def render_scene(self, index):
        """Sample, render, label and atomically write scene `index`; returns its view count.

        The scene's models go to obj_models/ before its folder appears (first on the writer
        thread), so a finished scene always has its models.
        """
        t = self.clock.stamp
        scene = self.sample(index)
        self.clock.add("sample", t)
        models, model_files = [], ()
        if self.cfg["output"]["obj_models"]:
            subset = obj_models_subset(self.cfg, self.out)
            models = [functools.partial(self._timed_models, os.path.join(self.out, "obj_models"),
                                        subset, scene.objects)]
            model_files = sorted({os.path.join(model_dir("obj_models", subset, o.synset, o.model_id), name)
                                  for o in scene.objects for name in MODEL_FILE_NAMES})
        jobs = (functools.partial(self._timed_files, v, labels, passes["depth_m"], rgb)
                for v, (rgb, passes, labels) in enumerate(self.view_outputs(scene)))
        write_scene(self.out, scene, jobs,
                    self.cfg["backgrounds"]["dir"] if self.kind == "rgbd" else None, models, model_files)
        return len(scene.cam2world)


def check_clip_planes(cfg, kind):
    """ConfigError unless camera.znear_m < camera.zfar_m and the scene lies between them: the
    look-at point beyond znear and the far table corner (images) or the farthest depth used for
    the plane fit (rgbd.max_depth_m) within zfar; zfar at most the 65.535 m of uint16 mm depth."""
    cam = cfg["camera"]
    znear, zfar = cam["znear_m"], cam["zfar_m"]
    if kind == "rgbd":
        farthest, what = cfg["rgbd"]["max_depth_m"], "rgbd.max_depth_m"
    else:
        farthest = cam["distance_m"][1] + cam["look_at_jitter_m"] + cfg["scene"]["table_size_m"][1] / 2 ** 0.5
        what = "camera.distance_m[1] + camera.look_at_jitter_m + the table's half diagonal"
    problem = None
    if not znear < zfar:
        problem = "znear_m must be below zfar_m"
    elif kind != "rgbd" and not znear < cam["distance_m"][0]:
        problem = ("znear_m must be below the nearest camera distance camera.distance_m[0] = "
                   f"{cam['distance_m'][0]:g} m")
    elif not zfar > farthest:
        problem = f"zfar_m must exceed the farthest scene point, {what} = {farthest:g} m"
    elif zfar > 65.535:
        problem = "zfar_m must be at most 65.535 m (depth is written as uint16 millimetres)"
    if problem:
        raise ConfigError(f"camera.znear_m {znear:g} and camera.zfar_m {zfar:g}: {problem}")


def check_render_config(cfg, table=NOCS):
    """Raise ConfigError for settings that cannot make a dataset together (before any file); each
    value on its own is checked by datagen.config.RULES when the config is resolved. `table`: the
    category table (scene.classes are its ids; each class has a generator or a mesh folder)."""
    unknown = [c for c in cfg["scene"]["classes"] if c not in table.ids]
    if unknown:
        raise ConfigError(f"scene.classes = {cfg['scene']['classes']}: expected ids of the category "
                          f"table (1..{table.num_classes}: {', '.join(table.names)})")
    if not cfg["meshes"]["dir"]:
        missing = [table.by_id(c).name for c in cfg["scene"]["classes"] if table.by_id(c).generator is None]
        if missing:
            raise ConfigError(f"categories {', '.join(missing)}: no procedural generator; give their "
                              "meshes with --meshes DIR (DIR/<name>/<file>) or a generator in the table")
    kind = background_kind(cfg)
    check_clip_planes(cfg, kind)
    most = cfg["scene"]["objects"][1] + cfg["scene"]["distractors"][1]
    if most > MAX_INSTANCES:
        raise ConfigError(f"scene.objects {cfg['scene']['objects']} and scene.distractors "
                          f"{cfg['scene']['distractors']}: at most {MAX_INSTANCES} instances per scene "
                          f"(up to {most} asked; the mask holds ids 1..254, 255 is the background)")
    if kind == "images":
        intrinsics_of(cfg)           # RGB-D frames' intrinsics are checked when the folder is read
    return cfg
