"""Dense boolean grid model of a SampleSpaceTree, for the tree tests (brute force)."""

from __future__ import annotations

import numpy as np

from shrink_sampler import SampleSpaceTree


class DenseModel:
    """removed[k0, ..., k_{d-1}] is True for a removed voxel."""

    def __init__(self, tree: SampleSpaceTree) -> None:
        self.tree = tree
        self.n = 1 << tree.depth
        self.removed = np.zeros((self.n,) * tree.d, dtype=bool)
        grids = np.meshgrid(*[np.arange(self.n)] * tree.d, indexing="ij")
        self.keys = np.stack(grids, axis=-1).reshape(-1, tree.d)  # C order of the grid

    def voxel_mask_inside_box(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Voxels entirely inside the closed box, wrapping on periodic axes (voxel units)."""
        t = self.tree
        per_axis = []
        k = np.arange(self.n)
        for a in range(t.d):
            u_lo = (lo[a] - t.low[a]) / t.voxel_size[a]
            u_hi = (hi[a] - t.low[a]) / t.voxel_size[a]
            if t.periodic[a]:
                if u_hi < u_lo:
                    u_hi += self.n * np.ceil((u_lo - u_hi) / self.n)
                if u_hi - u_lo >= self.n:
                    per_axis.append(np.ones(self.n, dtype=bool))
                    continue
                # k inside if [k, k+1] + m*n lies in [u_lo, u_hi] for some integer m.
                ok = np.zeros(self.n, dtype=bool)
                for m in range(-3, 4):
                    ok |= (k + m * self.n >= u_lo) & (k + 1 + m * self.n <= u_hi)
                per_axis.append(ok)
            else:
                per_axis.append((k >= u_lo) & (k + 1 <= u_hi))
        mask = per_axis[0]
        for ok in per_axis[1:]:
            mask = mask[..., None] & ok
        return mask

    def voxel_mask_region(self, region) -> np.ndarray:
        lo, hi = self.tree.voxel_bounds(self.keys)
        return region.contains(lo, hi).reshape(self.removed.shape)

    def apply(self, mask: np.ndarray, carve: bool) -> int:
        before = int(self.removed.sum())
        if carve:
            self.removed |= mask
        else:
            self.removed &= ~mask
        return abs(int(self.removed.sum()) - before)

    def expected_node_count(self) -> int:
        """1 (the root) + blocks at levels 1..depth-1 that are neither all free nor all removed."""
        t = self.tree
        count = 1
        for level in range(1, t.depth):
            side = 1 << (t.depth - level)
            blocks = self.n // side
            shape = []
            for _ in range(t.d):
                shape += [blocks, side]
            sums = self.removed.reshape(shape).sum(axis=tuple(range(1, 2 * t.d, 2)))
            count += int(((sums > 0) & (sums < side ** t.d)).sum())
        return count

    def check(self, rng: np.random.Generator | None = None) -> None:
        """Tree agrees with the grid: invariants, counts, pruning, is_free everywhere."""
        t = self.tree
        t.check_invariants()
        removed = int(self.removed.sum())
        assert t.removed_voxels == removed
        assert t.free_voxels == self.removed.size - removed
        assert np.isclose(t.free_volume, (self.removed.size - removed) * np.prod(t.voxel_size))
        assert t.node_count == self.expected_node_count()
        free_flags = t.is_free_voxel(self.keys)
        assert np.array_equal(free_flags, ~self.removed.reshape(-1))
        centres = t.low + (self.keys + 0.5) * t.voxel_size
        assert np.array_equal(t.is_free(centres), ~self.removed.reshape(-1))
        if rng is not None:
            pts = t.low + rng.random((200, t.d)) * (t.high - t.low)
            keys = np.minimum(np.floor((pts - t.low) / t.voxel_size).astype(int), self.n - 1)
            assert np.array_equal(t.is_free(pts), ~self.removed[tuple(keys.T)])
