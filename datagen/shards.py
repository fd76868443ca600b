"""Splitting a run into shards (`--shard I/N`, a Slurm array's task k of K): contiguous blocks."""

from __future__ import annotations


def shard_indices(n_scenes: int, shard: int, n_shards: int) -> list[int]:
    """Indices of shard `shard` (0-based) of `n_shards` (scenes of a render, views of a labelling):
    a contiguous block of range(n_scenes)."""
    if not 0 <= shard < n_shards:
        raise ValueError(f"shard {shard + 1}/{n_shards}: expected 1..{n_shards}")
    per = -(-n_scenes // n_shards)
    return list(range(shard * per, min(n_scenes, (shard + 1) * per)))
