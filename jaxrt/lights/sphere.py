"""Sphere lights: directions inside the cone a sphere subtends.

A point p outside a sphere of centre c and radius r sees it within the cone of
half-angle theta_max about c - p, sin(theta_max) = r / |c - p|.  Sampling that cone
uniformly (density 1 / (2 pi (1 - cos theta_max)) per steradian) puts every sample
on the sphere's silhouette, where sampling its area would waste the half of the
points facing away, and the density depends only on the direction, so a
BSDF-sampled ray that finds the light knows it too (the MIS weight).

jaxrt's spheres are tessellated, with every vertex on the sphere, so the mesh lies
inside the sphere and every direction that reaches it lies inside the cone: cone
sampling stays unbiased for the mesh, with the shadow ray (a closest-hit query)
finding which triangle, if any, it reaches.  Directions that pass between the mesh
and the true sphere (a thin rim, about 0.1% of the cone at 4 subdivisions) carry
nothing.  A point inside the sphere sees it in every direction: the density there is
uniform over the sphere of directions.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from jaxrt.sampling.warp import coordinate_system, square_to_uniform_sphere
from jaxrt.vecmath import dot, sincos


def _cone(p, center, radius):
    """``(axis (n, 3) unit, 1 - cos theta_max (n,), outside (n,))``."""
    to_c = center - p
    d2 = dot(to_c, to_c)
    d = jnp.sqrt(jnp.where(d2 > 0, d2, 1.0))
    sin2 = jnp.where(d2 > 0, radius * radius / jnp.where(d2 > 0, d2, 1.0), 1.0)
    outside = sin2 < 1.0
    cos_max = jnp.sqrt(jnp.maximum(1.0 - sin2, 0.0))
    # 1 - cos written as sin^2 / (1 + cos): no cancellation for tiny or far spheres.
    one_minus = jnp.where(outside, sin2 / (1.0 + cos_max), 2.0)
    return to_c / d[:, None], one_minus, outside


def sample_sphere_cone(p, center, radius, u) -> tuple[jax.Array, jax.Array]:
    """Directions from points `p` (n, 3) towards spheres (`center` (n, 3), `radius`
    (n,)), uniform in the subtended cone (uniform over all directions from inside).

    Returns ``(direction (n, 3) unit, density (n,) per steradian)``."""
    axis, one_minus, outside = _cone(p, center, radius)
    # cos theta = 1 - u0 (1 - cos theta_max); sin^2 from the same product, exactly.
    a = u[:, 0] * one_minus
    cos_t = 1.0 - a
    sin_t = jnp.sqrt(jnp.maximum(a * (2.0 - a), 0.0))
    phi = 2.0 * math.pi * u[:, 1]
    s, t = coordinate_system(axis)
    sin_p, cos_p = sincos(phi)
    local = sin_t[:, None] * (cos_p[:, None] * s + sin_p[:, None] * t) + cos_t[:, None] * axis
    direction = jnp.where(outside[:, None], local, square_to_uniform_sphere(u))
    density = jnp.where(outside, 1.0 / (2.0 * math.pi * one_minus), 1.0 / (4.0 * math.pi))
    return direction, density


def sphere_cone_pdf(p, center, radius, direction) -> jax.Array:
    """Density (n,) per steradian of :func:`sample_sphere_cone` for unit
    `direction` (n, 3); 0 outside the cone."""
    axis, one_minus, outside = _cone(p, center, radius)
    # A little slack: directions that reach the mesh are strictly inside the cone,
    # but 1 - cos of a direction near the rim carries float32 rounding (~1e-7).
    inside_cone = 1.0 - dot(direction, axis) <= one_minus * (1.0 + 2.0**-10) + 2.0**-23
    pdf_cone = jnp.where(inside_cone, 1.0 / (2.0 * math.pi * one_minus), 0.0)
    return jnp.where(outside, pdf_cone, 1.0 / (4.0 * math.pi))
