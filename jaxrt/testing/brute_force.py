"""Brute-force ray queries: the reference the BVH and triangle-list tests compare
against (O(n N) work; the same watertight triangle test as the walk)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxrt.bvh.query import Hit
from jaxrt.bvh.triangle import barycentrics, pairwise_hit_distance, permuted_triangles, shear_ray
from jaxrt.vecmath import component_any

__all__ = ["brute_force_closest_hit"]


def brute_force_closest_hit(
    triangles, origins, directions, t_min=0.0, t_max=jnp.inf, *, ray_block: int = 2048, tri_block: int = 256
) -> Hit:
    """Reference: test every ray against every triangle (for tests; O(n N) work).

    Uses the same watertight test as the traversal, so any disagreement is the BVH's
    fault.  `triangles` (N, 9) or (N, 3, 3) in input order.  Ties at equal t go to the
    lowest triangle index.
    """
    tris = np.asarray(triangles, np.float32).reshape(-1, 9)
    n_tri = tris.shape[0]
    pad = (-n_tri) % tri_block
    # Padding triangles are degenerate (all vertices equal): det == 0, never hit.
    tris = np.concatenate([tris, np.zeros((pad, 9), np.float32)])
    perm = permuted_triangles(tris).reshape(3, -1, tri_block, 9)
    origins = np.asarray(origins, np.float32)
    directions = np.asarray(directions, np.float32)
    n = origins.shape[0]
    t_min = np.broadcast_to(np.asarray(t_min, np.float32), (n,))
    t_max = np.broadcast_to(np.asarray(t_max, np.float32), (n,))
    # Rays grouped by dominant axis all use one permuted copy of the triangles.
    kz = np.asarray(shear_ray(jnp.asarray(origins), jnp.asarray(directions)).kz)
    out = [np.full(n, np.inf, np.float32), np.full(n, -1, np.int32), np.zeros(n, np.float32), np.zeros(n, np.float32)]
    for axis in range(3):
        rows = np.nonzero(kz == axis)[0]
        blocks = jnp.asarray(perm[axis])
        for s in range(0, rows.size, ray_block):
            r = rows[s : s + ray_block]
            res = _brute_force_block(
                blocks, *(jnp.asarray(_pad_rows(a[r], ray_block)) for a in (origins, directions, t_min, t_max))
            )
            for o, v in zip(out, res):
                o[r] = np.asarray(v)[: r.size]
    return Hit(*(jnp.asarray(o) for o in out))


def _pad_rows(a: np.ndarray, rows: int) -> np.ndarray:
    return np.concatenate([a, np.repeat(a[-1:], rows - a.shape[0], axis=0)]) if a.shape[0] < rows else a


@jax.jit
def _brute_force_block(tri_blocks, origins, directions, t_min, t_max):
    """Rays (n,) sharing one dominant axis against all (already permuted) triangles."""
    n = origins.shape[0]
    tb = tri_blocks.shape[1]
    t_max = jnp.where(component_any(directions != 0), t_max, -jnp.inf)
    ray = shear_ray(origins, directions)
    tmin_b, tmax_b = t_min[:, None], t_max[:, None]

    # Each chunk's distances only, every ray against every triangle, (n, tb); the
    # barycentrics once per ray for the triangle it keeps, as the walk does
    # (test_bvh checks these pieces against the full test bit for bit).  Half the
    # time of the full test on every pair (10.3-12.1 s against 5.0-5.6 s for 4000
    # rays and the 69k-triangle bunny, compile included).
    def body(carry, xs):
        t, prim = carry
        chunk, base = xs
        th = pairwise_hit_distance(chunk, ray)
        th = jnp.where((th >= tmin_b) & (th < tmax_b), th, jnp.inf)
        j = jnp.argmin(th, axis=1)  # first index among equal minima
        tj = jnp.take_along_axis(th, j[:, None], axis=1)[:, 0]
        better = tj < t  # strict: an earlier chunk keeps ties
        return (jnp.where(better, tj, t), jnp.where(better, base + j.astype(jnp.int32), prim)), None

    init = (jnp.full(n, jnp.inf), jnp.full(n, -1, jnp.int32))
    bases = jnp.arange(tri_blocks.shape[0], dtype=jnp.int32) * tb
    (t, prim), _ = lax.scan(body, init, (jnp.swapaxes(tri_blocks, 1, 2), bases))
    b1, b2 = barycentrics(tri_blocks.reshape(-1, 9)[jnp.maximum(prim, 0)], ray)
    found = prim >= 0
    return t, prim, jnp.where(found, b1, 0.0), jnp.where(found, b2, 0.0)
