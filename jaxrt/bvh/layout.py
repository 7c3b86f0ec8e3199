"""Threaded (stackless) traversal layout, one node ordering per ray-direction octant.

A threaded BVH stores the tree in depth-first preorder, so the first child of node
``i`` is ``i + 1`` (the *hit link*), and gives every node a *miss link*: the node that
follows its whole subtree in preorder.  A ray walks the array with one integer of
state: on a box hit it descends to ``i + 1``, on a miss (or after a leaf) it jumps to
the miss link; ``-1`` ends the walk.  No per-ray stack.

The price of statelessness is a fixed child order.  We store eight orderings, one per
octant of ray direction signs: for a node split along axis ``a``, rays with a
positive ``d[a]`` meet the left (smaller-coordinate) child first.  Near-to-far order
lets closest-hit traversal shrink ``t_max`` early and cull more.

Node row (8 x 32 bits, one gather per visit)::

    [0:3] lo xyz (float32)   [3:6] hi xyz (float32)
    [6]   miss link (int32 bits): global row index, -1 = end of walk
    [7]   leaf (int32 bits): prim_start * 16 + prim_count; 0 for an internal node

Rows of octant ``o`` occupy ``[o * M, (o + 1) * M)``; links are global row indices,
so the walk never needs to know its octant after starting at row ``o * M``.
Octant bit ``k`` is set when ``d[k] < 0``.
"""

from __future__ import annotations

import numpy as np

from jaxrt.bvh.build import BuildBVH

N_OCTANTS = 8
LEAF_COUNT_BITS = 4


def _subtree_sizes(bvh: BuildBVH) -> np.ndarray:
    size = np.ones(bvh.n_nodes, dtype=np.int64)
    ls = bvh.level_starts
    # Children always live in a later level, so bottom-up over levels is enough.
    for lvl in range(len(ls) - 2, -1, -1):
        ids = np.arange(ls[lvl], ls[lvl + 1])
        ids = ids[bvh.left[ids] >= 0]
        size[ids] = 1 + size[bvh.left[ids]] + size[bvh.right[ids]]
    return size


def preorder(bvh: BuildBVH, octant: int, size: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Preorder position and miss link (local indices, -1 = end) of every build node
    for one octant's child order."""
    if size is None:
        size = _subtree_sizes(bvh)
    m = bvh.n_nodes
    pre = np.zeros(m, dtype=np.int64)
    ls = bvh.level_starts
    for lvl in range(len(ls) - 1):
        ids = np.arange(ls[lvl], ls[lvl + 1])
        ids = ids[bvh.left[ids] >= 0]
        if ids.size == 0:
            continue
        negative = (octant >> bvh.axis[ids]) & 1
        first = np.where(negative == 1, bvh.right[ids], bvh.left[ids])
        second = np.where(negative == 1, bvh.left[ids], bvh.right[ids])
        pre[first] = pre[ids] + 1
        pre[second] = pre[ids] + 1 + size[first]
    miss = pre + size
    miss = np.where(miss >= m, -1, miss)
    return pre, miss


def threaded_nodes(bvh: BuildBVH) -> np.ndarray:
    """All eight octant orderings as one (8 * M, 8) float32 array (see module doc)."""
    m = bvh.n_nodes
    size = _subtree_sizes(bvh)
    leaf_word = np.where(
        bvh.left < 0, bvh.prim_start * (1 << LEAF_COUNT_BITS) + bvh.prim_count, 0
    )
    # The walk steps through a leaf by adding 2**LEAF_COUNT_BITS - 1 to its word.
    if leaf_word.max() >= 2**31 - (1 << LEAF_COUNT_BITS):
        raise ValueError("too many primitives for the packed leaf word")
    rows = np.zeros((N_OCTANTS * m, 8), dtype=np.float32)
    ints = rows.view(np.int32)
    for o in range(N_OCTANTS):
        pre, miss = preorder(bvh, o, size)
        r = o * m + pre
        rows[r, 0:3] = bvh.lo
        rows[r, 3:6] = bvh.hi
        ints[r, 6] = np.where(miss < 0, -1, o * m + miss).astype(np.int32)
        ints[r, 7] = leaf_word.astype(np.int32)
    return rows


def leaf_triangles(triangles: np.ndarray, bvh: BuildBVH) -> np.ndarray:
    """Triangles in leaf order as (N, 9) float32 rows v0 v1 v2, one gather per test."""
    t = np.asarray(triangles, dtype=np.float32)[bvh.prim_order]
    return np.ascontiguousarray(t.reshape(-1, 9))
