"""Sampling points on emissive triangles, and converting their pdf to solid angle.

An area light is sampled by picking a point on one of its triangles uniformly by
area (:func:`sample_triangle`, density ``1 / area`` per unit area); next event
estimation needs that density per unit solid angle seen from the shading point
(:func:`area_to_solid_angle_pdf`), which is also the density a BSDF-sampled ray that
hits the triangle is weighed against in MIS.

Conventions: a triangle is (3, 3) vertices ``v0, v1, v2`` (rows); its geometric
normal is ``normalize(cross(v1 - v0, v2 - v0))``, the front side of a
counter-clockwise face (the scene loader's winding).  Whether the light emits on the
side facing the shading point is the emitter's business (``area_two_sided``), not the
sampler's: the pdfs here are symmetric in the normal's sign.

Everything is plain ``jax.numpy``, batched over a leading axis, float32, with
double-``where`` guards so degenerate (zero-area) triangles and grazing or coincident
points give finite values and finite gradients.  Sampled points and pdfs are
differentiable functions of the vertices and of `u`; an estimator that needs them
detached applies ``stop_gradient`` itself.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from jaxrt.vecmath import dot, safe_sqrt

__all__ = ["triangle_area", "sample_triangle", "triangle_to_square", "area_to_solid_angle_pdf"]


def _cross_and_area(v: Array) -> tuple[Array, Array]:
    """(..., 3) un-normalised cross(e1, e2) and (...) its half length (the area)."""
    c = jnp.cross(v[..., 1, :] - v[..., 0, :], v[..., 2, :] - v[..., 0, :])
    return c, 0.5 * safe_sqrt(dot(c, c))


def triangle_area(v: Float[ArrayLike, "... 3 3"]) -> Float[Array, "..."]:
    """Area of triangles.

    **Arguments:**

    - `v`: (..., 3, 3) vertices (rows v0, v1, v2).

    **Returns:** (...) areas (0 for degenerate triangles, with a finite gradient).
    """
    return _cross_and_area(jnp.asarray(v, jnp.float32))[1]


def sample_triangle(
    v: Float[ArrayLike, "n 3 3"], u: Float[ArrayLike, "n 2"]
) -> tuple[Float[Array, "n 3"], Float[Array, "n 3"], Float[Array, " n"]]:
    """Uniform point on triangles by area (the square-root warp).

    With ``s = sqrt(u0)`` the barycentrics are ``b0 = 1 - s``, ``b1 = u1 s``,
    ``b2 = (1 - u1) s``: ``s`` is distributed with density 2 s, which is how the
    triangle's width grows away from ``v0``, and ``u1`` slides along the cross-section.

    **Arguments:**

    - `v`: (n, 3, 3) vertices (rows v0, v1, v2).
    - `u`: (n, 2) uniform samples in [0, 1)^2.

    **Returns:** ``(p, n_geo, area_pdf)``: (n, 3) points on the triangles, (n, 3) unit
    geometric normals ``normalize(cross(v1 - v0, v2 - v0))`` (0 for degenerate
    triangles), (n,) density per unit area ``1 / area`` (0 for degenerate triangles).
    """
    v = jnp.asarray(v, jnp.float32)
    u = jnp.asarray(u, jnp.float32)
    s = safe_sqrt(u[..., 0])
    b1 = u[..., 1] * s
    b2 = s - b1
    b0 = 1 - s
    p = b0[..., None] * v[..., 0, :] + b1[..., None] * v[..., 1, :] + b2[..., None] * v[..., 2, :]
    c, area = _cross_and_area(v)
    ok = area > 0
    n_geo = jnp.where(ok[..., None], c / jnp.where(ok, 2 * area, 1)[..., None], 0)
    area_pdf = jnp.where(ok, 1 / jnp.where(ok, area, 1), 0)
    return p, n_geo, area_pdf


def triangle_to_square(v: Float[ArrayLike, "n 3 3"], p: Float[ArrayLike, "n 3"]) -> Float[Array, "n 2"]:
    """Inverse of :func:`sample_triangle`: the sample that maps to a point.

    The point's barycentrics are those of its projection onto the triangle's plane,
    so points slightly off the plane (float rounding) are accepted.
    At ``v0`` (``s = 0``) every ``u1`` maps to the same point; 0 is returned there.

    **Arguments:**

    - `v`: (n, 3, 3) non-degenerate triangles.
    - `p`: (n, 3) points on them.

    **Returns:** (n, 2) samples in [0, 1]^2.
    """
    v = jnp.asarray(v, jnp.float32)
    p = jnp.asarray(p, jnp.float32)
    e1 = v[..., 1, :] - v[..., 0, :]
    e2 = v[..., 2, :] - v[..., 0, :]
    d = p - v[..., 0, :]
    # Cramer's rule through the normal: |n|^2 comes straight from the cross product,
    # so slivers do not lose precision the way the normal equations' determinant
    # d11 d22 - d12^2 does.  An off-plane component of d drops out.
    n = jnp.cross(e1, e2)
    n2 = dot(n, n)
    ok = n2 > 0
    inv_n2 = jnp.where(ok, 1 / jnp.where(ok, n2, 1), 0)
    b1 = dot(jnp.cross(d, e2), n) * inv_n2
    b2 = dot(jnp.cross(e1, d), n) * inv_n2
    s = jnp.clip(b1 + b2, 0, 1)
    nonzero = s > 0
    u1 = jnp.where(nonzero, b1 / jnp.where(nonzero, s, 1), 0)
    return jnp.stack([s * s, jnp.clip(u1, 0, 1)], axis=-1)


def area_to_solid_angle_pdf(
    pdf_area: Float[ArrayLike, " n"],
    ref_point: Float[ArrayLike, "n 3"],
    p: Float[ArrayLike, "n 3"],
    n_light: Float[ArrayLike, "n 3"],
) -> Float[Array, " n"]:
    """Convert a density per unit area at `p` to one per unit solid angle at `ref_point`.

    ``pdf_omega = pdf_area * |p - ref|^2 / |cos theta_light|`` with
    ``cos theta_light = dot(n_light, normalize(ref - p))``: a patch dA at distance d,
    tilted by theta, subtends ``dA |cos theta| / d^2`` steradians.  Seen edge-on
    (cos = 0) or from the point itself (d = 0) the patch subtends no solid angle and
    the density is returned as 0 (these directions are never sampled with a finite
    density), with a finite gradient.

    **Arguments:**

    - `pdf_area`: (n,) density per unit area of the sampled points.
    - `ref_point`: (n, 3) the shading points.
    - `p`: (n, 3) the points on the light.
    - `n_light`: (n, 3) unit normals of the light at `p` (either sign).

    **Returns:** (n,) density per steradian.
    """
    pdf_area = jnp.asarray(pdf_area, jnp.float32)
    d = jnp.asarray(p, jnp.float32) - jnp.asarray(ref_point, jnp.float32)
    n_light = jnp.asarray(n_light, jnp.float32)
    dist2 = dot(d, d)
    # |cos| * d = |dot(n, d)|, so pdf = pdf_area * d^3 / |dot(n, d)|: one division.
    abs_dot = jnp.abs(dot(n_light, d))
    ok = (abs_dot > 0) & (dist2 > 0)
    safe_dist2 = jnp.where(ok, dist2, 1)
    return jnp.where(ok, pdf_area * safe_dist2 * jnp.sqrt(safe_dist2) / jnp.where(ok, abs_dot, 1), 0)
