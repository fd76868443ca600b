"""Instances of a batch as flat pixel lists: the common input of voting and aggregation."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch


@dataclass
class Instances:
    """M instances over a batch of B images of H x W pixels.

    labels (B, H, W) int64: 0 = none, i + 1 = instance i (numbered over the whole batch, sorted by
    image); batch_index (M,) image of each instance; class_ids (M,) 1..K; areas (M,) pixels;
    pixel_index (P,) flat indices into B*H*W of all instance pixels, grouped by instance in order;
    pixel_instance (P,) the instance of each; offsets (M,) start of each group in pixel_index;
    pixel_rows (P,) or None: where each pixel sits in the raster-ordered foreground list of the
    class map the instances were broken from (break_masks sets it; class_compression's per-pixel
    tables of that class map are in that order).
    """

    labels: torch.Tensor
    batch_index: torch.Tensor
    class_ids: torch.Tensor
    areas: torch.Tensor
    pixel_index: torch.Tensor
    pixel_instance: torch.Tensor
    offsets: torch.Tensor
    pixel_rows: torch.Tensor | None = None

    @property
    def count(self) -> int:
        return int(self.class_ids.numel())

    def pixel_uv(self) -> torch.Tensor:
        """(P, 2) float (u, v) pixel coordinates of pixel_index."""
        W = self.labels.shape[-1]
        rem = self.pixel_index % (self.labels.shape[-2] * W)
        return torch.stack([rem % W, rem // W], dim=1).float()

    def gather(self, values: torch.Tensor, pixels: torch.Tensor | None = None) -> torch.Tensor:
        """Values at the instance pixels -> (P, n).

        values: a (B, n, H, W) map, or an (N, n) / (N,) per-pixel table at the sorted flat
        indices `pixels` (N,) that include every instance pixel (class compression's "pixels");
        pixels=None uses pixel_rows (instances broken from the same class map as the table).
        """
        if values.ndim == 4:
            B, n, H, W = values.shape
            return values.permute(0, 2, 3, 1).reshape(B * H * W, n)[self.pixel_index]
        rows = self.pixel_rows if pixels is None else torch.searchsorted(pixels, self.pixel_index)
        if rows is None:
            raise ValueError("a per-pixel table needs its `pixels` for these instances")
        vals = values.index_select(0, rows)
        return vals[:, None] if vals.ndim == 1 else vals


def instances_from_pixels(shape: Sequence[int], pixel_index: torch.Tensor, pixel_instance: torch.Tensor,
                          class_ids: torch.Tensor, device: torch.device | str,
                          pixel_rows: torch.Tensor | None = None) -> Instances:
    """Build Instances from pixels with instance numbers 0..M-1 (any order) and their classes.

    shape (B, H, W); pixel_index (P,) flat indices; pixel_instance (P,) int64; class_ids (M,);
    pixel_rows (P,) optional (see Instances).
    """
    B, H, W = shape
    M = int(class_ids.numel())
    order = torch.argsort(pixel_instance, stable=True)
    pixel_index, pixel_instance = pixel_index[order], pixel_instance[order]
    if pixel_rows is not None:
        pixel_rows = pixel_rows[order]
    areas = torch.bincount(pixel_instance, minlength=M)
    offsets = torch.cumsum(areas, 0) - areas
    labels = torch.zeros(B * H * W, dtype=torch.int64, device=device)
    labels.scatter_(0, pixel_index, pixel_instance + 1)
    batch_index = torch.zeros(M, dtype=torch.int64, device=device)
    batch_index.scatter_(0, pixel_instance, pixel_index // (H * W))
    return Instances(labels.view(B, H, W), batch_index, class_ids.to(device).long(), areas,
                     pixel_index, pixel_instance, offsets, pixel_rows)


def instances_from_map(instance_map: torch.Tensor, class_map: torch.Tensor) -> Instances:
    """Instances from given per-image instance maps (e.g. ground truth, for training).

    instance_map (B, H, W) int64: 0 = none, j > 0 = instance j of that image (ids need not be
    consecutive); class_map (B, H, W) int64: the class of each pixel (the class of an instance is
    read at its first pixel). Instances are numbered by image, then by id.
    """
    B, H, W = instance_map.shape
    flat = instance_map.reshape(-1)
    pix = torch.nonzero(flat > 0).squeeze(1)
    key = (pix // (H * W)) * (int(flat.max().item()) + 1 if pix.numel() else 1) + flat[pix]
    uniq, inverse = torch.unique(key, return_inverse=True)
    first = torch.full((uniq.numel(),), pix.numel(), dtype=torch.int64, device=pix.device)
    first.scatter_reduce_(0, inverse, torch.arange(pix.numel(), device=pix.device), "amin")
    class_ids = class_map.reshape(-1)[pix[first]] if uniq.numel() else first
    return instances_from_pixels((B, H, W), pix, inverse, class_ids, instance_map.device)
