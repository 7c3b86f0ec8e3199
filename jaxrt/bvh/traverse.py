"""Stackless BVH traversal over ray batches, under jit.

Why the shape of this loop: a masked loop over the whole batch runs as long as its
slowest ray (about ten times the mean number of steps), and every lane waits.  Here a
fixed number of *slots* (a few thousand rays in flight) walk the threaded BVH
(:mod:`jaxrt.bvh.layout`) one node or one triangle per step; every few steps the
slots whose ray finished write their result and take the next ray from the batch, so
the vector width stays full until the batch runs dry.  All shapes are static.

Per step each slot does up to two things, chosen by its own state:

- *triangle*: test the next queued triangle of the leaf it entered;
- *node*: test the box of the current row; on a hit of an internal node descend to
  the next row, on a hit of a leaf queue the leaf's triangles (as the waiting leaf,
  if triangles of another are still queued), otherwise jump to the miss link.  A
  slot with a leaf waiting skips this until its current leaf is done.  A visit that
  queued no leaf is followed by a second one in the same step
  (:data:`DEFAULT_NODE_VISITS`).

Doing both in one step, rather than one or the other, cuts the refills of a query.

When the batch runs dry, slots finish one by one while a step of k slots costs
about the same however few still walk, so once no ray is queued and the walking
rays fit into fewer slots, they move (in order, with all their state) into a
narrower set of slots and walk on there (:data:`DEFAULT_TAIL_SLOTS`); the answers
are bit-identical, at the price of a second copy of the step in the program.

Each test in a step is one kernel with one output (the triangle test's distance,
the box visit's next row and entered leaf as two rows of one array), and a slot's
leaves are two packed leaf words instead of four indices, because XLA:CPU emits a
kernel per output of a fused computation.  The barycentrics, which only the nearest
hit needs, are computed once per ray after the walk.

The measurements behind each of these choices are in experiments/results/bvh.md
("Walk design").

Closest-hit traversal keeps the nearest hit and culls boxes farther than it;
occlusion stops a ray at its first hit.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxrt.bvh.build import DEFAULT_BINS, DEFAULT_LEAF_SIZE, build_bvh
from jaxrt.bvh.layout import LEAF_COUNT_BITS, leaf_triangles, threaded_nodes
from jaxrt.bvh.triangle import ShearedRay, barycentrics, hit_distance, permuted_triangles, shear_ray
from jaxrt.vecmath import component_any, component_max, component_min
from jaxrt.xla.compaction import in_order
from jaxrt.xla.upload import to_device

DEFAULT_SLOTS = 1024
DEFAULT_STEPS_PER_REFILL = 8
# Slot counts of the walk's tail phases, falling (see `_traverse`); () turns them off.
DEFAULT_TAIL_SLOTS = (128,)
# Node visits a slot may make per step (see the module docstring).
DEFAULT_NODE_VISITS = 2

# Slab tests in float32 can reject a box a ray grazes; widening the far distance by
# a factor 1 + 2 * gamma(3) makes the test conservative (Ize 2013, "Robust BVH Ray Traversal").
# (The slack is added as |t| * 2 gamma(3) so it also widens negative distances.)
_FAR_SLACK = 2.0 * (3 * 2.0**-24) / (1 - 3 * 2.0**-24)
# A triangle's t carries more roundings than a slab distance (shear, edge functions,
# division), about ten ulps; the near end gets 16 ulps so that a triangle lying on
# the box face it is entered through is never culled by the current t_max.
_NEAR_SLACK = 2.0**-20


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class BVH:
    """Device arrays of a BVH, ready for traversal (a pytree; pass it as an argument).

    - ``nodes`` (8 M, 8) float32: threaded rows of the eight octant orderings.
    - ``triangles`` (3 N, 9) float32: vertices in leaf order, stored three times with
      the coordinates permuted for rays of each dominant axis
      (:func:`~jaxrt.bvh.triangle.permuted_triangles`), so a test needs one gather
      and no per-coordinate selects.
    - ``prim_ids`` (N,) int32: the input index of each leaf-order triangle.
    - ``n_nodes`` (): M, as an int32 array so it is data, not structure.
    """

    nodes: jax.Array
    triangles: jax.Array
    prim_ids: jax.Array
    n_nodes: jax.Array


def bvh_from_triangles(
    triangles: np.ndarray, *, leaf_size: int = DEFAULT_LEAF_SIZE, bins: int = DEFAULT_BINS
) -> BVH:
    """Build on the host and upload. `triangles`: (N, 3, 3) world-space vertices."""
    build = build_bvh(triangles, leaf_size=leaf_size, bins=bins)
    return BVH(
        nodes=to_device(threaded_nodes(build)),
        triangles=to_device(permuted_triangles(leaf_triangles(triangles, build))),
        prim_ids=to_device(build.prim_order.astype(np.int32)),
        n_nodes=to_device(build.n_nodes, dtype=jnp.int32),
    )


def _safe_inverse(d: jax.Array) -> jax.Array:
    # Zero components (either sign) get +inf, so that t0 <= t1 holds on that axis;
    # the slab test turns the 0 * inf = NaN of a ray lying in a slab plane into an
    # unconstrained interval (see `_slab`).
    return jnp.where(d == 0, jnp.inf, 1.0 / jnp.where(d == 0, 1.0, d))


def _slab(lo, hi, origin, inv_dir, t_min, t_max):
    """Ray/box overlap, closed: a ray grazing a face or lying in a face plane hits."""
    t0 = (lo - origin) * inv_dir
    t1 = (hi - origin) * inv_dir
    # NaN only where a zero direction component starts exactly on the plane: the ray
    # stays in the plane forever, so that plane does not constrain t.
    t0 = jnp.where(jnp.isnan(t0), -jnp.inf, t0)
    t1 = jnp.where(jnp.isnan(t1), jnp.inf, t1)
    # Folds, not reductions: each reduction was a kernel of its own on XLA:CPU, and
    # these two the walk step's slowest (0.91x the query time without them).
    t_near = component_max(jnp.minimum(t0, t1))
    t_far = component_min(jnp.maximum(t0, t1))
    # Widen both ends: the far end so grazing rays keep the box, the near end so a
    # triangle whose own t rounds just below the current t_max is not culled.
    t_far = t_far + jnp.abs(t_far) * _FAR_SLACK
    t_near = t_near - jnp.abs(t_near) * _NEAR_SLACK
    return (t_near <= t_far) & (t_far >= t_min) & (t_near <= t_max)


def _root_row(direction: jax.Array, n_nodes: jax.Array) -> jax.Array:
    octant = (
        (direction[:, 0] < 0).astype(jnp.int32)
        + 2 * (direction[:, 1] < 0).astype(jnp.int32)
        + 4 * (direction[:, 2] < 0).astype(jnp.int32)
    )
    return octant * n_nodes


# Columns of the packed per-ray row: one gather loads a ray into a slot.
_O, _INV, _OP, _SHEAR, _TMIN, _TMAX, _ROOT, _KZ = 0, 3, 6, 9, 12, 13, 14, 15
_LEAF_COUNT_MASK = (1 << LEAF_COUNT_BITS) - 1


def _pack_rays(bvh, origins, directions, t_min, t_max):
    f32, i32 = jnp.float32, jnp.int32
    directions = directions.astype(f32)
    origins = origins.astype(f32)
    sheared = shear_ray(origins, directions)
    # A zero direction hits nothing: give it an empty interval.
    degenerate = ~component_any(directions != 0)
    t_max = jnp.where(degenerate, -jnp.inf, t_max.astype(f32))
    ints = jnp.stack([_root_row(directions, bvh.n_nodes), sheared.kz], axis=-1).astype(i32)
    return jnp.concatenate(
        [
            origins,
            _safe_inverse(directions),
            sheared.origin,
            sheared.shear,
            t_min.astype(f32)[:, None],
            t_max[:, None],
            lax.bitcast_convert_type(ints, f32),
        ],
        axis=-1,
    )


def _where_slots(mask: jax.Array, a: dict, b: dict) -> dict:
    """Slot state `a` where `mask` (k,), else `b` (dicts of (k, ...) arrays)."""
    return {name: jnp.where(mask.reshape((-1,) + (1,) * (v.ndim - 1)), a[name], v) for name, v in b.items()}


@functools.partial(jax.jit, static_argnames=("any_hit", "slots", "steps_per_refill", "tail_slots", "node_visits"))
def _traverse(
    bvh, origins, directions, t_min, t_max, *, any_hit, slots, steps_per_refill, tail_slots=None, node_visits=None
):
    n_rays = origins.shape[0]
    k = min(slots, n_rays)
    tail_slots = DEFAULT_TAIL_SLOTS if tail_slots is None else tail_slots
    node_visits = DEFAULT_NODE_VISITS if node_visits is None else node_visits
    tail_widths = sorted({w for w in tail_slots if w < k}, reverse=True)
    n_tris = bvh.triangles.shape[0] // 3
    n_rows = bvh.nodes.shape[0]
    f32, i32 = jnp.float32, jnp.int32
    rays = _pack_rays(bvh, origins, directions, t_min, t_max)
    # Only rays with a non-empty interval that enter the scene's box take a slot, in
    # batch order.  A batch from a path tracer is mostly finished paths late in a
    # render, and in a scene whose mesh is small beside its analytic shapes (the cow
    # on envmap-sun's analytic floor) most rays miss the mesh's box: loading each
    # into a slot would cost it a whole refill period of steps for nothing.  (Row 0
    # is the root of the first octant's ordering; every ordering's root box is the
    # scene's.)
    root = bvh.nodes[0]
    wanted = (rays[:, _TMAX] >= rays[:, _TMIN]) & _slab(
        root[None, 0:3], root[None, 3:6], rays[:, _O : _O + 3], rays[:, _INV : _INV + 3], rays[:, _TMIN], rays[:, _TMAX]
    )
    n_live = jnp.sum(wanted.astype(i32))
    queue = in_order(wanted, n_rays)
    # That test was the root's own box test (same box, same interval): a walk
    # starts at the root's first child, one step sooner (an internal root is
    # followed by its first child in every ordering).
    skip_root = (lax.bitcast_convert_type(root[7], i32) == 0).astype(i32)

    def load(slot_position):
        """Slot state for queue positions (m,); past the live rays -> an idle slot."""
        m = slot_position.shape[0]
        live = slot_position < n_live
        ray = queue[jnp.minimum(slot_position, n_rays - 1)]
        row = rays[ray]
        ints = lax.bitcast_convert_type(row[:, _ROOT:], i32)
        return dict(
            ray=jnp.where(live, ray, n_rays),
            node=jnp.where(live, ints[:, 0] + skip_root, -1),
            # The leaf being tested and the one waiting, as leaf words
            # (first triangle << LEAF_COUNT_BITS | triangles left; 0: none).
            leaf=jnp.zeros(m, i32),
            waiting=jnp.zeros(m, i32),
            t=jnp.where(live, row[:, _TMAX], -jnp.inf),
            prim=jnp.full(m, -1, i32),
            tri_base=ints[:, 1] * n_tris,
            # Structure of arrays: one contiguous (k,) array per ray constant.  Column
            # slices of a (k, 16) row would be strided reads in every fused loop.
            **{f"r{c}": row[:, c] for c in range(_TMAX)},
        )

    def left(word):
        return word & _LEAF_COUNT_MASK

    def step(s):
        k = s["leaf"].shape[0]  # this phase's slot count
        col = lambda c: jnp.stack([s[f"r{c + i}"] for i in range(3)], axis=-1)  # noqa: E731
        o, inv_d, t_min_s = col(_O), col(_INV), s[f"r{_TMIN}"]
        leaf = s["leaf"]
        in_leaf = left(leaf) != 0
        # Each test is a `cond` with one output.  The cond: XLA's CPU fusion would
        # otherwise copy a test into every one of its consumers (we measured the
        # triangle test computed six times per step); its operands and results are
        # buffers, computed once.  One output: XLA:CPU emits a kernel per output
        # of a fused computation, so a test with four outputs (hit, t, b1, b2) was
        # nine kernels and is now one (the barycentrics are computed once per ray,
        # after the walk).  The predicate also skips a test no slot needs.
        #
        # The triangle rows are gathered outside the test, as the cond's operand,
        # so in a kernel of their own: gathered inside the test's kernel, they
        # made it slower than the nine (renders 1.10-1.13x).
        tri = bvh.triangles[s["tri_base"] + jnp.minimum(leaf >> LEAF_COUNT_BITS, n_tris - 1)]

        def triangle_test(tri):
            return hit_distance(tri, ShearedRay(kz=None, origin=col(_OP), shear=col(_SHEAR)))

        t_hit = lax.cond(jnp.any(in_leaf), triangle_test, lambda tri: jnp.full(k, jnp.inf, f32), tri)
        hit = in_leaf & (t_hit >= t_min_s) & (t_hit < s["t"])
        t = jnp.where(hit, t_hit, s["t"])
        prim = jnp.where(hit, leaf >> LEAF_COUNT_BITS, s["prim"])
        # The next triangle, one fewer left.
        leaf = jnp.where(in_leaf, leaf + ((1 << LEAF_COUNT_BITS) - 1), leaf)

        # Node work, in the same step: a slot walks on while its leaf's triangles are
        # tested, until it has a second leaf waiting.  The box test uses the distance
        # from before this step's triangle test, which culls no less safely (it is
        # never nearer than the true one).
        node, waiting = s["node"], s["waiting"]
        do_node = (node >= 0) & (waiting == 0)

        def box_test(node):
            node_row = bvh.nodes[jnp.clip(node, 0, n_rows - 1)]
            words = lax.bitcast_convert_type(node_row[:, 6:8], i32)
            box_hit = _slab(node_row[:, 0:3], node_row[:, 3:6], o, inv_d, t_min_s, s["t"])
            is_leaf = words[:, 1] != 0
            # One output, two rows: the next row of the walk, and the leaf word of a
            # leaf whose box is hit (else 0).
            return jnp.stack(
                [jnp.where(box_hit & ~is_leaf, node + 1, words[:, 0]), jnp.where(box_hit & is_leaf, words[:, 1], 0)]
            )

        for _ in range(node_visits):
            visit = lax.cond(jnp.any(do_node), box_test, lambda node: jnp.zeros((2, k), i32), node)
            enter = do_node & (visit[1] != 0)
            waiting = jnp.where(enter, visit[1], waiting)
            node = jnp.where(do_node, visit[0], node)
            # A further visit in the same step, unless this one queued a leaf (there
            # is one waiting slot) or ended the walk.
            do_node = do_node & ~enter & (node >= 0)
        # A finished leaf gives way to the waiting one.
        advance = (left(leaf) == 0) & (waiting != 0)
        leaf = jnp.where(advance, waiting, leaf)
        waiting = jnp.where(advance, 0, waiting)

        if any_hit:
            # The first hit answers an occlusion query: stop walking.
            node = jnp.where(hit, -1, node)
            leaf = jnp.where(hit, 0, leaf)
            waiting = jnp.where(hit, 0, waiting)
        return dict(s, node=node, leaf=leaf, waiting=waiting, t=t, prim=prim)

    def active(s):
        return (s["node"] >= 0) | (left(s["leaf"]) != 0) | (s["waiting"] != 0)

    out0 = (jnp.full(n_rays, jnp.inf, f32), jnp.full(n_rays, -1, i32))

    def cond(carry):
        s, _, next_ray, _ = carry
        return jnp.any(active(s)) | (next_ray < n_live)

    def narrower_than(width):
        # A phase ends once the batch is used up and the rays still walking fit the
        # next phase's `width` slots.
        def cond_phase(carry):
            s, _, next_ray, _ = carry
            return (next_ray < n_live) | (walking(s) > width)

        return cond_phase

    def walking(s):
        return jnp.sum(active(s).astype(i32))

    def compact(s, width):
        """The walking slots of `s`, in order, in `width` slots (the rest idle)."""
        order = in_order(active(s), width)
        used = jnp.arange(width) < walking(s)
        return _where_slots(used, {name: v[order] for name, v in s.items()}, load(jnp.full(width, n_rays, i32)))

    def steps(s):
        # A loop, not unrolled: the same speed (interleaved A/B, bit-identical hits)
        # and a third less compile time for the two queries of a path vertex.
        return lax.fori_loop(0, steps_per_refill, lambda _, s: step(s), s)

    def write(out, s, done):
        """`out` with the answers of the slots `done` stored at their rays."""
        idx = jnp.where(done & (s["ray"] < n_rays), s["ray"], n_rays)  # n_rays is out of range: dropped
        t_o, p_o = out
        found = s["prim"] >= 0
        return (
            t_o.at[idx].set(jnp.where(found, s["t"], jnp.inf), mode="drop"),
            p_o.at[idx].set(s["prim"], mode="drop"),
        )

    def body(carry):
        s, out, next_ray, iterations = carry
        s = steps(s)
        free = ~active(s)
        out = write(out, s, free)
        # Refill finished slots, in slot order, from the head of the batch.
        rank = jnp.cumsum(free.astype(i32)) - 1
        fresh = load(jnp.where(free, next_ray + rank, n_rays))
        s = _where_slots(free, fresh, s)
        next_ray = next_ray + jnp.sum(free.astype(i32))
        return s, out, next_ray, iterations + 1

    s0 = load(jnp.arange(k, dtype=i32))
    carry = (s0, out0, jnp.asarray(k, i32), jnp.asarray(0, i32))
    if not tail_widths:
        _, (t, prim), _, iterations = lax.while_loop(cond, body, carry)
    else:
        # The tail: when the batch runs dry, slots finish one by one, and a step of k
        # slots costs about the same however few of them still walk (lane
        # utilisation was 0.08-0.53 on envmap-sun's and spot-point's vertex
        # queries).  So the walking rays move into fewer slots, whose steps cost
        # less, in phases of falling width.  No ray is queued by then: a finished
        # slot just stops (its state no longer changes), and answers are written
        # when a phase ends.
        s, out, _, iterations = lax.while_loop(narrower_than(tail_widths[0]), body, carry)
        for i, width in enumerate(tail_widths):
            s = compact(s, width)
            narrower = tail_widths[i + 1] if i + 1 < len(tail_widths) else 0
            s, iterations = lax.while_loop(
                lambda c, w=narrower: walking(c[0]) > w,
                lambda c: (steps(c[0]), c[1] + 1),
                (s, iterations),
            )
            out = write(out, s, ~active(s))
        t, prim = out
    # The barycentrics of the hits, once per ray (see `hit_distance`).
    found = prim >= 0
    kz = lax.bitcast_convert_type(rays[:, _KZ], i32)
    tri = bvh.triangles[kz * n_tris + jnp.maximum(prim, 0)]
    b1, b2 = barycentrics(tri, ShearedRay(kz=None, origin=rays[:, _OP : _OP + 3], shear=rays[:, _SHEAR : _SHEAR + 3]))
    b1, b2 = jnp.where(found, b1, 0.0), jnp.where(found, b2, 0.0)
    prim = jnp.where(found, bvh.prim_ids[jnp.maximum(prim, 0)], -1)
    # `iterations` (loop trips of `steps_per_refill` steps, over all phases) is for
    # benchmarks.
    return t, prim, b1, b2, iterations
