"""Mask breaking: batched 4-connected components of each class's mask, on the tensor's device.

Algorithm (no compiled code, works on CPU and CUDA alike): the foreground pixels become a graph
whose edges join 4-neighbours of the same class; each pixel holds a parent label (initially
itself); every round hooks, for each edge whose endpoints still have different roots, the larger
root onto the smaller one (scatter-min), then pointer-jumps (L = L[L]) until every tree is a star.
Edges whose endpoints share a root are dropped for good. Rounds grow with log(component size)
for compact blobs.
"""

import torch

from fastposecnn.postprocess.instances import instances_from_pixels


def _edges(class_map):
    """(B, H, W) classes -> flat index pairs (u, v) of 4-adjacent same-class foreground pixels."""
    B, H, W = class_map.shape
    cm = class_map
    same_h = (cm[:, :, 1:] == cm[:, :, :-1]) & (cm[:, :, 1:] > 0)
    b, y, x = torch.nonzero(same_h, as_tuple=True)
    left = (b * H + y) * W + x
    same_v = (cm[:, 1:, :] == cm[:, :-1, :]) & (cm[:, 1:, :] > 0)
    b, y, x = torch.nonzero(same_v, as_tuple=True)
    top = (b * H + y) * W + x
    return torch.cat([left, top]), torch.cat([left + 1, top + W])


def connected_components(class_map):
    """(B, H, W) int64 classes (0 = background) -> (pixels (N,) flat indices of the foreground in
    raster order, component (N,) int64 0..n-1 numbered in raster order of first pixels, n).

    Two pixels share a component iff a 4-connected path of pixels of their (same) class joins them.
    """
    flat = class_map.reshape(-1)
    pix = torch.nonzero(flat > 0).squeeze(1)
    n = pix.numel()
    device = class_map.device
    if n == 0:
        return pix, pix.clone(), 0
    compact = torch.full_like(flat, -1)
    compact[pix] = torch.arange(n, device=device)
    u, v = _edges(class_map)
    u, v = compact[u], compact[v]
    L = torch.arange(n, device=device)
    while u.numel():
        lu, lv = L[u], L[v]
        diff = lu != lv
        if not bool(diff.any()):
            break
        u, v, lu, lv = u[diff], v[diff], lu[diff], lv[diff]
        L.scatter_reduce_(0, torch.maximum(lu, lv), torch.minimum(lu, lv), "amin")
        while True:
            jumped = L[L]
            if torch.equal(jumped, L):
                break
            L = jumped
    roots, comp = torch.unique(L, return_inverse=True)
    return pix, comp, int(roots.numel())


def break_masks(class_map, min_area=64):
    """Class map -> Instances (fastposecnn.postprocess.instances): one instance per 4-connected
    component of one class with at least `min_area` pixels, numbered over the batch in raster order.

    class_map (B, H, W) int64 0..K.
    """
    B, H, W = class_map.shape
    pix, comp, n = connected_components(class_map)
    device = class_map.device
    areas = torch.bincount(comp, minlength=n)
    keep = areas >= min_area
    new_id = torch.cumsum(keep.long(), 0) - 1
    first = torch.full((n,), pix.numel(), dtype=torch.int64, device=device)
    if n:
        first.scatter_reduce_(0, comp, torch.arange(pix.numel(), device=device), "amin")
    class_ids = class_map.reshape(-1)[pix[first[keep]]] if n else comp
    sel = keep[comp] if n else comp.bool()
    return instances_from_pixels((B, H, W), pix[sel], new_id[comp[sel]], class_ids, device)
