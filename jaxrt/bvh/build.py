"""Binned-SAH BVH construction on the host, in numpy.

The tree is built top-down one *level* at a time: every open node of a level is
binned, scored and partitioned together with segment-wise numpy operations, so the
Python overhead is per level (a few dozen), not per node (hundreds of thousands).
That is what makes a 1M-triangle build take seconds rather than minutes.

The result is a plain binary tree in breadth-first order (:class:`BuildBVH`); the
traversal layout (threaded, one ordering per ray-direction octant) is derived from it
in :mod:`jaxrt.bvh.layout`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

# SAH constants live here, in one place.  Costs are relative to one ray/triangle test.
# Nodes with more than `leaf_size` primitives are always split, so every leaf holds at
# most `leaf_size` triangles and the traversal can bound its leaf loop statically.
DEFAULT_LEAF_SIZE = 4
DEFAULT_BINS = 16


@dataclasses.dataclass(frozen=True)
class BuildBVH:
    """A binary BVH in breadth-first order, as built.

    Node ``i`` has bounds ``lo[i], hi[i]``.  An internal node has children
    ``left[i], right[i]`` (``-1`` for a leaf) and was split along ``axis[i]``, the
    left child holding the smaller centroids.  A leaf holds the primitives
    ``prim_order[prim_start[i] : prim_start[i] + prim_count[i]]``.

    Arrays: ``lo, hi`` (M, 3) float32; ``left, right, axis, prim_start, prim_count`` (M,)
    int64; ``prim_order`` (N,) int64, a permutation of the input triangles;
    ``level_starts``: the first node index of each breadth-first level (L + 1,),
    used to process levels bottom-up without recursion.
    """

    lo: np.ndarray
    hi: np.ndarray
    left: np.ndarray
    right: np.ndarray
    axis: np.ndarray
    prim_start: np.ndarray
    prim_count: np.ndarray
    prim_order: np.ndarray
    level_starts: np.ndarray
    leaf_size: int

    @property
    def n_nodes(self) -> int:
        return int(self.lo.shape[0])

    @property
    def depth(self) -> int:
        return int(self.level_starts.shape[0] - 1)


def _segment_ids(counts: np.ndarray) -> np.ndarray:
    return np.repeat(np.arange(counts.shape[0]), counts)


def _box_area(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Surface area of boxes (..., 3); empty boxes (lo > hi) have area 0."""
    d = np.maximum(hi - lo, 0.0)
    d = np.where(np.isfinite(d), d, 0.0)
    return 2.0 * (d[..., 0] * d[..., 1] + d[..., 1] * d[..., 2] + d[..., 2] * d[..., 0])


def build_bvh(
    triangles: np.ndarray, *, leaf_size: int = DEFAULT_LEAF_SIZE, bins: int = DEFAULT_BINS
) -> BuildBVH:
    """Build a binned-SAH BVH over triangles.

    **Arguments:**

    - `triangles`: (N, 3, 3) vertex positions, N >= 1.
    - `leaf_size`: the most triangles a leaf may hold (1..15).
    - `bins`: SAH bins per axis.

    **Returns:** a :class:`BuildBVH`.
    """
    # Round to float32 first: the traversal tests float32 triangles against float32
    # boxes, and rounding is monotonic, so boxes computed from the rounded vertices
    # bound them exactly.
    tris = np.asarray(triangles, dtype=np.float32).astype(np.float64)
    if tris.ndim != 3 or tris.shape[1:] != (3, 3) or tris.shape[0] == 0:
        raise ValueError(f"expected triangles of shape (N>=1, 3, 3), got {tris.shape}")
    if not 1 <= leaf_size <= 15:
        raise ValueError(f"leaf_size must be in 1..15 (it is packed in 4 bits), got {leaf_size}")
    n = tris.shape[0]
    prim_lo = tris.min(axis=1)
    prim_hi = tris.max(axis=1)
    centroid = 0.5 * (prim_lo + prim_hi)

    max_nodes = 2 * n  # a binary tree over n leaves-or-fewer has at most 2n - 1 nodes
    lo = np.empty((max_nodes, 3))
    hi = np.empty((max_nodes, 3))
    left = np.full(max_nodes, -1, dtype=np.int64)
    right = np.full(max_nodes, -1, dtype=np.int64)
    axis = np.zeros(max_nodes, dtype=np.int64)
    prim_start = np.zeros(max_nodes, dtype=np.int64)
    prim_count = np.zeros(max_nodes, dtype=np.int64)
    order = np.arange(n, dtype=np.int64)
    level_starts = [0]

    # Open nodes of the current level: ids, and the range of `order` each owns.
    open_ids = np.array([0], dtype=np.int64)
    open_start = np.array([0], dtype=np.int64)
    open_count = np.array([n], dtype=np.int64)
    n_nodes = 1

    while open_ids.size:
        seg = _segment_ids(open_count)
        offsets = np.concatenate([[0], np.cumsum(open_count)[:-1]])
        pos = open_start[seg] + (np.arange(seg.shape[0]) - offsets[seg])
        prims = order[pos]
        plo, phi, pc = prim_lo[prims], prim_hi[prims], centroid[prims]

        lo[open_ids] = np.minimum.reduceat(plo, offsets, axis=0)
        hi[open_ids] = np.maximum.reduceat(phi, offsets, axis=0)
        prim_start[open_ids] = open_start
        prim_count[open_ids] = open_count

        split = open_count > leaf_size
        if not split.any():
            break
        # Work only on the primitives of nodes that split.
        split_seg = split[seg]
        s_local = np.cumsum(split) - 1  # open index -> index among splitting nodes
        seg_s = s_local[seg[split_seg]]
        n_split = int(split.sum())
        ids_s = open_ids[split]
        start_s = open_start[split]
        count_s = open_count[split]
        prims_s = prims[split_seg]
        pos_s = pos[split_seg]
        pc_s, plo_s, phi_s = pc[split_seg], plo[split_seg], phi[split_seg]
        offsets_s = np.concatenate([[0], np.cumsum(count_s)[:-1]])

        cmin = np.minimum.reduceat(pc_s, offsets_s, axis=0)
        cmax = np.maximum.reduceat(pc_s, offsets_s, axis=0)
        extent = cmax - cmin
        scale = np.where(extent > 0, bins / np.where(extent > 0, extent, 1.0), 0.0)
        b = ((pc_s - cmin[seg_s]) * scale[seg_s]).astype(np.int64)
        np.clip(b, 0, bins - 1, out=b)

        best_cost = np.full(n_split, np.inf)
        best_axis = np.zeros(n_split, dtype=np.int64)
        best_bin = np.zeros(n_split, dtype=np.int64)
        for a in range(3):
            key = seg_s * bins + b[:, a]
            cnt = np.bincount(key, minlength=n_split * bins).reshape(n_split, bins)
            blo = np.full((n_split * bins, 3), np.inf)
            bhi = np.full((n_split * bins, 3), -np.inf)
            for c in range(3):
                col_lo = np.full(n_split * bins, np.inf)
                col_hi = np.full(n_split * bins, -np.inf)
                np.minimum.at(col_lo, key, plo_s[:, c])
                np.maximum.at(col_hi, key, phi_s[:, c])
                blo[:, c], bhi[:, c] = col_lo, col_hi
            blo = blo.reshape(n_split, bins, 3)
            bhi = bhi.reshape(n_split, bins, 3)
            # Split k puts bins [0, k] left and [k+1, bins) right, k in 0..bins-2.
            l_lo = np.minimum.accumulate(blo, axis=1)[:, :-1]
            l_hi = np.maximum.accumulate(bhi, axis=1)[:, :-1]
            r_lo = np.minimum.accumulate(blo[:, ::-1], axis=1)[:, ::-1][:, 1:]
            r_hi = np.maximum.accumulate(bhi[:, ::-1], axis=1)[:, ::-1][:, 1:]
            l_cnt = np.cumsum(cnt, axis=1)[:, :-1]
            r_cnt = count_s[:, None] - l_cnt
            cost = _box_area(l_lo, l_hi) * l_cnt + _box_area(r_lo, r_hi) * r_cnt
            cost = np.where((l_cnt > 0) & (r_cnt > 0), cost, np.inf)
            k = np.argmin(cost, axis=1)
            c_best = cost[np.arange(n_split), k]
            better = c_best < best_cost
            best_cost = np.where(better, c_best, best_cost)
            best_axis = np.where(better, a, best_axis)
            best_bin = np.where(better, k, best_bin)

        # Right side by SAH bin; where no SAH split exists (all centroids coincide),
        # fall back to splitting the range in half.
        go_right = b[np.arange(b.shape[0]), best_axis[seg_s]] > best_bin[seg_s]
        median = ~np.isfinite(best_cost)
        if median.any():
            rank = np.arange(seg_s.shape[0]) - offsets_s[seg_s]
            half = count_s // 2
            go_right = np.where(median[seg_s], rank >= half[seg_s], go_right)
        n_right = np.bincount(seg_s, weights=go_right, minlength=n_split).astype(np.int64)
        n_left = count_s - n_right

        # Stable partition of each range: lefts first, then rights.
        is_left = ~go_right
        cum_left = np.cumsum(is_left) - is_left
        cum_right = np.cumsum(go_right) - go_right
        left_before = cum_left - cum_left[offsets_s][seg_s]
        right_before = cum_right - cum_right[offsets_s][seg_s]
        new_pos = start_s[seg_s] + np.where(is_left, left_before, n_left[seg_s] + right_before)
        order[new_pos] = prims_s
        del pos_s

        child = n_nodes + 2 * np.arange(n_split)
        left[ids_s] = child
        right[ids_s] = child + 1
        axis[ids_s] = np.where(median, np.argmax(extent, axis=1), best_axis)
        level_starts.append(n_nodes)
        n_nodes += 2 * n_split

        open_ids = np.stack([child, child + 1], axis=1).reshape(-1)
        open_start = np.stack([start_s, start_s + n_left], axis=1).reshape(-1)
        open_count = np.stack([n_left, n_right], axis=1).reshape(-1)

    level_starts.append(n_nodes)
    internal = left[:n_nodes] >= 0
    prim_count_out = np.where(internal, 0, prim_count[:n_nodes])
    return BuildBVH(
        lo=lo[:n_nodes].astype(np.float32),
        hi=hi[:n_nodes].astype(np.float32),
        left=left[:n_nodes],
        right=right[:n_nodes],
        axis=axis[:n_nodes],
        prim_start=prim_start[:n_nodes],
        prim_count=prim_count_out,
        prim_order=order,
        level_starts=np.asarray(level_starts, dtype=np.int64),
        leaf_size=leaf_size,
    )


def sah_cost(bvh: BuildBVH, *, node_cost: float = 1.0, triangle_cost: float = 1.0) -> float:
    """The SAH cost of a built tree relative to its root area (a quality measure)."""
    area = _box_area(bvh.lo.astype(np.float64), bvh.hi.astype(np.float64))
    internal = bvh.left >= 0
    root = max(area[0], 1e-300)
    return float(
        (node_cost * area[internal].sum() + triangle_cost * (area * bvh.prim_count)[~internal].sum())
        / root
    )
