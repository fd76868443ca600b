"""One scene, top to bottom: set up, sample, render, label, write.

A SceneWorker holds what is expensive to make (GL context, mesh source, backgrounds) and is
created once per process; `render_scene(index)` depends only on the config and the index.
"""

from datagen.backgrounds import BackgroundSource
from datagen.labels import view_labels
from datagen.meshes import FolderMeshSource, ProceduralMeshSource, sample_metric_scale_m
from datagen.sampling import sample_scene
from datagen.writer import view_files, write_scene
from nocs.cameras import parse_intrinsics


def intrinsics_of(cfg):
    """The Intrinsics of a resolved datagen config (named ones resized to the image size)."""
    return parse_intrinsics(str(cfg["camera"]["intrinsics"]), cfg["image"]["width"], cfg["image"]["height"])


def mesh_source_of(cfg):
    """The embedded procedural meshes, or the user's mesh folder when meshes.dir is set."""
    if cfg["meshes"]["dir"]:
        return FolderMeshSource(cfg["meshes"]["dir"], on_error=cfg["meshes"]["on_error"])
    return ProceduralMeshSource()


class SceneWorker:
    """Renders and writes whole scenes of one run into `out`."""

    def __init__(self, cfg, out):
        self.cfg, self.out = cfg, out
        self.intrinsics = intrinsics_of(cfg)
        self.meshes = mesh_source_of(cfg)
        self.backgrounds = BackgroundSource(cfg["image"]["width"], cfg["image"]["height"],
                                            cfg["backgrounds"]["dir"])
        self._renderer = None

    @property
    def renderer(self):
        if self._renderer is None:
            from datagen.renderer import SceneRenderer  # imports pyrender / opens GL only here
            cam = self.cfg["camera"]
            self._renderer = SceneRenderer(self.cfg["image"]["width"], self.cfg["image"]["height"],
                                           self.intrinsics, cam["znear_m"], cam["zfar_m"],
                                           self.cfg["lighting"]["shading"])
        return self._renderer

    def sample(self, index):
        """The Scene of index `index` (plain data, no GL)."""
        return sample_scene(index, self.cfg, self.meshes, sample_metric_scale_m, self.backgrounds,
                            self.intrinsics.K)

    def view_outputs(self, scene):
        """Yield (passes, labels) of every view of `scene`."""
        K = self.intrinsics.K
        min_handle = self.cfg["labels"]["min_handle_pixels"]
        for passes, cam2world in zip(self.renderer.render(scene), scene.cam2world):
            yield passes, view_labels(passes, scene.objects, cam2world, K, min_handle)

    def render_scene(self, index):
        """Sample, render, label and atomically write scene `index`; returns its view count."""
        scene = self.sample(index)
        compression = self.cfg["output"]["png_compression"]
        files = (view_files(v, labels, passes["depth_m"], passes["rgb"], compression)
                 for v, (passes, labels) in enumerate(self.view_outputs(scene)))
        write_scene(self.out, scene, files)
        return len(scene.cam2world)
