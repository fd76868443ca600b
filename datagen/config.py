"""Default configuration of `datagen render` (a YAML file and key=value overrides update it),
the rules its values must meet, the checks of values that must agree, and the RenderSetup: a
run's config resolved once (render_setup), which run.py makes and hands to its workers."""

from __future__ import annotations

import os
from dataclasses import dataclass
from collections.abc import Mapping
from typing import Any

from datagen.limits import MAX_INSTANCES, MAX_SIDE_PX, MAX_TRIES, MAX_VIEWS_PER_SCENE
from nocs import categories
from nocs.cameras import (INTRINSICS_RULE, Intrinsics, parse_intrinsics, principal_point_bounds,
                          principal_point_inside)
from nocs.errors import ConfigError
from nocs.config import Rule, boolean, list_of, number, one_of, optional, positive, text

# the choices of a few keys, here so that this module (read by the command line before any
# heavy import: trimesh swallows a Ctrl-C while it loads) needs neither datagen.scene.materials nor
# datagen.meshes
MATERIAL_SOURCES = ("mesh", "random", "mixed")
PATTERNS = ("label", "stripes", "checks", "dots")
DISTRACTOR_PATTERNS = PATTERNS + ("photo",)    # photo: a crop of a training photo (datagen.scene.photo_sets)
DISTRACTOR_SHAPES = ("simple", "varied")       # datagen.scene.distractors, datagen.scene.clutter
TABLE_TEXTURES = ("procedural", "varied")      # datagen.scene.materials.table_texture / varied_table_texture
UP_AXES = ("y", "z", "auto")
UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UNITS = tuple(UNITS_M) + ("auto",)

DEFAULTS: dict[str, Any] = {
    "seed": 0,
    "image": {"width": 640, "height": 480},
    "camera": {
        "intrinsics": "camera",          # 'camera' | 'real' | 'fx,fy,cx,cy' (CAMERA's, resized to the image)
        "distance_m": [0.5, 1.5],        # camera to look-at point
        "elevation_deg": [25.0, 80.0],   # above the table plane
        "roll_deg": [-8.0, 8.0],
        "look_at_jitter_m": 0.06,
        "in_view_margin": 0.06,          # object centres stay this fraction of the image inside it
        "tries": 60,
        "aim_at_distractors": True,      # views keep distractor centres in the image too (False: objects only)
        "znear_m": 0.05,
        "zfar_m": 20.0,
    },
    "scene": {
        "views": 10,                     # views per scene (CAMERA: 10)
        "objects": [3, 6],               # category objects per scene (inclusive range)
        "distractors": [0, 2],           # class-0 objects per scene (inclusive range)
        "distractor_shapes": "simple",   # 'simple': box, sphere, cylinder, cone, capsule; 'varied': tori,
                                         # extrusions, hulls, flat, thin, deformed, look-alikes (datagen.scene.clutter)
        "distractor_scale_m": [0.08, 0.25],  # distractor box diagonal
        "interleave_distractors": False,  # place objects and distractors in a random order (True:
                                         # distractors among the objects; False: objects first, in the middle)
        "flying_distractors": 0.0,       # chance a distractor floats, randomly turned, above the table
        "flying_height_m": [0.05, 0.5],  # gap between a flying distractor's bounding sphere and the table
        "table_textures": "procedural",  # 'procedural': wood, tiles, speckle, plain; 'varied': also
                                         # patterns and crops of the training photos
        "classes": [1, 2, 3, 4, 5, 6],
        "gap_m": 0.01,                   # minimum clearance between object footprints
        "placement_tries": 200,
        "table_size_m": [1.2, 2.4],      # side lengths of the square-ish table top
    },
    "lighting": {
        "shading": "baked",              # 'baked': view-independent Lambert in vertex colours, unlit
                                         # fast pass; 'pbr': pyrender's per-pixel PBR shader (slow on CPU)
        "ambient": [0.35, 0.6],          # irradiance factors: 1 = the full albedo
        "directional": [1, 2],
        "directional_intensity": [0.35, 0.8],
        "point": [0, 2],
        "point_intensity": [0.1, 0.4],   # at 1 m, falling off with 1 / r^2 beyond
    },
    "shadows": {
        "enabled": True,                 # soft contact shadows on the support surface under objects
        "strength": [0.35, 0.6],         # darkening right under an object (0 = none, 1 = black)
        "softness": 0.35,                # blur (sigma) as a fraction of the object's footprint radius
    },
    "labels": {
        "min_handle_pixels": 20,         # mug handle pixels for handle_visibility = 1
    },
    "backgrounds": {
        "dir": None,                     # images or RGB-D frames; procedural images when None
        "kind": "auto",                  # 'auto' | 'images' | 'rgbd' (colour + depth frames: mixed reality)
        "photos": None,                  # None | 'training': crops of the built-in training photos
                                         # (datagen.scene.photo_sets) when no folder is given
    },
    "rgbd": {                            # RGB-D backgrounds (datagen.rgbd.frames, datagen.rgbd.mixed_reality)
        "intrinsics": None,              # 'camera' | 'real' | 'fx,fy,cx,cy'; None: manifest, intrinsics.txt, layout
        "depth_unit_mm": 1.0,            # millimetres per unit of the depth PNGs (NOCS/REAL275: 1)
        "max_depth_m": 6.0,              # farther sensor readings are ignored (plane fit)
        "plane_inlier_m": 0.012,         # RANSAC inlier distance to the plane
        "plane_iterations": 300,
        "plane_min_inlier_fraction": 0.12,  # of the frame's valid depth pixels
        "plane_max_tilt_deg": 80.0,      # angle between the plane normal and the image's up (-y) axis
        "occlusion_margin_m": 0.01,      # real geometry hides an object only when this much nearer
        "light_azimuth_jitter_deg": 30.0,  # around the direction estimated from the photo
        "light_elevation_deg": [30.0, 70.0],
    },
    "meshes": {
        "dir": None,                     # mesh folder, or procedural when None
        "on_error": "skip",
        "up_axis": "auto",               # 'y' | 'z' | 'auto' (a folder's meshes.yaml may say otherwise)
        "units": "auto",                 # 'm' | 'cm' | 'mm' | 'auto' (true sizes; unknown: sampled)
    },
    "materials": {
        "source": "mixed",               # 'mesh' | 'random' | 'mixed': a mesh's own looks (texture,
                                         # vertex colours, base colour), random ones, or own where it has them
        "pattern_probability": 0.0,      # chance that a random-material part of a category object
                                         # wears a pattern (0: none, and renders as before)
        "patterns": ["label", "stripes", "checks", "dots"],
        "distractor_pattern_probability": 0.0,  # chance that a distractor part wears a pattern or photo
        "distractor_patterns": ["label", "stripes", "checks", "dots", "photo"],
    },
    "output": {
        "png_compression": 1,           # ISA-L deflate level of every PNG (nocs.png): 0 fastest .. 3
        "obj_models": True,              # write <out>/obj_models/<subset>/<synset>/<model_id>/{model.obj,bbox.txt}
        "obj_models_subset": None,       # None: the name of the --out folder (NOCS reads train / val)
        "depth_noise": None,             # None: exact depth; kinect: a sensor's errors on the written
                                         # depth (datagen/render/depth_noise.py; RGB-D: the objects only)
    },
}

_RANGE_M = list_of(positive(), length=2, ordered=True)
_COUNT_RANGE = list_of(number(0, integer=True), length=2, ordered=True)
_LIGHT_COUNT_RANGE = Rule(list_of(number(0, 4, integer=True), length=2, ordered=True),
                          "a list of 2 integers 0..4, lo <= hi (pyrender's shader draws at most 4 "
                          "lights of a kind)")
_TRIES = Rule(number(1, MAX_TRIES, integer=True), f"an integer 1..{MAX_TRIES}")
_FACTOR_RANGE = list_of(number(0), length=2, ordered=True)

RULES = {
    "seed": number(0, integer=True),
    "image.width": number(16, MAX_SIDE_PX, integer=True),
    "image.height": number(16, MAX_SIDE_PX, integer=True),
    "camera.intrinsics": INTRINSICS_RULE,
    "camera.distance_m": _RANGE_M,
    "camera.elevation_deg": list_of(number(0, 90), length=2, ordered=True),
    "camera.roll_deg": list_of(number(-180, 180), length=2, ordered=True),
    "camera.look_at_jitter_m": number(0), "camera.in_view_margin": number(0, 0.49),
    "camera.tries": _TRIES, "camera.aim_at_distractors": boolean(),
    "camera.znear_m": positive(), "camera.zfar_m": positive(),
    "scene.views": Rule(number(1, MAX_VIEWS_PER_SCENE, integer=True),
                        f"an integer 1..{MAX_VIEWS_PER_SCENE} (view files are named <view:04d>_*)"),
    "scene.objects": list_of(number(1, integer=True), length=2, ordered=True),
    "scene.distractors": _COUNT_RANGE,
    "scene.distractor_shapes": one_of(*DISTRACTOR_SHAPES), "scene.distractor_scale_m": _RANGE_M,
    "scene.interleave_distractors": boolean(), "scene.flying_distractors": number(0, 1), "scene.flying_height_m": list_of(number(0), length=2, ordered=True),
    "scene.table_textures": one_of(*TABLE_TEXTURES),
    "scene.classes": list_of(number(1, categories.MAX_CATEGORIES, integer=True), min_length=1),
    "scene.gap_m": number(0), "scene.placement_tries": _TRIES,
    "scene.table_size_m": _RANGE_M,
    "lighting.shading": one_of("baked", "pbr"),
    "lighting.ambient": _FACTOR_RANGE, "lighting.directional": _LIGHT_COUNT_RANGE,
    "lighting.directional_intensity": _FACTOR_RANGE, "lighting.point": _LIGHT_COUNT_RANGE,
    "lighting.point_intensity": _FACTOR_RANGE,
    "labels.min_handle_pixels": number(0, integer=True),
    "shadows.enabled": boolean(), "shadows.strength": list_of(number(0, 1), length=2, ordered=True),
    "shadows.softness": positive(),
    "backgrounds.dir": optional(text()), "backgrounds.kind": one_of("auto", "images", "rgbd"),
    "backgrounds.photos": optional(one_of("training")),
    "rgbd.intrinsics": optional(INTRINSICS_RULE), "rgbd.depth_unit_mm": positive(),
    "rgbd.max_depth_m": positive(), "rgbd.plane_inlier_m": positive(),
    "rgbd.plane_iterations": _TRIES, "rgbd.plane_min_inlier_fraction": number(0, 1, lo_open=True),
    "rgbd.plane_max_tilt_deg": number(0, 90), "rgbd.occlusion_margin_m": number(0),
    "rgbd.light_azimuth_jitter_deg": number(0, 180),
    "rgbd.light_elevation_deg": list_of(number(0, 90), length=2, ordered=True),
    "meshes.dir": optional(text()), "meshes.on_error": one_of("skip", "raise"),
    "meshes.up_axis": one_of(*UP_AXES), "meshes.units": one_of(*UNITS),
    "materials.source": one_of(*MATERIAL_SOURCES), "materials.pattern_probability": number(0, 1),
    "materials.patterns": list_of(one_of(*PATTERNS), min_length=1),
    "materials.distractor_pattern_probability": number(0, 1),
    "materials.distractor_patterns": list_of(one_of(*DISTRACTOR_PATTERNS), min_length=1),
    "output.png_compression": number(0, 3, integer=True), "output.obj_models": boolean(),
    "output.obj_models_subset": optional(text()),
    "output.depth_noise": optional(one_of("kinect")),
}
"""What each value must be (nocs.config rules); the defaults' types are checked too."""


BACKGROUND_KINDS = ("auto", "images", "rgbd")
FOCAL_RANGE = (0.1, 10.0)  # fx / width and fy / height: fields of view of about 157 to 6 degrees


def background_kind(cfg: Mapping[str, Any]) -> str:
    """'images' or 'rgbd': backgrounds.kind, with 'auto' = rgbd when the folder holds colour +
    depth pairs (datagen.rgbd.frames layouts), else images."""
    kind, directory = cfg["backgrounds"]["kind"], cfg["backgrounds"]["dir"]
    if kind not in BACKGROUND_KINDS:
        raise ConfigError(f"backgrounds.kind {kind!r}: expected one of {', '.join(BACKGROUND_KINDS)}")
    if kind == "rgbd" and not directory:
        raise ConfigError("backgrounds.kind 'rgbd' needs a folder (--backgrounds DIR)")
    if kind == "auto":
        from datagen.rgbd.frames import is_rgbd_folder
        return "rgbd" if directory and is_rgbd_folder(directory) else "images"
    return kind


def check_render_intrinsics(intrinsics: Intrinsics, source: str) -> Intrinsics:
    """ConfigError unless fx and fy are FOCAL_RANGE x the image's width and height and the principal
    point lies inside the image (pixel centres at integers: -0.5 .. W - 0.5)."""
    k, (lo, hi) = intrinsics, FOCAL_RANGE
    w, h = k.width, k.height
    if not (lo * w <= k.fx <= hi * w and lo * h <= k.fy <= hi * h and principal_point_inside(k)):
        raise ConfigError(f"{source} {k.text()} at {w}x{h}: expected fx in {lo * w:g}..{hi * w:g} and fy "
                          f"in {lo * h:g}..{hi * h:g} px ({lo:g}-{hi:g} x the image width and height) "
                          f"and the principal point inside the image ({principal_point_bounds(w, h)})")
    return intrinsics


def camera_intrinsics(cfg: Mapping[str, Any]) -> Intrinsics:
    """The checked Intrinsics of camera.intrinsics at the image size (the images mode's)."""
    return check_render_intrinsics(
        parse_intrinsics(str(cfg["camera"]["intrinsics"]), cfg["image"]["width"], cfg["image"]["height"]),
        "camera.intrinsics")


def check_clip_planes(cfg: Mapping[str, Any], kind: str) -> None:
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


def _check_together(cfg: Mapping[str, Any], table: categories.CategoryTable, kind: str) -> None:
    unknown = [c for c in cfg["scene"]["classes"] if c not in table.ids]
    if unknown:
        raise ConfigError(f"scene.classes = {cfg['scene']['classes']}: expected ids of the category "
                          f"table (1..{table.num_classes}: {', '.join(table.names)})")
    if not cfg["meshes"]["dir"]:
        missing = [table.by_id(c).name for c in cfg["scene"]["classes"] if table.by_id(c).generator is None]
        if missing:
            raise ConfigError(f"categories {', '.join(missing)}: no procedural generator; give their "
                              "meshes with --meshes DIR (DIR/<name>/<file>) or a generator in the table")
    check_clip_planes(cfg, kind)
    if cfg["backgrounds"]["photos"] and cfg["backgrounds"]["dir"]:
        raise ConfigError(f"backgrounds.photos {cfg['backgrounds']['photos']!r} and --backgrounds "
                          f"{cfg['backgrounds']['dir']}: give one source of backgrounds, not both")
    most = cfg["scene"]["objects"][1] + cfg["scene"]["distractors"][1]
    if most > MAX_INSTANCES:
        raise ConfigError(f"scene.objects {cfg['scene']['objects']} and scene.distractors "
                          f"{cfg['scene']['distractors']}: at most {MAX_INSTANCES} instances per scene "
                          f"(up to {most} asked; the mask holds ids 1..254, 255 is the background)")


def check_render_config(cfg: dict[str, Any],
                        table: categories.CategoryTable = categories.NOCS) -> dict[str, Any]:
    """Raise ConfigError for settings that cannot make a dataset together (before any file); each
    value on its own is checked by RULES when the config is resolved. `table`: the category table
    (scene.classes are its ids; each class has a generator or a mesh folder). Returns cfg."""
    kind = background_kind(cfg)
    _check_together(cfg, table, kind)
    if kind == "images":
        camera_intrinsics(cfg)       # RGB-D frames' intrinsics are checked when the folder is read
    return cfg


@dataclass(frozen=True)
class MeshFolderSpec:
    """A user's mesh folder and how to read it (meshes.*; datagen.meshes.FolderMeshSource)."""

    directory: str
    on_error: str             # 'skip' | 'raise'
    up_axis: str              # 'y' | 'z' | 'auto'
    units: str                # 'm' | 'cm' | 'mm' | 'auto'


def mesh_folder_spec(cfg: Mapping[str, Any]) -> MeshFolderSpec | None:
    """The MeshFolderSpec of meshes.*, or None when meshes.dir is not set (procedural meshes)."""
    m = cfg["meshes"]
    return MeshFolderSpec(m["dir"], m["on_error"], m["up_axis"], m["units"]) if m["dir"] else None


@dataclass(frozen=True)
class RenderSetup:
    """One run's settings, resolved once from its checked config (render_setup): plain data, handed
    to every worker process, which builds its mesh, background and frame sources from it."""

    config: dict[str, Any]    # the resolved config (the manifest records it; the samplers read it)
    table: categories.CategoryTable
    seed: int
    views_per_scene: int
    width_px: int
    height_px: int
    intrinsics: Intrinsics    # of the rendered images (the RGB-D frames' at the render size)
    background_kind: str      # 'images' | 'rgbd'
    backgrounds_dir: str | None  # images: a folder of pictures (None: procedural); rgbd: the frames'
    background_photos: str | None  # images without a folder: a built-in photo set (photo_sets) or None
    frames: Any               # rgbd: the datagen.rgbd.frames.FrameFolder; images: None
    background_images: tuple[str, ...]  # images: the pictures' paths, checked regular files; () otherwise
    meshes: MeshFolderSpec | None  # None: the procedural meshes of the table's categories
    shading: str              # 'baked' | 'pbr'
    znear_m: float
    zfar_m: float
    shadows: bool
    shadow_softness: float
    occlusion_margin_m: float  # rgbd: real geometry hides an object only when this much nearer
    min_handle_pixels: int
    png_compression: int
    obj_models_subset: str | None  # the obj_models/<subset>/ folder, None: no models written
    depth_noise: str | None = None     # output.depth_noise (datagen.render.depth_noise.MODELS)


def render_setup(cfg: dict[str, Any], out: str | os.PathLike[str],
                 table: categories.CategoryTable = categories.NOCS) -> RenderSetup:
    """The RenderSetup of a resolved config (ConfigError / DataError for settings that cannot make
    a dataset together, before any file): the RGB-D folder is read here, once per run."""
    kind = background_kind(cfg)
    _check_together(cfg, table, kind)
    width, height = int(cfg["image"]["width"]), int(cfg["image"]["height"])
    frames = None
    if kind == "rgbd":
        from datagen.rgbd.frames import find_frame_folder
        frames = find_frame_folder(cfg["backgrounds"]["dir"], width, height, cfg["rgbd"]["intrinsics"])
        intrinsics = check_render_intrinsics(frames.intrinsics,
                                             "the RGB-D frames' intrinsics (rgbd.intrinsics)")
    else:
        intrinsics = camera_intrinsics(cfg)
    images: tuple[str, ...] = ()
    if kind == "images" and cfg["backgrounds"]["dir"]:
        from datagen.scene.background_files import background_images
        images = background_images(cfg["backgrounds"]["dir"])
    out_cfg = cfg["output"]
    subset = None
    if out_cfg["obj_models"]:
        subset = out_cfg["obj_models_subset"] or os.path.basename(os.path.normpath(os.path.abspath(out)))
    return RenderSetup(
        config=cfg, table=table, seed=int(cfg["seed"]), views_per_scene=int(cfg["scene"]["views"]),
        width_px=width, height_px=height, intrinsics=intrinsics,
        background_kind=kind, backgrounds_dir=cfg["backgrounds"]["dir"],
        background_photos=cfg["backgrounds"]["photos"], frames=frames, background_images=images,
        meshes=mesh_folder_spec(cfg),
        shading=cfg["lighting"]["shading"], znear_m=cfg["camera"]["znear_m"],
        zfar_m=cfg["camera"]["zfar_m"], shadows=bool(cfg["shadows"]["enabled"]),
        shadow_softness=cfg["shadows"]["softness"],
        occlusion_margin_m=cfg["rgbd"]["occlusion_margin_m"],
        min_handle_pixels=cfg["labels"]["min_handle_pixels"],
        png_compression=out_cfg["png_compression"], obj_models_subset=subset,
        depth_noise=out_cfg["depth_noise"])
