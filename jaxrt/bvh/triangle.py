"""Watertight ray/triangle intersection (Woop, Benthin, Wald 2013, JCGT 2(1)).

The ray is made the +z axis of a sheared space (a per-ray permutation and shear), so
the three edge functions of a triangle are 2D cross products of the vertices'
(x, y).  An edge shared by two triangles yields the same value with opposite sign in
both, computed by the same float operations, so a ray through an edge or a vertex
always hits at least one triangle: no cracks.  Edge values of exactly zero count as
inside (closed test), so such rays hit both neighbours at equal t - a tie.

The antisymmetry needs care: XLA contracts ``a*b - c*d`` into a fused multiply-add
on CPU and GPU, which rounds the two products differently, so the neighbours' values
would no longer be exact negatives (we measured ``a*b - a*b != 0`` under jit).  We
therefore split every coordinate into a 12-bit high part (by masking mantissa bits,
which no compiler rewrites) and an exact low part; all partial products are then
exact in float32, so contraction cannot change any result, and the sums are grouped
so that swapping the two products negates every rounding exactly.  The paper
recomputes zero edge values in double precision to break ties; we keep the closed
test and accept the tie (both neighbours report a hit at the same t).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxrt.xla.fusion import materialize


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ShearedRay:
    """Per-ray constants of the watertight test, computed once per ray.

    ``kz`` (n,) int32: the dominant axis of the direction; the ray's frame is the
    cyclic permutation ``(kx, ky, kz) = (kz + 1, kz + 2, kz) mod 3``.  ``origin``
    (n, 3): the origin in that order; ``shear`` (n, 3):
    ``(d[kx] / d[kz], d[ky] / d[kz], 1 / d[kz])``.

    The paper also swaps kx and ky when ``d[kz] < 0`` to keep the winding for
    back-face culling.  We never cull, and the swap only negates u, v, w and det
    together, which leaves t and the barycentrics unchanged, so we skip it: then the
    permutation depends on kz alone and triangles can be stored pre-permuted.
    """

    kz: jax.Array
    origin: jax.Array
    shear: jax.Array


def _split(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """x = hi + lo exactly, with hi holding the top 12 significant bits of x."""
    bits = lax.bitcast_convert_type(x, jnp.uint32) & jnp.uint32(0xFFFFF000)
    hi = lax.bitcast_convert_type(bits, jnp.float32)
    return hi, x - hi


def _cross(a, b, c, d) -> jax.Array:
    """a*b - c*d from split operands, exactly antisymmetric under (a,b) <-> (c,d)."""
    (ah, al), (bh, bl), (ch, cl), (dh, dl) = a, b, c, d
    high = ah * bh - ch * dh
    mid = (ah * bl + al * bh) - (ch * dl + cl * dh)
    low = al * bl - cl * dl
    return (high + mid) + low


def permute_axes(v: jax.Array, kz: jax.Array) -> jax.Array:
    """Reorder the last axis (3) of `v` (n, 3) to (kx, ky, kz) per row."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    return jnp.stack(
        [jnp.where(kz == 0, y, jnp.where(kz == 1, z, x)), jnp.where(kz == 0, z, jnp.where(kz == 1, x, y)), jnp.where(kz == 0, x, jnp.where(kz == 1, y, z))],
        axis=-1,
    )


def permuted_triangles(triangles: np.ndarray) -> np.ndarray:
    """(N, 9) triangles -> (3 N, 9): block ``kz`` holds every vertex with its
    coordinates in the order (kx, ky, kz), ready for rays whose dominant axis is kz."""
    t = np.asarray(triangles, np.float32).reshape(-1, 3, 3)
    blocks = [t[:, :, [(kz + 1) % 3, (kz + 2) % 3, kz]].reshape(-1, 9) for kz in range(3)]
    return np.ascontiguousarray(np.concatenate(blocks))


def shear_ray(origin: jax.Array, direction: jax.Array) -> ShearedRay:
    """Precompute the shear of rays (n, 3) (directions need not be unit)."""
    a = jnp.abs(direction)
    kz = jnp.where(a[:, 0] >= a[:, 1], jnp.where(a[:, 0] >= a[:, 2], 0, 2), jnp.where(a[:, 1] >= a[:, 2], 1, 2))
    kz = kz.astype(jnp.int32)
    d = permute_axes(direction, kz)
    dz = d[:, 2]
    # A zero direction has dz == 0: NaN shear, so T / det is never a valid t.
    safe_dz = jnp.where(dz == 0, 1.0, dz)
    shear = jnp.stack([d[:, 0] / safe_dz, d[:, 1] / safe_dz, 1.0 / safe_dz], axis=-1)
    shear = jnp.where((dz == 0)[:, None], jnp.nan, shear)
    return ShearedRay(kz=kz, origin=permute_axes(origin, kz), shear=shear)


def edge_functions(vertex_coords, origin, shear):
    """The test's edge functions and scaled distance ``(u, v, w, T)``, elementwise
    over any broadcastable shapes.

    `vertex_coords`: 9 arrays, v0, v1, v2 each as (kx, ky, kz) coordinates; `origin`
    and `shear`: 3 arrays each, the :class:`ShearedRay` components.  The hit's
    barycentrics are ``(u, v, w) / det`` and its t is ``T / det``, ``det = u + v + w``.
    """
    sx, sy, sz = shear

    def vertex(i):
        px = vertex_coords[3 * i] - origin[0]
        py = vertex_coords[3 * i + 1] - origin[1]
        pz = vertex_coords[3 * i + 2] - origin[2]
        return px - sx * pz, py - sy * pz, sz * pz

    ax, ay, az = vertex(0)
    bx, by, bz = vertex(1)
    cx, cy, cz = vertex(2)
    sax, say, sbx, sby, scx, scy = (_split(x) for x in (ax, ay, bx, by, cx, cy))
    u = _cross(scx, sby, scy, sbx)
    v = _cross(sax, scy, say, scx)
    w = _cross(sbx, say, sby, sax)
    return u, v, w, u * az + v * bz + w * cz


def intersect_triangles(
    tri: jax.Array, ray: ShearedRay, t_min: jax.Array, t_max: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """Intersect n rays with n triangles (one each).

    **Arguments:**

    - `tri`: (n, 9) vertices v0, v1, v2, each already in its ray's (kx, ky, kz)
      order (rows of :func:`permuted_triangles` block ``ray.kz``).  Leading axes
      broadcast: (1, m, 9) triangles against rays of (n, 1, 3) and (n, 1) test every
      pair, (n, m) results.
    - `ray`: the rays' :class:`ShearedRay`.
    - `t_min`, `t_max`: (n,): hits with ``t_min <= t < t_max`` count.

    **Returns:** ``(hit, t, b1, b2)``, each (n,): whether it hits, the ray parameter,
    and the barycentric weights of v1 and v2 (v0's is ``1 - b1 - b2``).
    """
    u, v, w, big_t = materialize(_edges(tri, ray))
    ok, safe_det = _inside(u, v, w)
    t = big_t / safe_det
    return ok & (t >= t_min) & (t < t_max), t, v / safe_det, w / safe_det


def hit_distance(tri: jax.Array, ray: ShearedRay) -> jax.Array:
    """The ray parameter where each ray meets its triangle, +inf where it passes
    outside it (shapes as in :func:`intersect_triangles`); it hits if
    ``t_min <= t < t_max``.

    The same test and the same t as :func:`intersect_triangles`, as one output: XLA's
    CPU back end makes one kernel per output of an elementwise computation, so the
    BVH walk, which needs only the distance each step, computes the whole test in
    one kernel, and the barycentrics once per ray at the end
    (:func:`barycentrics`).  (The interval is left to the caller: a division read
    twice, by the interval test and by the answer, is computed in a kernel of its
    own, and the edge functions once more in the next.)
    """
    return _distance(*_edges(tri, ray))


def pairwise_hit_distance(tri_components: jax.Array, ray: ShearedRay) -> jax.Array:
    """:func:`hit_distance` of every ray against every triangle, (n, m): the same
    test on the same numbers, with the m triangles given component-major, (9, m)
    (the transpose of :func:`permuted_triangles` rows), so that each of the nine
    coordinates is read as one contiguous row (the (m, 9) layout, read with stride
    9, took twice the time in the brute-force reference)."""
    coords = [tri_components[c][None, :] for c in range(9)]
    return _distance(*edge_functions(coords, [ray.origin[:, c, None] for c in range(3)], [ray.shear[:, c, None] for c in range(3)]))


def barycentrics(tri: jax.Array, ray: ShearedRay) -> tuple[jax.Array, jax.Array]:
    """The weights (b1, b2) of v1 and v2 where each ray meets its triangle's plane,
    as :func:`intersect_triangles` computes them."""
    u, v, w, _ = _edges(tri, ray)
    _, safe_det = _inside(u, v, w)
    return v / safe_det, w / safe_det


def _edges(tri, ray):
    return edge_functions(
        [tri[..., c] for c in range(9)], [ray.origin[..., c] for c in range(3)], [ray.shear[..., c] for c in range(3)]
    )


def _distance(u, v, w, big_t):
    """The hit's t from the edge functions, +inf where the ray passes outside."""
    ok, safe_det = _inside(u, v, w)
    return jnp.where(ok, big_t / safe_det, jnp.inf)


def _inside(u, v, w):
    """(whether the ray passes through the closed triangle, a non-zero det to divide
    by) from the edge functions."""
    inside = ~(((u < 0) | (v < 0) | (w < 0)) & ((u > 0) | (v > 0) | (w > 0)))
    det = u + v + w
    return inside & (det != 0), jnp.where(det == 0, 1.0, det)
