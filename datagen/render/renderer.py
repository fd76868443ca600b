"""pyrender backend: turns a Scene into named passes per view.

Passes of a view (H x W):
- "rgba":     (H, W, 4) uint8, objects and table (4x multisampled), colour premultiplied by the
              coverage alpha (0 where nothing was drawn): datagen.render.composite puts it over a background
- "depth_m":  (H, W) float32 metres along the optical axis, objects and table, 0 where none
              (from the single-sampled segmentation pass, so it is exact at object edges)
- "instance": (H, W) uint8 instance id, 0 where no object (table and background)
- "handle":   (H, W) bool, pixels of parts named 'handle'
- "table":    (H, W) bool, table pixels (none when the scene has no table: RGB-D backgrounds)
pyrender puts pixel centres at u + 0.5, NOCS at integers: the principal point passed to it is
shifted by +0.5 px. It uses OpenGL camera axes: the OpenCV pose is right-multiplied by
diag(1, -1, -1, 1). Readback goes through datagen.render.framebuffer (no depth for the colour pass; the
segmentation pass drawn straight into the single-sampled framebuffer). Meshes are drawn in
pyrender's order with its ties (the parts of one object share a pose) broken by the order they
were added, not by memory addresses, so a view's pixels do not depend on the process.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import os
import weakref
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402
import pyrender  # noqa: E402

from datagen.render.framebuffer import FramebufferReader  # noqa: E402
from datagen.scene.materials import pattern_texture, vertex_colors, wrapped_uv  # noqa: E402
from datagen.meshes.looks import MeshLook, look_of  # noqa: E402
from datagen.scene.description import Light, Material  # noqa: E402
from datagen.render.shading import baked_colors, light_irradiance  # noqa: E402
from datagen.scene.description import Scene, SceneObject  # noqa: E402
from nocs.cameras import Intrinsics  # noqa: E402
from nocs.type_aliases import Array  # noqa: E402

if TYPE_CHECKING:
    import trimesh

GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])
_TABLE_CODE = (0, 0, 255)


def _pbr(material: Material, texture: Array | None = None) -> pyrender.MetallicRoughnessMaterial:
    kwargs = dict(baseColorFactor=np.asarray(material.base_color, dtype=np.float64),
                  metallicFactor=float(material.metallic), roughnessFactor=float(material.roughness))
    if texture is not None:
        kwargs["baseColorTexture"] = pyrender.Texture(source=texture, source_channels="RGB")
    return pyrender.MetallicRoughnessMaterial(**kwargs)


def _table_grid(size_xz: tuple[float, float], cells: int = 24) -> tuple[Array, Array, Array]:
    """Vertices (V, 3), uv (V, 2) and faces (F, 3) of the table top: a grid on y = 0 whose
    upper side faces +y; the texture repeats every 0.5 m."""
    sx, sz = size_xz
    xs, zs = np.meshgrid(np.linspace(-sx / 2, sx / 2, cells + 1), np.linspace(-sz / 2, sz / 2, cells + 1))
    vertices = np.stack([xs.ravel(), np.zeros(xs.size), zs.ravel()], axis=1)
    uv = vertices[:, [0, 2]] * 2.0
    i = np.arange(cells * (cells + 1)).reshape(cells, cells + 1)[:, :-1].ravel()
    faces = np.concatenate([np.stack([i, i + cells + 1, i + 1], 1),
                            np.stack([i + 1, i + cells + 1, i + cells + 2], 1)])
    return vertices, uv, faces


def draw_order(added: Mapping[pyrender.Node, int], gl: pyrender.Scene) -> list[pyrender.Node]:
    """The mesh nodes of pyrender Scene `gl` in pyrender's draw order (opaque ones, then
    transparent ones, each far to near by their pose's origin), ties in the order `added` ({node:
    a number growing as nodes are added}) gives: pyrender leaves ties in its node set's order, which follows memory addresses,
    and the parts of one object share one pose; where two meet at equal depth the first drawn
    wins the pixel."""
    cam = gl.get_pose(gl.main_camera_node)[:3, 3]
    return sorted(gl.mesh_nodes, key=lambda n: (bool(n.mesh.is_transparent),
                                                -np.linalg.norm(gl.get_pose(n)[:3, 3] - cam),
                                                added[n]))


class SceneRenderer:
    """Owns one offscreen GL context; renders any number of scenes at a fixed image size.

    shading: 'baked' (Lambert lighting in vertex colours, unlit anti-aliased pass: fast on CPU)
    or 'pbr' (pyrender's per-pixel metallic-roughness shader with the scene's lights). A scene's
    light_gain scales the objects' colours (baked: through their shared material's factor) or
    the lights (pbr).
    """

    _added: weakref.WeakKeyDictionary[pyrender.Node, int]
    _epoch: tuple[int, tuple] | None
    _meshes: dict[tuple, Any]

    def __init__(self, width: int, height: int, intrinsics: Intrinsics, znear_m: float = 0.05, zfar_m: float = 20.0,
                 shading: str = "baked") -> None:
        if shading not in ("baked", "pbr"):
            raise ValueError(f"lighting.shading {shading!r}: expected 'baked' or 'pbr'")
        self.width, self.height, self.shading = int(width), int(height), shading
        self.K = np.asarray(intrinsics.K)
        self.camera = pyrender.IntrinsicsCamera(
            fx=self.K[0, 0], fy=self.K[1, 1], cx=self.K[0, 2] + 0.5, cy=self.K[1, 2] + 0.5,
            znear=znear_m, zfar=zfar_m)
        self.renderer = pyrender.OffscreenRenderer(self.width, self.height)
        self.reader = FramebufferReader(self.renderer, znear_m, zfar_m)
        # node -> when _build added it (weakly: nodes go with their scene); the draw order holds
        # this mapping, not the renderer (no reference cycle: an unclosed renderer is freed, its
        # GL context with it, at once)
        self._added, self._count = weakref.WeakKeyDictionary(), itertools.count()
        self.renderer._renderer._sorted_mesh_nodes = functools.partial(draw_order, self._added)
        # One dataset scene's pyrender meshes, reused by its views (the views of an RGB-D scene
        # are separate Scenes with the same parts): keyed by part, material and the lights as the
        # object sees them, emptied when another dataset scene starts (so what is reused never
        # depends on what a worker rendered before).
        self._epoch, self._meshes = None, {}
        self._objects_material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=np.ones(4), metallicFactor=0.0, roughnessFactor=1.0)

    def close(self) -> None:
        self.renderer.delete()

    def _pbr_material(self, material: Material) -> pyrender.MetallicRoughnessMaterial:
        key = ("material", material)
        if key not in self._meshes:
            self._meshes[key] = _pbr(material)
        return self._meshes[key]

    def _pattern_texture(self, material: Material) -> Array:
        """The texture of a procedural pattern (made once per scene)."""
        key = ("pattern", material.pattern, material.base_color)
        if key not in self._meshes:
            self._meshes[key] = (None, pattern_texture(material.pattern, material.base_color))
        return self._meshes[key][1]

    def _textured_material(self, material: Material, look: MeshLook) -> pyrender.MetallicRoughnessMaterial:
        """The GL material of a part drawn with its mesh's texture: the base colour factor in the
        PBR shader; in the baked (unlit) pass the scene's light gain, as the shared material."""
        key = ("texture", id(look), material if self.shading == "pbr" else None)
        if material.pattern:  # the pattern's texture already holds the base colour
            material = dataclasses.replace(material, base_color=(1.0, 1.0, 1.0, 1.0))
        if key not in self._meshes:
            if self.shading == "pbr":
                self._meshes[key] = (look, _pbr(material, look.texture))
            else:
                self._meshes[key] = (look, pyrender.MetallicRoughnessMaterial(
                    baseColorFactor=np.ones(4), metallicFactor=0.0, roughnessFactor=1.0,
                    baseColorTexture=pyrender.Texture(source=look.texture, source_channels="RGB")))
        return self._meshes[key][1]

    def _table_mesh(self, scene: Scene) -> pyrender.Mesh:
        assert scene.table_size_m is not None and scene.table_material is not None  # _build: a table
        vertices, uv, faces = _table_grid(scene.table_size_m)
        normals = np.tile([0.0, 1.0, 0.0], (len(vertices), 1))
        irradiance = (light_irradiance(vertices, normals, scene.lights, scene.ambient)
                      if self.shading == "baked" else np.ones_like(vertices))
        material = scene.table_material
        if self.shading == "baked":
            material = Material((1.0, 1.0, 1.0, 1.0), 0.0, 1.0)
        return pyrender.Mesh([pyrender.Primitive(
            positions=vertices, normals=normals, texcoord_0=uv, indices=faces,
            color_0=baked_colors(np.ones_like(vertices), irradiance),
            material=_pbr(material, scene.table_texture))])

    def _part_mesh(self, scene: Scene, obj: SceneObject, mesh: trimesh.Trimesh, material: Material) -> pyrender.Mesh:
        """The pyrender Mesh of one object part with its vertex colours: baked lighting computed
        in the object's own (metric) frame, with the lights moved into it, so views that light
        the object alike share the Mesh and its GL buffers; the bare albedo for the PBR shader."""
        world2obj = np.eye(4)
        world2obj[:3, :3], world2obj[:3, 3] = obj.R_obj2world.T, -obj.R_obj2world.T @ obj.t_obj2world_m
        lights = tuple(Light(light.kind, light.color, light.intensity, world2obj @ light.pose_world)
                       for light in scene.lights) if self.shading == "baked" else ()
        key = (id(mesh), material, obj.scale_m, scene.ambient if lights else None,
               tuple((l.kind, l.color, l.intensity,
                      np.round(l.pose_world[:3, 2] if l.kind == "directional" else l.pose_world[:3, 3],
                               9).tobytes()) for l in lights))
        if key in self._meshes:
            return self._meshes[key][1]
        vertices = np.asarray(mesh.vertices, np.float64)
        normals = np.asarray(mesh.vertex_normals, np.float64)
        faces = np.asarray(mesh.faces)
        look = look_of(mesh) if material.from_mesh else None
        if material.pattern:  # the pattern's texture carries the colours; seam vertices copied
            source, uv, faces = wrapped_uv(vertices, faces)
            vertices, normals = vertices[source], normals[source]
            look = MeshLook(texture=self._pattern_texture(material), uv=uv)
            colours = np.ones_like(vertices)
            albedo = colours
        else:
            if look is not None and look.vertex_rgba is not None:
                colours = look.vertex_rgba[:, :3] / 255.0
            else:
                colours = vertex_colors(vertices, material)[:, :3] / 255.0
            albedo = colours * material.base_color[:3]
        irradiance = (light_irradiance(vertices * obj.scale_m, normals, lights, scene.ambient)
                      if lights else np.ones_like(albedo))
        if self.shading == "baked":
            gl_material = self._objects_material
        else:
            gl_material = self._pbr_material(material)
            albedo = colours if look is not None else albedo  # the factor multiplies in the shader
        texcoords = None
        if look is not None and look.texture is not None:  # the texture times the vertex colours
            texcoords = look.uv
            gl_material = self._textured_material(material, look)
        prim = pyrender.Primitive(
            positions=vertices, normals=normals, texcoord_0=texcoords, indices=faces,
            color_0=baked_colors(albedo, irradiance), material=gl_material)
        self._meshes[key] = (mesh, pyrender.Mesh([prim]))  # holds the part: its id stays unique
        return self._meshes[key][1]

    def _build(self, scene: Scene) -> tuple[pyrender.Scene, dict[pyrender.Node, tuple[int, int, int]], pyrender.Node]:
        if self._epoch != (scene.index, scene.seed):
            self._epoch, self._meshes = (scene.index, scene.seed), {}
        gain = float(scene.light_gain)
        gl = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 0.0], ambient_light=[scene.ambient * gain] * 3)
        self._objects_material.baseColorFactor = np.array([gain, gain, gain, 1.0])
        if self.shading == "baked":
            for key, value in self._meshes.items():
                if key[0] == "texture":
                    value[1].baseColorFactor = np.array([gain, gain, gain, 1.0])
        seg = {}
        if scene.table_size_m is not None:
            seg[gl.add(self._table_mesh(scene))] = _TABLE_CODE
        for obj in scene.objects:
            pose = np.eye(4)
            pose[:3, :3] = obj.R_obj2world * obj.scale_m
            pose[:3, 3] = obj.t_obj2world_m
            for (name, mesh), material in zip(obj.parts, obj.materials):
                node = gl.add(self._part_mesh(scene, obj, mesh, material))
                gl.set_pose(node, pose)  # sets the matrix as it is (Node(matrix=) decomposes it)
                seg[node] = (obj.inst_id, 255 if name == "handle" else 0, 0)
        if self.shading == "pbr":
            for light in scene.lights:
                cls = pyrender.DirectionalLight if light.kind == "directional" else pyrender.PointLight
                node = gl.add(cls(color=np.asarray(light.color), intensity=np.pi * light.intensity * gain))
                gl.set_pose(node, light.pose_world)
        cam_node = gl.add(self.camera)
        for node in seg:
            self._added[node] = next(self._count)
        return gl, seg, cam_node

    def render(self, scene: Scene) -> Iterator[dict[str, Array]]:
        """Yield the passes dict of every view of `scene`, in view order."""
        gl, seg, cam_node = self._build(scene)
        flags_color = pyrender.RenderFlags.RGBA
        if self.shading == "baked":
            flags_color |= pyrender.RenderFlags.FLAT
        for cam2world in scene.cam2world:
            gl.set_pose(cam_node, np.asarray(cam2world) @ GL_FROM_CV)
            self.reader.want_depth = False
            rgba, _ = self.renderer.render(gl, flags=flags_color)
            self.reader.want_depth = True
            with self.reader.single_sampled():
                codes, depth = self.renderer.render(gl, flags=pyrender.RenderFlags.SEG, seg_node_map=seg)
            drawn = depth > 0
            table = (codes[:, :, 2] == 255) & drawn
            yield {
                "rgba": rgba,
                "depth_m": depth,
                "instance": np.where(table | ~drawn, 0, codes[:, :, 0]).astype(np.uint8),
                "handle": (codes[:, :, 1] == 255) & ~table,
                "table": table,
            }
