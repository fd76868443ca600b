"""Splitting a run into shards (`--shard I/N`, a Slurm array's task k of K): contiguous blocks."""


def shard_indices(n_scenes, shard, n_shards):
    """Indices of shard `shard` (0-based) of `n_shards` (scenes of a render, views of a labelling):
    a contiguous block of range(n_scenes)."""
    if not 0 <= shard < n_shards:
        raise ValueError(f"shard {shard + 1}/{n_shards}: expected 1..{n_shards}")
    per = -(-n_scenes // n_shards)
    return list(range(shard * per, min(n_scenes, (shard + 1) * per)))
