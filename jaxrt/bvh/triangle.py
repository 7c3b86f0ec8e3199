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
from jax import lax


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ShearedRay:
    """Per-ray constants of the watertight test, computed once per ray.

    ``kx, ky, kz`` (n,) int32: the permutation making ``kz`` the dominant axis (with
    ``kx, ky`` swapped when ``d[kz] < 0`` to keep the winding); ``shear`` (n, 3):
    ``(d[kx]/d[kz], d[ky]/d[kz], 1/d[kz])``.
    """

    kx: jax.Array
    ky: jax.Array
    kz: jax.Array
    shear: jax.Array


def _pick(v: jax.Array, k: jax.Array) -> jax.Array:
    """v[..., k] per row with k (n,) in {0,1,2}, as selects (cheaper than a gather)."""
    return jnp.where(k == 0, v[..., 0], jnp.where(k == 1, v[..., 1], v[..., 2]))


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


def shear_ray(direction: jax.Array) -> ShearedRay:
    """Precompute the shear of rays with directions (n, 3) (need not be unit)."""
    a = jnp.abs(direction)
    kz = jnp.where(a[:, 0] >= a[:, 1], jnp.where(a[:, 0] >= a[:, 2], 0, 2), jnp.where(a[:, 1] >= a[:, 2], 1, 2))
    kz = kz.astype(jnp.int32)
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    dz = _pick(direction, kz)
    swap = dz < 0
    kx, ky = jnp.where(swap, ky, kx), jnp.where(swap, kx, ky)
    # A zero direction has dz == 0; it hits nothing (T/det below is then not finite).
    safe_dz = jnp.where(dz == 0, 1.0, dz)
    shear = jnp.stack([_pick(direction, kx) / safe_dz, _pick(direction, ky) / safe_dz, 1.0 / safe_dz], axis=-1)
    shear = jnp.where((dz == 0)[:, None], jnp.nan, shear)
    return ShearedRay(kx=kx, ky=ky, kz=kz, shear=shear)


def intersect_triangles(
    tri: jax.Array, origin: jax.Array, ray: ShearedRay, t_min: jax.Array, t_max: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """Intersect n rays with n triangles (one each).

    **Arguments:**

    - `tri`: (n, 9) vertices v0, v1, v2.
    - `origin`: (n, 3) ray origins; `ray`: their :class:`ShearedRay`.
    - `t_min`, `t_max`: (n,) the open-closed interval ``t_min <= t < t_max`` accepted.

    **Returns:** ``(hit, t, b1, b2)``, each (n,): whether it hits, the ray parameter,
    and the barycentric weights of v1 and v2 (v0's is ``1 - b1 - b2``).
    """
    sx, sy, sz = ray.shear[:, 0], ray.shear[:, 1], ray.shear[:, 2]

    def vertex(i):
        p = tri[:, 3 * i : 3 * i + 3] - origin
        pz = _pick(p, ray.kz)
        return _pick(p, ray.kx) - sx * pz, _pick(p, ray.ky) - sy * pz, sz * pz

    ax, ay, az = vertex(0)
    bx, by, bz = vertex(1)
    cx, cy, cz = vertex(2)
    sax, say, sbx, sby, scx, scy = (_split(x) for x in (ax, ay, bx, by, cx, cy))
    u = _cross(scx, sby, scy, sbx)
    v = _cross(sax, scy, say, scx)
    w = _cross(sbx, say, sby, sax)
    inside = ~(((u < 0) | (v < 0) | (w < 0)) & ((u > 0) | (v > 0) | (w > 0)))
    det = u + v + w
    big_t = u * az + v * bz + w * cz
    safe_det = jnp.where(det == 0, 1.0, det)
    t = big_t / safe_det
    hit = inside & (det != 0) & (t >= t_min) & (t < t_max)
    return hit, t, v / safe_det, w / safe_det
