import numpy as np
import torch

from fastposecnn.postprocess import (break_masks, least_squares_centroid, make_generator,
                                     vote_centroids)
from fastposecnn.postprocess.voting import count_inliers


def _field(H, W, blobs, rng, outlier_fraction=0.0, noise_deg=0.0):
    """class map (1, H, W) and xy field (1, 2, H, W) pointing at each blob's given centre."""
    cm = np.zeros((1, H, W), np.int64)
    xy = np.zeros((1, 2, H, W), np.float32)
    vv, uu = np.mgrid[0:H, 0:W]
    for (y0, y1, x0, x1, cls, centre) in blobs:
        cm[0, y0:y1, x0:x1] = cls
        d = np.stack([centre[0] - uu, centre[1] - vv]).astype(np.float64)
        ang = np.arctan2(d[1], d[0]) + np.deg2rad(noise_deg) * rng.standard_normal((H, W))
        out = rng.random((H, W)) < outlier_fraction
        ang[out] = rng.uniform(-np.pi, np.pi, out.sum())
        sel = np.zeros((H, W), bool)
        sel[y0:y1, x0:x1] = True
        xy[0, 0][sel] = np.cos(ang)[sel]
        xy[0, 1][sel] = np.sin(ang)[sel]
    return torch.from_numpy(cm), torch.from_numpy(xy)


def test_vectors_pointing_at_known_centres_with_outliers():
    rng = np.random.default_rng(0)
    centres = [(20.3, 15.7), (70.0, 30.0), (40.0, 70.0)]  # the second lies outside its blob
    blobs = [(5, 30, 5, 35, 1, centres[0]), (10, 40, 40, 60, 2, centres[1]),
             (55, 85, 20, 60, 3, centres[2])]
    cm, xy = _field(90, 100, blobs, rng, outlier_fraction=0.3, noise_deg=0.3)
    inst = break_masks(cm, 10)
    out = vote_centroids(xy, inst, 128, 256, 0.99, make_generator("cpu", 0))
    assert np.allclose(out["centroids"].numpy(), centres, atol=0.3)
    frac = out["inlier_fraction"].numpy()
    assert np.all(frac > 0.6) and np.all(frac < 0.8)   # the 30% outliers are out


def test_batched_voting_equals_per_instance_results():
    rng = np.random.default_rng(1)
    blobs = [(5, 30, 5, 35, 1, (12.0, 18.0)), (40, 70, 50, 90, 4, (60.0, 52.0))]
    cm, xy = _field(80, 100, blobs, rng, outlier_fraction=0.2)
    both = vote_centroids(xy, break_masks(cm, 10), 128, 256, 0.99, make_generator("cpu", 3))
    for i, b in enumerate(blobs):
        one_cm = cm.clone()
        one_cm[cm != b[4]] = 0
        single = vote_centroids(xy, break_masks(one_cm, 10), 128, 256, 0.99, make_generator("cpu", 4))
        assert np.allclose(both["centroids"][i].numpy(), single["centroids"][0].numpy(), atol=1e-3)


def test_least_squares_matches_numpy_and_is_differentiable():
    rng = np.random.default_rng(2)
    p = torch.tensor(rng.uniform(0, 50, (40, 2)), dtype=torch.float64)
    ang = torch.tensor(rng.uniform(-np.pi, np.pi, 40), dtype=torch.float64, requires_grad=True)
    d = torch.stack([torch.cos(ang), torch.sin(ang)], 1)
    w = torch.tensor(rng.uniform(0.5, 1.0, 40))
    inst = torch.tensor([0] * 25 + [1] * 15)
    c, ok = least_squares_centroid(p, d, w, inst, 2)
    assert ok.all()
    for g, sl in ((0, slice(0, 25)), (1, slice(25, 40))):
        dn = d.detach().numpy()[sl]
        n = np.stack([-dn[:, 1], dn[:, 0]], 1) * np.sqrt(w.numpy()[sl])[:, None]
        rhs = (n * p.numpy()[sl]).sum(1)
        ref = np.linalg.lstsq(n, rhs, rcond=None)[0]
        assert np.allclose(c[g].detach().numpy(), ref)
    c.sum().backward()
    assert ang.grad is not None and torch.isfinite(ang.grad).all() and ang.grad.abs().sum() > 0


def test_parallel_vectors_fall_back_to_a_hypothesis_without_nan():
    cm = torch.zeros(1, 20, 20, dtype=torch.int64)
    cm[0, 5:15, 5:15] = 2
    xy = torch.zeros(1, 2, 20, 20)
    xy[0, 0] = 1.0       # all vectors parallel: no intersection anywhere
    out = vote_centroids(xy, break_masks(cm, 1), 16, 16, 0.99, make_generator("cpu", 0))
    assert torch.isfinite(out["centroids"]).all()


def test_voted_centroids_are_differentiable_in_the_vector_field():
    rng = np.random.default_rng(5)
    cm, xy = _field(40, 40, [(5, 30, 5, 30, 2, (17.0, 20.0))], rng, noise_deg=2.0)
    xy = xy.clone().requires_grad_(True)
    out = vote_centroids(xy, break_masks(cm, 10), 64, 128, 0.99, make_generator("cpu", 0))
    out["centroids"].sum().backward()
    assert xy.grad is not None and xy.grad.abs().sum() > 0
    assert xy.grad[0, :, 0, 0].abs().sum() == 0            # background pixels get no gradient


def test_a_voter_pointing_away_from_a_hypothesis_is_no_vote():
    # hypotheses at (10, 0) and (-10, 0); voters at the origin pointing +x, -x, and +x rotated
    # 5 degrees (cos 0.996 >= 0.99) and 10 degrees (cos 0.985 < 0.99)
    hyp = torch.tensor([[[10.0, 0.0], [-10.0, 0.0]]])
    ang = np.deg2rad([0.0, 180.0, 5.0, 10.0])
    d = torch.tensor(np.stack([np.cos(ang), np.sin(ang)], 1)[None], dtype=torch.float32)
    p = torch.zeros(1, 4, 2)
    assert count_inliers(hyp, p, d, 0.99).tolist() == [[2, 1]]


def test_pixels_pointing_away_from_a_point_neither_elect_it_nor_count_as_its_inliers():
    # 60 % of the blob's pixels point away from A (their lines all pass through A), 40 % at B:
    # only the 40 % vote, so B is the centroid and the inlier fraction is 0.4.
    H, W, A, B = 40, 40, np.array([20.0, 20.0]), np.array([30.0, 5.0])
    vv, uu = np.mgrid[0:H, 0:W]
    pix = np.stack([uu, vv], -1).astype(np.float64)
    towards_b = np.random.default_rng(0).random((H, W)) < 0.4
    d = np.where(towards_b[..., None], B - pix, pix - A)
    d /= np.linalg.norm(d, axis=-1, keepdims=True).clip(1e-9)
    d[20, 20] = (1.0, 0.0)                                  # the pixel at A itself
    cm = torch.full((1, H, W), 2, dtype=torch.int64)
    xy = torch.from_numpy(d.transpose(2, 0, 1)[None].astype(np.float32))
    out = vote_centroids(xy, break_masks(cm, 10), 128, 256, 0.99, make_generator("cpu", 0))
    assert np.allclose(out["centroids"][0].numpy(), B, atol=0.05)
    assert abs(out["inlier_fraction"][0].item() - towards_b.mean()) < 0.01
