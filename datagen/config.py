"""Default configuration of `datagen render` (a YAML file and key=value overrides update it),
and the rules its values must meet."""

from datagen.limits import MAX_SIDE_PX, MAX_TRIES, MAX_VIEWS_PER_SCENE
from nocs import categories
from nocs.cameras import INTRINSICS_RULE
from nocs.config import Rule, boolean, list_of, number, one_of, optional, positive, text

# the choices of a few keys, here so that this module (read by the command line before any
# heavy import: trimesh swallows a Ctrl-C while it loads) needs neither datagen.scene.materials nor
# datagen.meshes
MATERIAL_SOURCES = ("mesh", "random", "mixed")
PATTERNS = ("label", "stripes", "checks", "dots")
UP_AXES = ("y", "z", "auto")
UNITS_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}
UNITS = tuple(UNITS_M) + ("auto",)

DEFAULTS = {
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
        "znear_m": 0.05,
        "zfar_m": 20.0,
    },
    "scene": {
        "views": 10,                     # views per scene (CAMERA: 10)
        "objects": [3, 6],               # category objects per scene (inclusive range)
        "distractors": [0, 2],           # class-0 objects per scene (inclusive range)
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
    },
    "output": {
        "png_compression": 1,           # ISA-L deflate level of every PNG (nocs.png): 0 fastest .. 3
        "obj_models": True,              # write <out>/obj_models/<subset>/<synset>/<model_id>/{model.obj,bbox.txt}
        "obj_models_subset": None,       # None: the name of the --out folder (NOCS reads train / val)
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
    "camera.tries": _TRIES,
    "camera.znear_m": positive(), "camera.zfar_m": positive(),
    "scene.views": Rule(number(1, MAX_VIEWS_PER_SCENE, integer=True),
                        f"an integer 1..{MAX_VIEWS_PER_SCENE} (view files are named <view:04d>_*)"),
    "scene.objects": list_of(number(1, integer=True), length=2, ordered=True),
    "scene.distractors": _COUNT_RANGE,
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
    "output.png_compression": number(0, 3, integer=True), "output.obj_models": boolean(),
    "output.obj_models_subset": optional(text()),
}
"""What each value must be (nocs.config rules); the defaults' types are checked too."""
