"""Ray queries of a scene's geometry, whatever structure holds it: closest hits and
occlusion over a :class:`~jaxrt.bvh.traverse.BVH`, a
:class:`~jaxrt.bvh.triangle_list.TriangleList`, a
:class:`~jaxrt.bvh.split.SplitTriangles` (list plus BVH), or any of those
:class:`~jaxrt.bvh.analytic.WithAnalytic` spheres and disks; the batch is sharded over
the host devices (:func:`jaxrt.xla.host_devices.host_mesh`).

Ties at exactly equal t go to triangles, then spheres, then disks; in a split, to the
list.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
from jax.sharding import PartitionSpec as P

from jaxrt.bvh.analytic import WithAnalytic
from jaxrt.bvh.disks import disk_query
from jaxrt.bvh.spheres import sphere_query
from jaxrt.bvh.split import SplitTriangles
from jaxrt.bvh.traverse import BVH, DEFAULT_SLOTS, DEFAULT_STEPS_PER_REFILL, _traverse
from jaxrt.bvh.triangle_list import TriangleList, list_query
from jaxrt.xla.fusion import materialize
from jaxrt.xla.host_devices import host_mesh

__all__ = ["Hit", "closest_hit", "occluded"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Hit:
    """Closest hits of a ray batch, each (n,): ``t`` (inf where nothing is hit),
    ``prim`` (input triangle index, -1 on a miss), ``b1, b2`` (barycentric weights of
    the triangle's second and third vertex)."""

    t: jax.Array
    prim: jax.Array
    b1: jax.Array
    b2: jax.Array

    @property
    def valid(self) -> jax.Array:
        return self.prim >= 0


def _over_devices(fn, bvh, *rays):
    """Run a traversal with the ray batch split across the local CPU devices.

    XLA's own threads barely use a second core for this loop, so the batch is sharded
    over host devices (``--xla_force_host_platform_device_count``, which the CLI sets
    to the core count) with the structure replicated; we measured 1.3-1.9x on 2 cores.  With
    one device this is a plain call.  The batch is padded with zero-direction rays,
    which hit nothing.
    """
    mesh = host_mesh("rays")
    n = rays[0].shape[0]
    if mesh is None or n < 1024 * mesh.size:
        return fn(bvh, *rays)
    pad = (-n) % mesh.size
    rays = tuple(jnp.concatenate([r, jnp.zeros((pad,) + r.shape[1:], r.dtype)]) if pad else r for r in rays)
    out = jax.shard_map(
        fn,
        mesh=mesh,
        in_specs=(P(),) + (P("rays"),) * len(rays),
        out_specs=P("rays"),
        # The traversal's conds mix per-shard and constant values; nothing here
        # communicates across shards, so the varying-axis check has nothing to add.
        check_vma=False,
    )(bvh, *rays)
    return jax.tree_util.tree_map(lambda x: x[:n], out)


@functools.partial(jax.jit, static_argnums=(5, 6, 7, 8))
def _query(bvh, origins, directions, t_min, t_max, any_hit, slots, steps_per_refill, shard):
    n = origins.shape[0]
    t_min = jnp.broadcast_to(jnp.asarray(t_min, jnp.float32), (n,))
    t_max = jnp.broadcast_to(jnp.asarray(t_max, jnp.float32), (n,))
    # The rays as buffers: each sphere (and each triangle of a list) reads them, and
    # XLA would otherwise recompute a shadow ray's offset origin for every one.
    origins, directions, t_min, t_max = materialize((origins, directions, t_min, t_max))

    def run(b, o, d, lo, hi):
        if isinstance(b, WithAnalytic):
            shapes = [(query, x) for query, x in ((sphere_query, b.spheres), (disk_query, b.disks)) if x is not None]
            if any_hit:
                out = run(b.triangles, o, d, lo, hi)
                for query, x in shapes:
                    out = out | query(x, o, d, lo, hi, True)
                return out
            hit = run(b.triangles, o, d, lo, hi)
            for query, x in shapes:
                # Only shapes strictly nearer than the hit so far count: ties go to
                # triangles, then spheres.
                t, prim = query(x, o, d, lo, jnp.minimum(hi, hit.t), False)
                use = prim >= 0
                hit = Hit(
                    t=jnp.where(use, t, hit.t),
                    prim=jnp.where(use, prim, hit.prim),
                    b1=jnp.where(use, 0.0, hit.b1),
                    b2=jnp.where(use, 0.0, hit.b2),
                )
            return hit
        if isinstance(b, TriangleList):
            out = list_query(b, o, d, lo, hi, any_hit)
            return out if any_hit else Hit(*out)
        if isinstance(b, SplitTriangles):
            # The list first; then the walk, only for rays the list leaves open
            # (an empty interval keeps a ray out of the walk's slots).
            if any_hit:
                blocked = list_query(b.simple, o, d, lo, hi, True)
                return blocked | run(b.mesh, o, d, lo, jnp.where(blocked, -jnp.inf, hi))
            near = Hit(*list_query(b.simple, o, d, lo, hi, False))
            hit = run(b.mesh, o, d, lo, jnp.minimum(hi, near.t))
            use = hit.prim >= 0
            listed = jnp.where(near.prim >= 0, b.ids[jnp.maximum(near.prim, 0)], -1)
            return Hit(
                t=jnp.where(use, hit.t, near.t),
                prim=jnp.where(use, hit.prim, listed),
                b1=jnp.where(use, hit.b1, near.b1),
                b2=jnp.where(use, hit.b2, near.b2),
            )
        t, prim, b1, b2, _ = _traverse(
            b, o, d, lo, hi, any_hit=any_hit, slots=slots, steps_per_refill=steps_per_refill
        )
        return prim >= 0 if any_hit else Hit(t=t, prim=prim, b1=b1, b2=b2)

    if not shard:
        out = run(bvh, origins, directions, t_min, t_max)
        # A hit feeds many gathers (vertices, normals, material, emission) and a
        # shadow ray's answer several products; without the barrier XLA copies the
        # analytic shapes' or triangle-list tests (elementwise, so fusible) into each.
        return materialize(out)
    return _over_devices(run, bvh, origins, directions, t_min, t_max)


def closest_hit(
    bvh: BVH,
    origins: jax.Array,
    directions: jax.Array,
    t_min: jax.Array | float = 0.0,
    t_max: jax.Array | float = jnp.inf,
    *,
    slots: int = DEFAULT_SLOTS,
    steps_per_refill: int = DEFAULT_STEPS_PER_REFILL,
    shard: bool = True,
) -> Hit:
    """Nearest intersection of each ray with the BVH's triangles.

    **Arguments:**

    - `origins`, `directions`: (n, 3); directions need not be unit length (`t` is in
      units of the direction's length); a zero direction hits nothing.
    - `t_min`, `t_max`: scalars or (n,): hits with ``t_min <= t < t_max`` count.
    - `slots`: rays in flight; `steps_per_refill`: traversal steps between refills.
    - `shard`: split the batch over the host devices; False inside code that is
      already running one copy per device (under ``shard_map``).

    **Returns:** a :class:`Hit`.  Ties at exactly equal t (a ray through a shared
    edge or vertex) go to whichever triangle the walk meets first.
    """
    return _query(bvh, origins, directions, t_min, t_max, False, slots, steps_per_refill, shard)


def occluded(
    bvh: BVH,
    origins: jax.Array,
    directions: jax.Array,
    t_min: jax.Array | float = 0.0,
    t_max: jax.Array | float = jnp.inf,
    *,
    slots: int = DEFAULT_SLOTS,
    steps_per_refill: int = DEFAULT_STEPS_PER_REFILL,
    shard: bool = True,
) -> jax.Array:
    """Whether anything is hit with ``t_min <= t < t_max``; (n,) bool.  Stops each ray
    at its first hit, in any order (shadow rays)."""
    return _query(bvh, origins, directions, t_min, t_max, True, slots, steps_per_refill, shard)
