"""Procedural category meshes: watertight parts in the NOCS frame, real variation, determinism."""

import numpy as np
import pytest

from datagen.meshes import (METRIC_DIAGONAL_RANGE_M, ProceduralMeshSource, procedural_mesh,
                            sample_metric_scale_m)
from datagen.meshes.laptop import OPENING_DEG, laptop_parts
from nocs.categories import CATEGORIES, by_id, by_name

SEEDS = (0, 1, 2, 3)
CLASS_IDS = [c.id for c in CATEGORIES]
REVOLVED = {"bottle": "body", "bowl": "bowl", "can": "can", "mug": "body"}


def sample(class_id, seed):
    return ProceduralMeshSource().sample(class_id, np.random.default_rng(seed))


@pytest.fixture(scope="module")
def models():
    return {(c, s): sample(c, s) for c in CLASS_IDS for s in SEEDS}


def test_source_lists_all_classes():
    assert ProceduralMeshSource().class_ids() == [1, 2, 3, 4, 5, 6]


@pytest.mark.parametrize("class_id", CLASS_IDS)
def test_parts_watertight_outward_and_named(models, class_id):
    for seed in SEEDS:
        m = models[class_id, seed]
        assert m.class_id == class_id
        assert m.model_name.startswith(f"procedural/{by_id(class_id).name}/")
        assert len(set(m.part_names)) == len(m.parts) >= 1
        for name, part in m.parts:
            assert part.is_watertight, (m.model_name, name)
            assert part.is_winding_consistent, (m.model_name, name)
            assert part.volume > 0, (m.model_name, name)
        assert len(m.mesh.vertices) == sum(len(p.vertices) for _, p in m.parts)


@pytest.mark.parametrize("class_id", CLASS_IDS)
def test_nocs_frame(models, class_id):
    for seed in SEEDS:
        m = models[class_id, seed]
        v = np.asarray(m.mesh.vertices)
        low, high = v.min(0), v.max(0)
        np.testing.assert_allclose((low + high) / 2, 0, atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(high - low), 1, atol=1e-6)
        np.testing.assert_allclose(high - low, m.extents, atol=1e-9)
        assert np.isclose(np.linalg.norm(m.extents), 1)
        assert np.isclose(low[1], -m.extents[1] / 2)  # the base plane


@pytest.mark.parametrize("class_id", CLASS_IDS)
def test_variation_between_seeds_and_determinism(models, class_id):
    extents = np.array([models[class_id, s].extents for s in SEEDS])
    assert np.min(np.ptp(extents, axis=0).max()) > 1e-3
    assert len({models[class_id, s].model_name for s in SEEDS}) == len(SEEDS)
    again = sample(class_id, SEEDS[1])
    first = models[class_id, SEEDS[1]]
    assert again.model_name == first.model_name
    for (n1, p1), (n2, p2) in zip(first.parts, again.parts):
        assert n1 == n2
        np.testing.assert_array_equal(p1.vertices, p2.vertices)
        np.testing.assert_array_equal(p1.faces, p2.faces)


def test_model_name_reproduces_the_model(models):
    m = models[6, 2]
    seed = int(m.model_name.rsplit("/", 1)[1], 16)
    np.testing.assert_array_equal(procedural_mesh(6, seed).mesh.vertices, m.mesh.vertices)


@pytest.mark.parametrize("name", sorted(REVOLVED))
def test_revolved_profiles_symmetric_about_y(models, name):
    class_id = by_name(name).id
    for seed in SEEDS:
        m = models[class_id, seed]
        part = m.part(REVOLVED[name])
        v = np.asarray(part.vertices)
        low, high = v.min(0), v.max(0)
        axis_xz = (low + high)[[0, 2]] / 2  # the mug body's axis is off the box centre (handle)
        if name != "mug":
            np.testing.assert_allclose(axis_xz, 0, atol=1e-9)
        d = v[:, [0, 2]] - axis_xz
        radius = np.linalg.norm(d, axis=1)
        off_axis = radius > 1e-9  # poles excluded
        assert len(np.unique(np.round(v[:, 1], 9))) >= 24
        # every (height, radius) ring is a full circle of evenly spaced azimuths
        keys = np.round(np.stack([v[:, 1], radius], 1)[off_axis], 8)
        azimuth = np.arctan2(d[off_axis, 1], d[off_axis, 0])
        _, ring_of, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        assert len(set(counts)) == 1 and counts[0] >= 32, (m.model_name, set(counts))
        for ring in range(len(counts)):
            steps = np.diff(np.sort(azimuth[ring_of.ravel() == ring]))
            np.testing.assert_allclose(steps, 2 * np.pi / counts[0], atol=1e-6)


def test_mug_handle_on_plus_x(models):
    for seed in SEEDS:
        m = models[6, seed]
        body, handle = m.part("body"), m.part("handle")
        assert handle.vertices[:, 0].max() > body.vertices[:, 0].max() + 0.02
        assert handle.vertices[:, 0].min() > body.vertices[:, 0].min() + 0.3 * m.extents[0]
        assert abs(handle.centroid[2]) < 1e-6  # in the x-y plane
        assert handle.vertices[:, 1].max() < body.vertices[:, 1].max()  # below the rim
        assert np.isclose(body.vertices[:, 1].min(), -m.extents[1] / 2)


def _screen_opening_deg(parts):
    """Angle in degrees between the keyboard direction (+z) and the screen's rise (its main y-z axis)."""
    yz = np.asarray(dict(parts)["screen"].vertices)[:, 1:]
    _, _, vt = np.linalg.svd(yz - yz.mean(0), full_matrices=False)
    rise = vt[0] if vt[0][0] > 0 else -vt[0]
    return np.degrees(np.arctan2(rise[0], rise[1]))


def test_laptop_opening_in_range_and_screen_at_back():
    rng = np.random.default_rng(7)
    for opening in (90.0, 112.0, 135.0):
        measured = _screen_opening_deg(laptop_parts(np.random.default_rng(1), opening_deg=opening))
        assert abs(measured - opening) < 0.5
    for seed in SEEDS:
        parts = laptop_parts(np.random.default_rng(seed))
        assert OPENING_DEG[0] - 0.5 <= _screen_opening_deg(parts) <= OPENING_DEG[1] + 0.5
    for seed in SEEDS:
        m = sample(5, int(rng.integers(1000)))
        base, screen = m.part("base"), m.part("screen")
        assert screen.centroid[2] < base.centroid[2]  # hinge at -z, keyboard toward +z
        assert screen.vertices[:, 1].max() > base.vertices[:, 1].max() + 0.2
        assert np.isclose(base.vertices[:, 1].min(), -m.extents[1] / 2, atol=1e-3)


def test_camera_lens_along_plus_z(models):
    for seed in SEEDS:
        m = models[3, seed]
        body, lens = m.part("body"), m.part("lens")
        assert lens.vertices[:, 2].max() > body.vertices[:, 2].max() + 0.02
        assert {"body", "lens", "button"} <= set(m.part_names)
        assert m.part("button").vertices[:, 1].max() > body.vertices[:, 1].max()


@pytest.mark.parametrize("class_id", CLASS_IDS)
def test_metric_scale_in_range(class_id):
    rng = np.random.default_rng(class_id)
    low, high = METRIC_DIAGONAL_RANGE_M[by_name(CATEGORIES[class_id - 1].name).name]
    s = np.array([sample_metric_scale_m(class_id, rng) for _ in range(200)])
    assert np.all((s >= low) & (s <= high))
    assert np.ptp(s) > 0.5 * (high - low)
    assert 0.05 < low < high < 1.0


def test_mug_handle_ends_hidden_in_the_wall(models):
    """No handle vertex lies in the mug's cavity (inside the inner wall, above the floor)."""
    for seed in SEEDS:
        m = models[6, seed]
        body, handle = m.part("body"), m.part("handle")
        bv = np.asarray(body.vertices)
        axis_xz = (bv.min(0) + bv.max(0))[[0, 2]] / 2
        body_r = np.linalg.norm(bv[:, [0, 2]] - axis_xz, axis=1)
        rows = np.round(bv[:, 1], 9)
        ys, inner = [], []
        for y in np.unique(rows):
            radii = np.unique(np.round(body_r[(rows == y) & (body_r > 1e-9)], 9))
            if len(radii) == 2 and y < bv[:, 1].max() - 0.03:  # wall rows below the rim: inner, outer
                ys.append(y)
                inner.append(radii[0])
        hv = np.asarray(handle.vertices)
        in_rows = (hv[:, 1] > min(ys)) & (hv[:, 1] < max(ys))
        hr = np.linalg.norm(hv[in_rows][:, [0, 2]] - axis_xz, axis=1)
        assert np.all(hr > np.interp(hv[in_rows, 1], ys, inner)), m.model_name
