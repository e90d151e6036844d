"""Array sum tree: O(log n) priority updates and prefix-sum look-ups for prioritized replay."""

from __future__ import annotations

import numpy as np

from tendtree.skills.errors import ConfigError


class SumTree:
    """Binary sum tree over ``capacity`` non-negative leaf values, stored in one flat array.

    Node 1 is the root, node ``i`` has children ``2i`` and ``2i + 1``, and leaf ``j`` lives at
    node ``size + j``. The leaf count is rounded up to a power of two (the padding leaves stay 0)
    so that every leaf sits at the same depth and the leaves are in index order from left to
    right: :meth:`find` is then the exact inverse of the cumulative sum over leaf indices.

    Parents are recomputed from their children rather than adjusted by deltas, so rounding
    errors do not accumulate over many updates.

    Args:
        capacity: number of usable leaves, any positive integer.
    """

    def __init__(self, capacity: int) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
            raise ConfigError(f"sum tree capacity must be a positive integer, got {capacity!r}")
        self._capacity = capacity
        self._size = 1 << max(0, (capacity - 1).bit_length())  # leaves incl. padding
        self._depth = self._size.bit_length() - 1  # levels below the root
        self._tree = np.zeros(2 * self._size, dtype=np.float64)  # node 0 unused
        self._children = self._tree.reshape(-1, 2)  # row i: the children 2i, 2i + 1 of node i

    @property
    def capacity(self) -> int:
        """Number of usable leaves."""
        return self._capacity

    @property
    def total(self) -> float:
        """Sum of all leaf values."""
        return float(self._tree[1])

    def __getitem__(self, indices: int | np.ndarray) -> float | np.ndarray:
        """Leaf value(s) at ``indices``."""
        idx = self._check_indices(indices)
        values = self._tree[self._size + idx]
        return float(values) if np.ndim(indices) == 0 else values.copy()

    def values(self) -> np.ndarray:
        """All ``capacity`` leaf values, a copy (capacity,)."""
        return self._tree[self._size : self._size + self._capacity].copy()

    def update(self, indices: int | np.ndarray, values: float | np.ndarray) -> None:
        """Set leaves ``indices`` to ``values`` and refresh their ancestors.

        With repeated indices the last value wins (numpy fancy assignment).

        Args:
            indices: leaf index or array of leaf indices in ``[0, capacity)``.
            values: non-negative finite value(s), broadcast against ``indices``.
        """
        idx = np.atleast_1d(self._check_indices(indices))
        vals = np.broadcast_to(np.asarray(values, dtype=np.float64), idx.shape)
        if not np.all(np.isfinite(vals)) or np.any(vals < 0):
            raise ValueError(f"sum tree values must be finite and >= 0, got {vals}")
        tree = self._tree
        if idx.size == 1:  # the common add(): scalar arithmetic beats numpy call overhead
            node = self._size + int(idx[0])
            tree[node] = float(vals[0])
            while node > 1:
                node //= 2
                tree[node] = tree[2 * node] + tree[2 * node + 1]
            return
        nodes = self._size + idx
        tree[nodes] = vals
        children = self._children
        # One vectorised pass per level (all leaves share a depth). A parent reached twice is
        # written twice with the same sum of its children, so duplicates need no np.unique.
        for _ in range(self._depth):
            nodes >>= 1  # a new array above: halved in place
            pair = children[nodes]  # (n, 2): one gather for both children
            tree[nodes] = pair[:, 0] + pair[:, 1]

    def find(self, prefix: float | np.ndarray) -> int | np.ndarray:
        """Leaf index ``j`` with ``cumsum[j-1] <= prefix < cumsum[j]`` (vectorised over prefix).

        A prefix at or beyond :attr:`total` (rounding) returns the last leaf with a positive value,
        never a zero-valued padding leaf, so proportional sampling can use ``u * total`` safely.

        Args:
            prefix: prefix mass(es) in ``[0, total)``.

        Returns:
            Leaf index, or an int64 array of them with the shape of ``prefix``.
        """
        if self.total <= 0.0:
            raise ValueError("cannot search an empty sum tree (total is 0)")
        # a flat copy: reduced in place below
        mass = np.array(prefix, dtype=np.float64, ndmin=1).reshape(-1)
        nodes = np.ones(mass.shape, dtype=np.int64)
        children = self._children
        for _ in range(self._depth):
            pair = children[nodes]  # (n, 2): the left and right child of each node
            left_mass = pair[:, 0]
            # Go right only if the mass lies beyond the left subtree AND the right subtree holds
            # something; otherwise a rounding excess would walk into zero-valued leaves.
            go_right = (mass >= left_mass) & (pair[:, 1] > 0.0)
            np.subtract(mass, left_mass, out=mass, where=go_right)
            nodes = 2 * nodes + go_right  # the right child is the left one + 1
        leaves = nodes - self._size
        return int(leaves[0]) if np.ndim(prefix) == 0 else leaves.reshape(np.shape(prefix))

    def _check_indices(self, indices: int | np.ndarray) -> np.ndarray:
        idx = np.asarray(indices)
        if not np.issubdtype(idx.dtype, np.integer):
            raise TypeError(f"sum tree indices must be integers, got dtype {idx.dtype}")
        if idx.size and (idx.min() < 0 or idx.max() >= self._capacity):
            raise IndexError(f"sum tree index out of range [0, {self._capacity}): {indices}")
        return idx.astype(np.int64)
