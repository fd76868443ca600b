"""A depth sensor's errors on the written depth (`output.depth_noise`, off by default).

The "kinect" model (a structured-light sensor, Kinect v1 class), pure numpy, in this order:
1. axial noise, Gaussian with sigma_z(z, theta) = 0.0012 + 0.0019 (z - 0.4)^2
   + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2 metres (Nguyen, Izadi, Lovell, "Modeling Kinect
   sensor noise for improved 3D reconstruction and tracking", 3DIMPVT 2012, eq. 6; z metres, theta
   the angle between the surface normal and the viewing ray);
2. holes at grazing angles: theta above 80 deg (the same study: beyond ~70 deg the noise grows
   without bound and the sensor returns nothing);
3. edges: pixels beside a depth jump above 5 cm are dropped with probability 0.5, else mixed
   (a random blend of the two sides' depths, the flying pixels of Nguyen et al. and of
   Haider et al., "What can we learn from depth camera sensor noise?", Sensors 2022);
4. dark surfaces (luminance below 25 / 255) dropped with probability 0.7 (too little IR return;
   Haider et al.), and 1 % of the pixels dropped at random;
5. quantisation in disparity, as a stereo/structured-light sensor measures: d = f b / z rounded
   to 1/8 px with b = 0.075 m (Kinect v1's baseline; Khoshelham & Elberink, Sensors 2012).
`where` restricts the changes to some pixels (the synthetic objects of an RGB-D composite: the
real frame's depth is already a sensor's). Holes are 0.
"""

from __future__ import annotations

import numpy as np

from nocs.type_aliases import Array

KINECT = {
    "sigma_base_m": 0.0012, "sigma_quad_m": 0.0019, "sigma_min_z_m": 0.4, "sigma_angle_m": 0.0001,
    "grazing_hole_deg": 80.0, "edge_jump_m": 0.05, "edge_dropout": 0.5, "dark_luminance": 25.0,
    "dark_dropout": 0.7, "random_dropout": 0.01, "disparity_step_px": 0.125, "baseline_m": 0.075,
}
MODELS = {"kinect": KINECT}


def viewing_angles(depth_m: Array, K: Array) -> Array:
    """(H, W) angle (radians) between each pixel's surface normal (from the back-projected depth's
    central differences; the border takes its inner neighbour's) and its viewing ray; pi/2 where
    the depth or a neighbour is a hole."""
    H, W = depth_m.shape
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    z = depth_m.astype(np.float64)
    p = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], -1)
    du = np.zeros_like(p)
    dv = np.zeros_like(p)
    du[:, 1:-1] = p[:, 2:] - p[:, :-2]
    dv[1:-1] = p[2:] - p[:-2]
    n = np.cross(du, dv)
    norm = np.linalg.norm(n, axis=-1) * np.linalg.norm(p, axis=-1)
    cos = np.abs(np.sum(n * p, -1)) / np.where(norm > 0, norm, 1)
    angle = np.arccos(np.clip(cos, 0, 1))
    bad = (z <= 0) | (norm <= 0)
    bad[:, 1:-1] |= (z[:, 2:] <= 0) | (z[:, :-2] <= 0)
    bad[1:-1] |= (z[2:] <= 0) | (z[:-2] <= 0)
    angle = np.where(bad, np.pi / 2, angle)[1:-1, 1:-1]
    return np.pad(angle, 1, mode="edge") if min(H, W) > 2 else np.full((H, W), np.pi / 2)


def sensor_depth(depth_m: Array, rgb: Array, K: Array, rng: np.random.Generator, model: str = "kinect",
                 where: Array | None = None) -> Array:
    """(H, W) float metres (0 = none) as the sensor `model` (MODELS) would measure them.

    rgb (H, W, 3) uint8 (the view's colour, for dark surfaces); K (3, 3) intrinsics; rng a
    numpy Generator (the scene's); where: (H, W) bool of the pixels to change (None: all)
    -> new (H, W) float32 metres, 0 = hole."""
    prm = MODELS[model]
    z = depth_m.astype(np.float64)
    where = np.ones(z.shape, bool) if where is None else where
    valid = (z > 0) & where
    theta = np.minimum(viewing_angles(z, K), np.pi / 2 - 1e-3)
    sigma = (prm["sigma_base_m"] + prm["sigma_quad_m"] * (np.maximum(z, prm["sigma_min_z_m"]) - prm["sigma_min_z_m"]) ** 2
             + prm["sigma_angle_m"] / np.sqrt(np.maximum(z, 1e-3)) * theta ** 2 / (np.pi / 2 - theta) ** 2)
    out = z + rng.standard_normal(z.shape) * sigma
    # edges: a jump to a 4-neighbour; mixed pixels take a blend of the two sides
    far = np.zeros_like(z)
    for axis, shift in ((0, 1), (0, -1), (1, 1), (1, -1)):
        other = np.roll(z, shift, axis)
        curvature = np.abs(other + np.roll(z, -shift, axis) - 2 * z)   # a slope has none
        jump = (np.abs(other - z) > prm["edge_jump_m"]) & (curvature > prm["edge_jump_m"])
        far = np.where(jump & (far == 0), other, far)
    edge = valid & (far > 0)
    drop_edge = edge & (rng.random(z.shape) < prm["edge_dropout"])
    blend = rng.random(z.shape)
    out = np.where(edge & ~drop_edge, blend * z + (1 - blend) * far, out)
    luminance = rgb.astype(np.float64) @ np.array([0.299, 0.587, 0.114])
    grazing = ~edge & (theta > np.deg2rad(prm["grazing_hole_deg"]) - 1e-9)   # a jump is no slope
    holes = (drop_edge | grazing
             | ((luminance < prm["dark_luminance"]) & (rng.random(z.shape) < prm["dark_dropout"]))
             | (rng.random(z.shape) < prm["random_dropout"]) | (out <= 0))
    fb = K[0, 0] * prm["baseline_m"]
    step = prm["disparity_step_px"]
    quantised = fb / np.maximum(np.round(fb / np.maximum(out, 1e-6) / step) * step, step)
    result = np.where(valid, np.where(holes, 0.0, quantised), z)
    return result.astype(np.float32)
