"""Mask breaking: batched 4-connected components of each class's mask, on the tensor's device.

Algorithm (no compiled code, works on CPU and CUDA alike): each foreground pixel holds a parent
label, initially the first pixel of its horizontal run of same-class pixels (a running max, so
horizontal adjacency is solved at once); vertical same-class neighbours are the graph's edges.
Every round hooks, for each edge whose endpoints still have different roots, the larger root
onto the smaller one (scatter-min), then pointer-jumps (L = L[L]) until every tree is a star;
edges whose endpoints share a root are dropped for good. Labels only decrease and stay inside
their component, so the loop ends with one root per component.
"""

from __future__ import annotations

import torch

from fastposecnn.postprocess.instances import Instances, instances_from_pixels


def connected_components(class_map: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, int]:
    """(B, H, W) int64 classes (0 = background) -> (pixels (N,) flat indices of the foreground in
    raster order, component (N,) int64 0..n-1 numbered in raster order of first pixels, n).

    Two pixels share a component iff a 4-connected path of pixels of their (same) class joins them.
    """
    B, H, W = class_map.shape
    cm = class_map
    fg = cm > 0
    flat_fg = fg.reshape(-1)
    pixels = torch.nonzero(flat_fg).squeeze(1)
    n = pixels.numel()
    device = cm.device
    if n == 0:
        return pixels, pixels.clone(), 0
    # compact id of every foreground pixel (its rank in raster order)
    cid = (torch.cumsum(flat_fg, 0) - 1).view(B, H, W)
    # horizontal runs: a pixel continues its left neighbour's run when both share a class;
    # consecutive foreground pixels of a run have consecutive ids, so each pixel's initial
    # label is the id of its run's first pixel (a running maximum over run starts)
    same_h = torch.zeros_like(fg)
    same_h[:, :, 1:] = (cm[:, :, 1:] == cm[:, :, :-1]) & fg[:, :, 1:]
    starts = ~same_h.reshape(-1)[pixels]
    idx = torch.arange(n, device=device)
    L = torch.cummax(torch.where(starts, idx, torch.zeros_like(idx)), 0).values
    # vertical edges join runs; hook roots along them until every edge has one root
    same_v = (cm[:, 1:, :] == cm[:, :-1, :]) & fg[:, 1:, :]
    u = cid[:, :-1, :][same_v]
    v = cid[:, 1:, :][same_v]
    while u.numel():
        lu, lv = L.index_select(0, u), L.index_select(0, v)
        keep = torch.nonzero(lu != lv).squeeze(1)
        if keep.numel() == 0:
            break
        u, v = u.index_select(0, keep), v.index_select(0, keep)
        lu, lv = lu.index_select(0, keep), lv.index_select(0, keep)
        L.scatter_reduce_(0, torch.maximum(lu, lv), torch.minimum(lu, lv), "amin")
        while True:
            jumped = L.index_select(0, L)
            if torch.equal(jumped, L):
                break
            L = jumped
    is_root = L == idx
    rank = torch.cumsum(is_root, 0) - 1          # roots in raster order -> 0..n-1
    return pixels, rank.index_select(0, L), int(is_root.sum())


def break_masks(class_map: torch.Tensor, min_area: int = 64) -> Instances:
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
    rows = torch.nonzero(keep.index_select(0, comp)).squeeze(1) if n else comp
    return instances_from_pixels((B, H, W), pix.index_select(0, rows),
                                 new_id.index_select(0, comp.index_select(0, rows)), class_ids,
                                 device, rows)
