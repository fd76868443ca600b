"""Hough voting for each instance's projected centroid, all instances of a batch at once.

Each pixel p of an instance carries a unit vector d_p towards the centroid. Hypotheses are the
intersections of the lines of random pixel pairs; a pixel votes for hypothesis h when the cosine
between d_p and (h - p) is >= cos_threshold; the best hypothesis of each instance is refined by
least squares over all its inlier pixels: c = argmin sum_p |n_p . (c - p)|^2 with n_p normal to
d_p, i.e. (sum (I - d d^T)) c = sum (I - d d^T) p. The refinement is differentiable in the vectors.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from fastposecnn.postprocess.instances import Instances

_TINY = 1e-6


def _cross(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _uniforms(instances: Instances, widths: Sequence[int],
              generator: torch.Generator | Sequence[torch.Generator] | None) -> list[torch.Tensor]:
    """Uniform [0, 1) draws, one (M, n) tensor per n in `widths`, drawn in that order: from one
    generator for the whole batch, or, with a list of B generators, the rows of image b's
    instances from generator[b] (so an image's draws do not depend on the batch it is in)."""
    M, device = instances.count, instances.offsets.device
    if not isinstance(generator, (list, tuple)):
        return [torch.rand(M, n, generator=generator, device=device) for n in widths]
    counts = torch.bincount(instances.batch_index, minlength=len(generator)).tolist()
    per_image = [[torch.rand(c, n, generator=g, device=device) for n in widths]
                 for g, c in zip(generator, counts)]
    return [torch.cat([draws[k] for draws in per_image]) for k in range(len(widths))]


def _sample(offsets: torch.Tensor, areas: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
    """(M,) group starts and sizes, (M, n) uniforms -> (M, n) random indices into the grouped
    pixel list."""
    return offsets[:, None] + torch.minimum((r * areas[:, None]).long(), areas[:, None] - 1)


def intersect(p_a: torch.Tensor, d_a: torch.Tensor, p_b: torch.Tensor,
              d_b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Intersections of lines p_a + s d_a and p_b + t d_b, (..., 2) each -> ((..., 2), valid (...))."""
    den = _cross(d_a, d_b)
    valid = den.abs() > _TINY
    s = _cross(p_b - p_a, d_b) / torch.where(valid, den, torch.ones_like(den))
    return p_a + s[..., None] * d_a, valid


def count_inliers(hyp: torch.Tensor, p: torch.Tensor, d: torch.Tensor, cos_threshold: float) -> torch.Tensor:
    """Inlier counts: hyp (M, Hn, 2), voters p, d (M, V, 2) -> (M, Hn) int64.

    Voter v supports h when d.(h - p) >= cos_threshold |h - p|, evaluated without the
    (M, Hn, V, 2) difference tensor: d.(h - p) = d.h - d.p and |h - p|^2 = |h|^2 - 2 h.p + |p|^2
    are batched matrix products.
    """
    dot = torch.bmm(hyp, d.transpose(1, 2)) - (d * p).sum(-1)[:, None, :]          # (M, Hn, V)
    sq = ((hyp * hyp).sum(-1)[:, :, None] - 2 * torch.bmm(hyp, p.transpose(1, 2))
          + (p * p).sum(-1)[:, None, :])
    ok = (dot > 0) & (dot * dot >= (cos_threshold * cos_threshold) * sq)
    return ok.sum(-1)


def _supports(h: torch.Tensor, p: torch.Tensor, d: torch.Tensor, cos_threshold: float) -> torch.Tensor:
    """(P,) bool: pixel direction d (P, 2) points within the cosine threshold at h (P, 2) from p."""
    tx, ty = h[:, 0] - p[:, 0], h[:, 1] - p[:, 1]
    dot = tx * d[:, 0] + ty * d[:, 1]
    return (dot > 0) & (dot * dot >= (cos_threshold * cos_threshold) * (tx * tx + ty * ty))


def least_squares_centroid(p: torch.Tensor, d: torch.Tensor, weight: torch.Tensor, instance: torch.Tensor,
                           count: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Point closest to the weighted lines of each group.

    p, d (P, 2) points and unit directions; weight (P,) >= 0; instance (P,) group 0..count-1 ->
    ((count, 2) centroids, (count,) bool solvable: det of the 2x2 normal matrix > 1e-6 * weight).
    """
    dx, dy = d[:, 0], d[:, 1]
    a = 1 - dx * dx
    b = -dx * dy
    c = 1 - dy * dy
    rows = torch.stack([a, b, c, a * p[:, 0] + b * p[:, 1], b * p[:, 0] + c * p[:, 1], torch.ones_like(a)],
                       dim=1) * weight[:, None]
    acc = torch.zeros(count, 6, dtype=p.dtype, device=p.device).index_add(0, instance, rows)
    A, B, Cc, r0, r1, wsum = acc.unbind(1)
    det = A * Cc - B * B
    ok = det > 1e-6 * wsum.clamp(min=1) ** 2
    safe = torch.where(ok, det, torch.ones_like(det))
    cu = (Cc * r0 - B * r1) / safe
    cv = (A * r1 - B * r0) / safe
    return torch.stack([cu, cv], dim=1), ok


def vote_centroids(xy: torch.Tensor, instances: Instances, num_hypotheses: int = 128, num_voters: int = 256,
                   cos_threshold: float = 0.99,
                   generator: torch.Generator | Sequence[torch.Generator] | None = None,
                   pixels: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Projected centroid of every instance by RANSAC voting + least-squares refinement.

    xy: unit vectors (du, dv) towards the centroid, a (B, 2, H, W) map, or an (N, 2) table at
    the sorted flat pixel indices `pixels` (class compression's "xy" and "pixels"; pixels=None
    for instances that break_masks made from the same class map);
    instances: fastposecnn.postprocess.instances.Instances. num_hypotheses pairs and num_voters
    voting pixels are drawn per instance (with replacement) from `generator`: a torch.Generator
    on xy's device for the batch (None = torch's default), or a list of one per image.
    Returns dict: centroids (M, 2) (u, v) pixels (differentiable in xy), inlier_fraction (M,)
    of the instance's pixels that agree with the best hypothesis.
    """
    M = instances.count
    device = xy.device
    if M == 0:
        z = torch.zeros(0, 2, dtype=xy.dtype, device=device)
        return {"centroids": z, "inlier_fraction": z[:, 0]}
    p_all = instances.pixel_uv().to(xy.dtype)
    d_all = instances.gather(xy, pixels)
    off, areas = instances.offsets, instances.areas
    with torch.no_grad():
        r_a, r_b, r_v = _uniforms(instances, (num_hypotheses, num_hypotheses, num_voters), generator)
        ia, ib, iv = _sample(off, areas, r_a), _sample(off, areas, r_b), _sample(off, areas, r_v)
        hyp, valid = intersect(p_all[ia], d_all[ia], p_all[ib], d_all[ib])   # (M, Hn, 2)
        # centred on each instance's voters (float32 precision); a centroid farther than twice
        # the image size from its pixels is not a hypothesis
        p_v = p_all[iv]
        centre = p_v.mean(dim=1, keepdim=True)
        hyp_c = hyp - centre
        valid &= hyp_c.norm(dim=-1) < 2.0 * max(instances.labels.shape[-2:])
        votes = count_inliers(hyp_c, p_v - centre, d_all[iv], cos_threshold)
        votes = torch.where(valid, votes, torch.full_like(votes, -1))
        best = hyp[torch.arange(M, device=device), votes.argmax(dim=1)]          # (M, 2)
        best = torch.where(valid.any(dim=1)[:, None], best, centre[:, 0])   # none: mean pixel
        inlier = _supports(best.index_select(0, instances.pixel_instance), p_all, d_all,
                           cos_threshold)
    w = inlier.to(xy.dtype)
    origin = best.index_select(0, instances.pixel_instance)       # solve relative to the winner
    cent, ok = least_squares_centroid(p_all - origin, d_all, w, instances.pixel_instance, M)
    cent = torch.where(ok[:, None], cent + best, best)
    n_in = torch.zeros(M, dtype=xy.dtype, device=device).index_add(0, instances.pixel_instance, w)
    return {"centroids": cent, "inlier_fraction": n_in / areas.clamp(min=1).to(xy.dtype)}
