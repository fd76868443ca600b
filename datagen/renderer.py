"""pyrender backend: turns a Scene into named passes per view.

Passes of a view (H x W):
- "rgb":      (H, W, 3) uint8, objects and table (4x multisampled) composited over the background
- "depth_m":  (H, W) float32 metres along the optical axis, objects and table, 0 where none
              (from the single-sampled segmentation pass, so it is exact at object edges)
- "instance": (H, W) uint8 instance id, 0 where no object (table and background)
- "handle":   (H, W) bool, pixels of parts named 'handle'
- "table":    (H, W) bool, table pixels
pyrender puts pixel centres at u + 0.5, NOCS at integers: the principal point passed to it is
shifted by +0.5 px. It uses OpenGL camera axes: the OpenCV pose is right-multiplied by
diag(1, -1, -1, 1).
"""

import os

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402
import pyrender  # noqa: E402
import trimesh  # noqa: E402

from datagen.materials import vertex_colors  # noqa: E402

GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])
_TABLE_CODE = (0, 0, 255)


def _pbr(material, texture=None):
    kwargs = dict(baseColorFactor=np.asarray(material.base_color, dtype=np.float64),
                  metallicFactor=float(material.metallic), roughnessFactor=float(material.roughness))
    if texture is not None:
        kwargs["baseColorTexture"] = pyrender.Texture(source=texture, source_channels="RGB")
    return pyrender.MetallicRoughnessMaterial(**kwargs)


def _table_primitive(size_xz, material):
    """A textured quad whose upper face is the plane y = 0 (texture tiled every 0.5 m)."""
    sx, sz = size_xz
    positions = np.array([[-sx / 2, 0, -sz / 2], [sx / 2, 0, -sz / 2], [sx / 2, 0, sz / 2],
                          [-sx / 2, 0, sz / 2]])
    uv = np.array([[0, 0], [sx, 0], [sx, sz], [0, sz]], dtype=np.float64) * 2.0
    return pyrender.Primitive(positions=positions, normals=np.tile([0.0, 1.0, 0.0], (4, 1)),
                              texcoord_0=uv, indices=np.array([[0, 2, 1], [0, 3, 2]]),
                              material=material)


class SceneRenderer:
    """Owns one offscreen GL context; renders any number of scenes at a fixed image size."""

    def __init__(self, width, height, intrinsics, znear_m=0.05, zfar_m=20.0):
        self.width, self.height = int(width), int(height)
        self.K = np.asarray(intrinsics.K)
        self.camera = pyrender.IntrinsicsCamera(
            fx=self.K[0, 0], fy=self.K[1, 1], cx=self.K[0, 2] + 0.5, cy=self.K[1, 2] + 0.5,
            znear=znear_m, zfar=zfar_m)
        self.renderer = pyrender.OffscreenRenderer(self.width, self.height)

    def close(self):
        self.renderer.delete()

    def _build(self, scene):
        gl = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 0.0], ambient_light=[scene.ambient] * 3)
        seg = {}
        table = _table_primitive(scene.table_size_m, _pbr(scene.table_material, scene.table_texture))
        seg[gl.add(pyrender.Mesh([table]))] = _TABLE_CODE
        for obj in scene.objects:
            pose = np.eye(4)
            pose[:3, :3] = obj.R_obj2world * obj.scale_m
            pose[:3, 3] = obj.t_obj2world_m
            for (name, mesh), material in zip(obj.parts, obj.materials):
                tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False,
                                     vertex_colors=vertex_colors(mesh.vertices, material))
                node = gl.add(pyrender.Mesh.from_trimesh(tm, material=_pbr(material), smooth=False),
                              pose=pose)
                seg[node] = (obj.inst_id, 255 if name == "handle" else 0, 0)
        for light in scene.lights:
            cls = pyrender.DirectionalLight if light.kind == "directional" else pyrender.PointLight
            gl.add(cls(color=np.asarray(light.color), intensity=light.intensity), pose=light.pose_world)
        cam_node = gl.add(self.camera, pose=np.eye(4))
        return gl, seg, cam_node

    def render(self, scene):
        """Yield the passes dict of every view of `scene`, in view order."""
        gl, seg, cam_node = self._build(scene)
        flags_color = pyrender.RenderFlags.RGBA
        for cam2world in scene.cam2world:
            gl.set_pose(cam_node, np.asarray(cam2world) @ GL_FROM_CV)
            rgba, _ = self.renderer.render(gl, flags=flags_color)
            codes, depth = self.renderer.render(gl, flags=pyrender.RenderFlags.SEG, seg_node_map=seg)
            alpha = rgba[:, :, 3:4].astype(np.float32) / 255.0
            # The colour pass is premultiplied by coverage (cleared to transparent black).
            rgb = rgba[:, :, :3].astype(np.float32) + (1.0 - alpha) * scene.background
            table = (codes[:, :, 2] == 255) & (depth > 0)
            yield {
                "rgb": np.clip(np.rint(rgb), 0, 255).astype(np.uint8),
                "depth_m": np.where(depth > 0, depth, 0.0).astype(np.float32),
                "instance": np.where(table | (depth <= 0), 0, codes[:, :, 0]).astype(np.uint8),
                "handle": (codes[:, :, 1] == 255) & ~table,
                "table": table,
            }
