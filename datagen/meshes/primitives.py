"""Watertight mesh primitives built from numpy arrays: revolved profiles, swept tubes, rounded boxes.

Every function returns a `trimesh.Trimesh` that is watertight with outward normals (positive
volume). Units are whatever the caller uses; the category generators normalise afterwards.
"""

from __future__ import annotations

import numpy as np
import trimesh

from nocs.type_aliases import Array, ArrayLike


def signed_volume(vertices: ArrayLike, faces: ArrayLike) -> float:
    """Signed volume of a closed triangle mesh: positive when the faces wind outward."""
    tri = np.asarray(vertices, dtype=float)[np.asarray(faces)]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6)


def _outward(vertices: Array, faces: Array) -> trimesh.Trimesh:
    """Trimesh of (V, 3) vertices and (F, 3) faces, winding flipped if the volume is negative."""
    if signed_volume(vertices, faces) < 0:
        faces = faces[:, ::-1]
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def _ring_band_faces(first: int, second: int, sections: int) -> Array:
    """(2 * sections, 3) triangles joining two rings of `sections` vertices starting at the given indices."""
    j = np.arange(sections)
    a, b = first + j, first + (j + 1) % sections
    c, d = second + (j + 1) % sections, second + j
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def _fan_faces(pole: int, ring: int, sections: int, reverse: bool = False) -> Array:
    """(sections, 3) triangles joining a pole vertex to a ring."""
    j = np.arange(sections)
    faces = np.stack([np.full(sections, pole), ring + (j + 1) % sections, ring + j], 1)
    return faces[:, ::-1] if reverse else faces


def revolve_profile(profile_ry: ArrayLike, sections: int = 64) -> trimesh.Trimesh:
    """Closed surface of revolution about +y.

    profile_ry: (n, 2) points (radius, y) of a simple open polyline whose first and last points lie
    on the axis (radius 0) and whose inner points have radius > 0; n >= 3.
    sections: vertices per ring. Returns a watertight Trimesh; every vertex of ring k has radius
    profile_ry[k, 0] about the y axis.
    """
    profile_ry = np.asarray(profile_ry, dtype=float)
    if profile_ry.ndim != 2 or profile_ry.shape[0] < 3 or profile_ry.shape[1] != 2:
        raise ValueError(f"profile must be (n >= 3, 2), got {profile_ry.shape}")
    if profile_ry[0, 0] != 0 or profile_ry[-1, 0] != 0 or np.any(profile_ry[1:-1, 0] <= 0):
        raise ValueError("profile must start and end on the axis with positive radii between")
    inner = profile_ry[1:-1]
    theta = np.arange(sections) * (2 * np.pi / sections)
    rings = np.stack([
        inner[:, :1] * np.cos(theta)[None],
        np.repeat(inner[:, 1:2], sections, axis=1),
        inner[:, :1] * np.sin(theta)[None],
    ], axis=-1).reshape(-1, 3)
    n_rings = len(inner)
    top = 1 + n_rings * sections
    vertices = np.concatenate([[[0.0, profile_ry[0, 1], 0.0]], rings, [[0.0, profile_ry[-1, 1], 0.0]]])
    faces = [_fan_faces(0, 1, sections)]
    for k in range(n_rings - 1):
        faces.append(_ring_band_faces(1 + k * sections, 1 + (k + 1) * sections, sections))
    faces.append(_fan_faces(top, 1 + (n_rings - 1) * sections, sections, reverse=True))
    return _outward(vertices, np.concatenate(faces))


def sweep_tube(path_xyz: ArrayLike, radius_in_plane: float, radius_out_of_plane: float, plane_normal: ArrayLike,
               sections: int = 20) -> trimesh.Trimesh:
    """Closed tube of elliptical cross-section along a planar path, with flat end caps.

    path_xyz: (n, 3) points of a smooth path in the plane with normal `plane_normal` (3,), n >= 2.
    radius_in_plane / radius_out_of_plane: semi-axes of the cross-section in and across that plane.
    Returns a watertight Trimesh.
    """
    path_xyz = np.asarray(path_xyz, dtype=float)
    binormal = np.asarray(plane_normal, dtype=float)
    binormal = binormal / np.linalg.norm(binormal)
    tangent = np.gradient(path_xyz, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.cross(binormal[None], tangent)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    phi = np.arange(sections) * (2 * np.pi / sections)
    rings = (path_xyz[:, None]
             + radius_in_plane * np.cos(phi)[None, :, None] * normal[:, None]
             + radius_out_of_plane * np.sin(phi)[None, :, None] * binormal[None, None])
    n = len(path_xyz)
    vertices = np.concatenate([rings.reshape(-1, 3), path_xyz[[0, -1]]])
    faces = [_ring_band_faces(k * sections, (k + 1) * sections, sections) for k in range(n - 1)]
    faces.append(_fan_faces(n * sections, 0, sections))
    faces.append(_fan_faces(n * sections + 1, (n - 1) * sections, sections, reverse=True))
    return _outward(vertices, np.concatenate(faces))


def rounded_box(extents: ArrayLike, radius: float, max_edge: float | None = None,
                corner_subdivisions: int = 1) -> trimesh.Trimesh:
    """Box of the given (3,) extents centred at the origin with rounded (or, coarse, bevelled) edges.

    radius: corner radius (0 < radius < min(extents) / 2). corner_subdivisions: 0 gives a bevel,
    1-2 a rounding. max_edge: if given, faces are split until every edge is shorter, so that flat
    faces carry vertices for per-vertex colour. Returns a watertight convex Trimesh.
    """
    extents = np.asarray(extents, dtype=float)
    if not 0 < radius < extents.min() / 2:
        raise ValueError(f"corner radius {radius} must lie in (0, {extents.min() / 2})")
    sphere = trimesh.creation.icosphere(subdivisions=corner_subdivisions).vertices * radius
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    corners = signs * (extents / 2 - radius)
    hull = trimesh.convex.convex_hull((corners[:, None] + sphere[None]).reshape(-1, 3))
    if max_edge is None:
        return hull
    vertices, faces = trimesh.remesh.subdivide_to_size(hull.vertices, hull.faces, max_edge)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)  # splitting keeps the winding


def smoothstep(x: ArrayLike) -> Array:
    """C1 step from 0 (x <= 0) to 1 (x >= 1), elementwise."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def rim_arc(r_outer: float, r_inner: float, y: float, points: int = 7) -> Array:
    """(points, 2) half circle (radius, y) over a rim from the outer wall to the inner wall at height y."""
    centre, half = (r_outer + r_inner) / 2, (r_outer - r_inner) / 2
    angle = np.linspace(0, np.pi, points + 2)[1:-1]
    return np.stack([centre + half * np.cos(angle), y + half * np.sin(angle)], 1)


def hollow_profile(outer_ry: ArrayLike, wall: float, bottom: float, rim_points: int = 7) -> Array:
    """(n, 2) revolve profile of an open vessel from its outer wall curve.

    outer_ry: (m, 2) outer wall (radius, y) from the base (y = 0) up to the rim, y increasing.
    wall: horizontal wall thickness; bottom: floor thickness (inner floor at y = bottom).
    The profile runs axis -> outer wall -> rounded rim -> inner wall -> inner floor -> axis.
    """
    outer_ry = np.asarray(outer_ry, dtype=float)
    top_y = outer_ry[-1, 1]
    keep = outer_ry[:, 1] >= bottom
    inner = outer_ry[keep][::-1].copy()
    inner[:, 0] -= wall
    if np.any(inner[:, 0] <= 0):
        raise ValueError("wall thicker than the vessel's radius")
    floor_y = np.array([[inner[-1, 0], bottom]]) if inner[-1, 1] > bottom else np.empty((0, 2))
    rim = rim_arc(outer_ry[-1, 0], outer_ry[-1, 0] - wall, top_y, rim_points)
    return np.concatenate([[[0.0, outer_ry[0, 1]]], outer_ry, rim, inner, floor_y, [[0.0, bottom]]])
