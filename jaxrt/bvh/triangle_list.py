"""Ray queries against a short list of triangles, every ray against every triangle.

A scene of a few dozen triangles (a Cornell box made of quads and boxes) gains
nothing from a hierarchy: the BVH walk costs ~30 loop steps per ray, each moving
the whole per-slot state through memory, while testing all 36 triangles of the box
is one fused pass with no loop at all.  On that box, 8192 bounce-like rays took
5.6x less time for closest hits and 8.4x less for shadow rays than through the BVH;
the advantage shrinks with the count and is gone by ~400 triangles
(experiments/bench_triangle_list.py, table in experiments/README.md).
:func:`jaxrt.scene.compile.compile_scene` picks this structure for scenes up to
:data:`MAX_TRIANGLES` triangles; being a different pytree type, it compiles a
different program, with no traversal in it.

The test is the BVH's own watertight test (:mod:`jaxrt.bvh.triangle`) on the same
pre-permuted vertex blocks, so hits agree with the BVH's except for the choice
between two triangles hit at exactly the same t (a ray through a shared edge):
here the lower input index wins.

Layout: the (triangle, ray) grid is laid out with rays along the minor axis, so
the fused test vectorises across rays (with triangles minor it ran 2-3x slower),
and the misses are folded into the distances inside the expression that computes
the edge functions (see :func:`_distances`), so XLA computes them once.
Rays are processed in chunks of :data:`CHUNK_RAYS` so that the one materialised
(triangles, rays) array of distances stays small for any batch size.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxrt.bvh.triangle import edge_functions, intersect_triangles, permuted_triangles, shear_ray
from jaxrt.vecmath import component_any, first_minimum
from jaxrt.xla.fusion import materialize
from jaxrt.xla.upload import to_device

__all__ = ["TriangleList", "triangle_list", "list_query", "MAX_TRIANGLES", "CHUNK_RAYS"]

# Largest scene (in triangles) given a TriangleList rather than a BVH by default.
# A query's cost grows linearly with the count here and about logarithmically through
# the BVH: measured on closed boxes, the list was 2.0x faster at 192 triangles and
# 0.77x at 432.  Rays that escape an open scene leave a BVH after a step or two while
# the list still tests everything, so the default stays below the boxes' crossover.
MAX_TRIANGLES = 128
# Rays per chunk: the distances of one chunk, (N, CHUNK_RAYS) float32, are at most
# 128 x 16384 x 4 B = 8 MB.
CHUNK_RAYS = 16384
# Shadow rays against lists of fewer triangles test into a buffer first (see
# `_chunk_query`).
ANY_HIT_BUFFER_BELOW = 20


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TriangleList:
    """Device arrays of a triangle list (a pytree, the counterpart of
    :class:`jaxrt.bvh.traverse.BVH`).

    - ``triangles`` (3, N, 9) float32: block ``kz`` holds every triangle's vertices
      with coordinates in the order (kx, ky, kz), in input order.
    """

    triangles: jax.Array

    @property
    def size(self) -> int:
        """Number of triangles N (static)."""
        return int(self.triangles.shape[1])


def triangle_list(triangles: np.ndarray) -> TriangleList:
    """Upload (N, 3, 3) world-space triangles (N >= 1) as a :class:`TriangleList`."""
    t = np.asarray(triangles, np.float32).reshape(-1, 9)
    if t.shape[0] == 0:
        raise ValueError("a triangle list needs at least one triangle")
    return TriangleList(triangles=to_device(permuted_triangles(t).reshape(3, -1, 9)))


def _per_ray(blocks: jax.Array, kz: jax.Array) -> jax.Array:
    """(3, N, 9) blocks -> (N, n, 9): each triangle in each ray's axis order."""
    kz = kz[None, :, None]
    return jnp.where(kz == 0, blocks[0][:, None], jnp.where(kz == 1, blocks[1][:, None], blocks[2][:, None]))


def _distances(tl: TriangleList, ray, t_min, t_max):
    """(N, n) hit distances, inf where the triangle is missed or outside the interval
    (:func:`jaxrt.bvh.triangle.intersect_triangles`' arithmetic, broadcast)."""
    tri = _per_ray(tl.triangles, ray.kz)
    u, v, w, big_t = edge_functions(
        [tri[..., c] for c in range(9)], [ray.origin[None, :, c] for c in range(3)], [ray.shear[None, :, c] for c in range(3)]
    )
    inside = ~(((u < 0) | (v < 0) | (w < 0)) & ((u > 0) | (v > 0) | (w > 0)))
    det = u + v + w
    # Misses become NaN inside the one expression that needs the edge functions, so
    # that the interval test below reads only t.  (Written as one `hit & ...` mask,
    # XLA fused the division into one loop and the inside test into another, each
    # recomputing the edge functions.)
    t = jnp.where(inside & (det != 0), big_t / jnp.where(det == 0, 1.0, det), jnp.nan)
    return jnp.where((t >= t_min[None]) & (t < t_max[None]), t, jnp.inf)


def _chunk_query(tl: TriangleList, origins, directions, t_min, t_max, any_hit: bool):
    ray = shear_ray(origins, directions)
    # A zero direction hits nothing (NaN shear already makes every t invalid; the
    # explicit empty interval keeps that independent of NaN comparisons).
    t_max = jnp.where(component_any(directions != 0), t_max, -jnp.inf)
    # Each ray's setup (and whatever made the ray: a shadow ray's offset origin) once
    # per ray, not once per triangle inside the (triangles, rays) test: Cornell-box
    # shadow rays took half the time.
    ray, t_min, t_max = materialize((ray, t_min, t_max))
    dist = _distances(tl, ray, t_min, t_max)
    # Any hit and the nearest triangle without reductions (jaxrt.vecmath says why).
    if any_hit:
        if tl.size < ANY_HIT_BUFFER_BELOW:
            # For few triangles XLA ran the tests fused into the fold 2-5x slower than
            # as two passes over a buffer; from about 20 on the fused loop is as fast
            # or faster (8192 random rays against N random triangles, ms, fused /
            # buffered: N = 4: 0.5-1.0 / 0.2-0.3, 14: 1.3-1.5 / 0.3-0.6, 20: 0.4-0.6 /
            # 0.45, 36: 0.6 / 0.6-1.2, 128: 1.6-2.2 / 2.4-3.3; 2026-12-17).
            dist = materialize(dist)
        return component_any(jnp.moveaxis(dist < jnp.inf, 0, -1))
    # The distances as one buffer: XLA computes t and prim in separate loops, which
    # would each redo every test.
    dist = materialize(dist)
    t, prim = first_minimum(dist)
    # Once, as buffers: t and prim feed several fusions, each of which would redo the
    # pass over the triangles.
    t, prim = materialize((t, prim))
    found = t < jnp.inf
    # Barycentrics of the winner only: the same test on one triangle per ray gives
    # the same t, bit for bit.
    tri = tl.triangles[ray.kz, prim]
    _, _, b1, b2 = intersect_triangles(tri, ray, t_min, jnp.full_like(t_max, jnp.inf))
    return (
        jnp.where(found, t, jnp.inf),
        jnp.where(found, prim, -1),
        jnp.where(found, b1, 0.0),
        jnp.where(found, b2, 0.0),
    )


def list_query(tl: TriangleList, origins, directions, t_min, t_max, any_hit: bool):
    """Closest hit ``(t, prim, b1, b2)`` or, with `any_hit`, whether anything is hit,
    for rays (n, 3) with ``t_min <= t < t_max`` ((n,) each)."""
    n = origins.shape[0]
    origins = origins.astype(jnp.float32)
    directions = directions.astype(jnp.float32)
    t_min = t_min.astype(jnp.float32)
    t_max = t_max.astype(jnp.float32)
    if n <= CHUNK_RAYS:
        return _chunk_query(tl, origins, directions, t_min, t_max, any_hit)
    chunks = -(-n // CHUNK_RAYS)
    pad = chunks * CHUNK_RAYS - n

    def split(a, fill):
        a = jnp.concatenate([a, jnp.full((pad,) + a.shape[1:], fill, a.dtype)])
        return a.reshape((chunks, CHUNK_RAYS) + a.shape[1:])

    # Padding rays have an empty interval: they hit nothing and are dropped below.
    xs = (split(origins, 0.0), split(directions, 1.0), split(t_min, 0.0), split(t_max, -jnp.inf))
    out = lax.map(lambda c: _chunk_query(tl, *c, any_hit), xs)
    return jax.tree_util.tree_map(lambda a: a.reshape((chunks * CHUNK_RAYS,) + a.shape[2:])[:n], out)
