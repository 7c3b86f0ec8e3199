"""Floating-point error bounds of computed surface points, and ray origins offset past
them (pbrt-v4's approach, Pharr et al., 4th ed., 6.8): the leaf numerics that the
ray-query structures, the surface interaction and the light samplers share."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxrt.vecmath import component_max, dot

__all__ = ["TEST_ERROR", "disk_point_error", "gamma", "offset_ray_origin", "point_error", "sphere_point_error", "triangle_point_error"]


def gamma(n: int) -> float:
    """pbrt's bound on the relative error of n float32 roundings, n eps / (1 - n eps)."""
    eps = 2.0**-24
    return n * eps / (1 - n * eps)


# The watertight test works on vertices relative to the ray origin, so its own
# error scales with the triangle's extent, not with its distance from the world
# origin: an origin closer to the plane than a few ulps of that extent can still see
# the surface it left (pbrt-v4 rejects such hits with a per-test t bound instead).
TEST_ERROR = 16 * 2.0**-24


def point_error(v: jax.Array, bv0: jax.Array, bv1: jax.Array, bv2: jax.Array, p: jax.Array) -> jax.Array:
    """Per-axis error bound (n, 3) of ``p = b0 v0 + b1 v1 + b2 v2`` in float32.

    The interpolation's rounding, ``gamma(4) * sum_i |b_i v_i|`` (pbrt-v4's bound,
    Pharr et al., 4th ed., 6.8.4, with its constant 7 cut to what this evaluation
    needs: three roundings per term, plus one for weights that sum to 1 only within
    an ulp because ``b0 = 1 - b1 - b2`` is itself rounded), plus ``TEST_ERROR``
    times the triangle's extent around ``p`` for the intersection test's own
    rounding.  Near 1e4 the first term is 2.4 mm per axis; near the origin the
    second keeps the bound non-zero on axis-aligned planes, where the first
    vanishes.  (Any weights give a point of the triangle's plane, so the test's
    error in the barycentrics themselves does not count.)

    **Arguments:** `v` (n, 3, 3) the vertices, `bv0`, `bv1`, `bv2` (n, 3) the
    products ``b_i v_i``, `p` (n, 3) their sum.
    """
    extent = component_max(component_max(jnp.abs(v - p[:, None, :])))[:, None]
    return gamma(4) * (jnp.abs(bv0) + jnp.abs(bv1) + jnp.abs(bv2)) + TEST_ERROR * extent


def triangle_point_error(v: jax.Array, p: jax.Array) -> jax.Array:
    """:func:`point_error` for a point with non-negative barycentrics summing to one
    (a light sample from :func:`jaxrt.lights.area.sample_triangle`, whose weights
    are rounded like the hit's), bounding ``sum_i |b_i v_i|`` by ``max_i |v_i|`` per
    axis."""
    extent = component_max(component_max(jnp.abs(v - p[:, None, :])))[:, None]
    return gamma(4) * component_max(jnp.swapaxes(jnp.abs(v), 1, 2)) + TEST_ERROR * extent


def sphere_point_error(p: jax.Array, radius: jax.Array) -> jax.Array:
    """Per-axis bound (n, 3) on how far the float32 point `p` (n, 3), projected onto a
    sphere of `radius` (n,) by :func:`jaxrt.bvh.spheres.sphere_hit_point`, may lie
    from the true sphere: ``gamma(5) (|p| + r)`` plus ``TEST_ERROR`` times r.

    pbrt-v4 bounds only ``gamma(5) |p|``, with the centre at its object-space origin.
    In world space that vanishes on an axis where p is near 0, and there rays leaving
    the sphere found it again (tests/test_spheres.py fails without the radius terms):
    the rounding of ``r n`` and the error of the next ray's root are a few ulps of r,
    wherever the sphere is.  ``TEST_ERROR`` (16 ulps) is the triangles' margin for
    the same thing.
    """
    return gamma(5) * jnp.abs(p) + (TEST_ERROR + gamma(5)) * radius[:, None]


def offset_ray_origin(p: jax.Array, p_error: jax.Array, ng: jax.Array, w: jax.Array) -> jax.Array:
    """Move points (n, 3) off their surface, to the side of `ng` that `w` points to,
    just past their error box (pbrt-v4's ``OffsetRayOrigin``).

    The box of half-widths `p_error` around ``p`` holds the true surface point; its
    extent along the unit normal `ng` is ``dot(|ng|, p_error)``, so moving that far
    along ``+-ng`` puts the origin on the chosen side of the surface.  Each coordinate
    is then rounded one ulp further away, so the float32 addition cannot bring it
    back.  Cost: about 20 elementwise operations per ray.

    **Arguments:** `p`, `p_error`, `ng` (unit), `w` (n, 3): points, their error
    bounds, geometric normals and the directions the new rays leave along.

    **Returns:** (n, 3) ray origins, detached from derivatives.
    """
    # Ray origins only feed ray queries, which run on detached rays anyway (and
    # nextafter has no derivative).
    p, p_error, ng, w = (jax.lax.stop_gradient(x) for x in (p, p_error, ng, w))
    d = dot(jnp.abs(ng), p_error)[:, None]
    offset = d * ng
    offset = jnp.where(dot(w, ng)[:, None] < 0, -offset, offset)
    po = p + offset
    po = jnp.where(offset > 0, jnp.nextafter(po, jnp.inf), jnp.where(offset < 0, jnp.nextafter(po, -jnp.inf), po))
    return po


def disk_point_error(center, xu, yv, axes):
    """Per-axis bound (n, 3) on the float32 point ``c + x a_u + y a_v``: the
    rounding of the sum, ``gamma(3) (|c| + |x a_u| + |y a_v|)``, plus 16 ulps of
    the disk's extent for the next ray test's own rounding (the triangles'
    ``TEST_ERROR`` margin)."""
    extent = jnp.maximum(jnp.sqrt(dot(axes[:, 0], axes[:, 0])), jnp.sqrt(dot(axes[:, 1], axes[:, 1])))
    return gamma(3) * (jnp.abs(center) + jnp.abs(xu) + jnp.abs(yv)) + TEST_ERROR * extent[:, None]
