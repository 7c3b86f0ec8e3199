"""The isotropic GGX (Trowbridge-Reitz) microfacet distribution: normal density D,
Smith masking G1, masking-shadowing G, and sampling of the visible normals.

All directions are in the local shading frame (z = macro-surface normal) and are
unit vectors; `alpha` is the GGX roughness (the scene's ``roughness``), one value
per row, broadcasting against the leading axes of the directions.

Conventions:

- ``D(m)`` is normalised in projected form, ``int D(m) cos(theta_m) dw_m = 1``.
- ``G`` is the *height-correlated* Smith function ``1 / (1 + Lambda(wi) + Lambda(wo))``
  (Heitz 2014, "Understanding the masking-shadowing function", eq. 99).  The
  separable product ``G1(wi) G1(wo)`` (Mitsuba 3's default,
  :func:`ggx_g_separable`) ignores that a facet masked from `wi` is likely also
  shadowed from `wo` when both are low, so it over-darkens rough surfaces at grazing
  angles; the correlated form is what the microsurface model actually implies, is
  just as symmetric (so the BSDF stays reciprocal) and costs the same.
- Every formula is written without tan(theta): ``G1 = 2 |z| / (|z| + sqrt(z^2 +
  alpha^2 (x^2 + y^2)))`` stays finite and exact at grazing angles in float32, where
  ``tan^2`` would be inf.
- `alpha` is clamped to :data:`ALPHA_MIN` from below.  Below it the lobe is narrower
  than float32 directions can resolve around the normal and ``1 / alpha^4`` terms in
  the gradients approach overflow; a material this smooth should use the delta
  (smooth) lobe instead (see :mod:`jaxrt.bsdfs.conductor`).

Sampling follows Heitz 2018, "Sampling the GGX distribution of visible normals"
(JCGT 7(4)), with Shirley-Chiu's concentric disc in place of the polar map (better
stratification, as in Mitsuba 3); :func:`ggx_visible_to_square` is its inverse.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from jaxrt.vecmath import as_float, dot, normalize, safe_div, safe_sqrt
from jaxrt.sampling.warp import square_to_uniform_disk_concentric, uniform_disk_to_square_concentric

__all__ = [
    "ALPHA_MIN",
    "ggx_d",
    "ggx_g1",
    "ggx_g",
    "ggx_g_separable",
    "sample_ggx_visible",
    "ggx_visible_pdf",
    "ggx_visible_to_square",
]

ALPHA_MIN = 1e-4


def _alpha(alpha: ArrayLike, like: Array) -> Array:
    return jnp.maximum(jnp.asarray(alpha, dtype=like.dtype), ALPHA_MIN)


def _smith_root(w: Array, alpha: Array) -> Array:
    """sqrt(z^2 + alpha^2 (x^2 + y^2)) = |z| sqrt(1 + alpha^2 tan^2) = |z| (1 + 2 Lambda)."""
    z = w[..., 2]
    return safe_sqrt(z * z + alpha * alpha * (w[..., 0] ** 2 + w[..., 1] ** 2))


def _smith_denominator(w: Array, alpha: Array) -> Array:
    """|z| + sqrt(z^2 + alpha^2 (x^2 + y^2)) = 2 |z| (1 + Lambda): G1 = 2 |z| / this."""
    return jnp.abs(w[..., 2]) + _smith_root(w, alpha)


def smith_g1_from_root(w: Array, m: Array, root: Array) -> Array:
    """Smith masking ``1 / (1 + Lambda(w))`` for any distribution, given its ``root =
    |z| (1 + 2 Lambda(w))``: ``G1 = 2 |z| / (|z| + root)``, times the side condition
    ``(w . m) (w . n) > 0``.  Written without tan(theta), so it stays exact at grazing
    angles (GGX's and Beckmann's G1 both use it)."""
    z = jnp.abs(w[..., 2])
    return jnp.where(dot(w, m) * w[..., 2] > 0, safe_div(2 * z, z + root), 0)


def smith_g_from_roots(wi: Array, wo: Array, m: Array, root_i: Array, root_o: Array) -> Array:
    """Height-correlated Smith ``1 / (1 + Lambda(wi) + Lambda(wo))`` from the two roots
    (see :func:`smith_g1_from_root`), as ``2 |zi| |zo| / (|zo| root_i + |zi| root_o)``;
    symmetric, 0 when either direction is grazing, both side conditions applied."""
    zi, zo = jnp.abs(wi[..., 2]), jnp.abs(wo[..., 2])
    g = safe_div(2 * zi * zo, zo * root_i + zi * root_o)
    visible = (dot(wi, m) * wi[..., 2] > 0) & (dot(wo, m) * wo[..., 2] > 0)
    return jnp.where(visible, g, 0)


def ggx_d(m: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
    """GGX density of microfacet normals, per steradian of `m`.

    ``D(m) = alpha^2 / (pi (x^2 + y^2 + alpha^2 z^2)^2)`` for ``z > 0`` (the usual
    ``1 / (pi alpha^2 cos^4 (1 + tan^2 / alpha^2)^2)`` multiplied through by cos^4).

    **Arguments:**

    - `m`: (..., 3) unit microfacet normals.
    - `alpha`: (...) GGX roughness.

    **Returns:** (...) the density; 0 for normals below the horizon.  Normals on
    the horizon keep the limit from above, so the density is continuous on the
    closed hemisphere (quadrature nodes on its rim count).
    """
    m = as_float(m)
    a = _alpha(alpha, m)
    a2 = a * a
    z = m[..., 2]
    denom = m[..., 0] ** 2 + m[..., 1] ** 2 + a2 * z * z
    d = safe_div(a2, math.pi * denom * denom)
    return jnp.where(z >= 0, d, 0)


def ggx_g1(
    w: Float[ArrayLike, "... 3"], m: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."]
) -> Float[Array, "..."]:
    """Smith masking of microfacets of normal `m` seen from `w`.

    ``G1 = 1 / (1 + Lambda(w))`` with GGX's ``Lambda = (sqrt(1 + alpha^2 tan^2) - 1) / 2``,
    times the side condition ``(w . m) (w . n) > 0`` (a facet seen from its back, or
    from below the macro-surface, is masked).

    **Arguments:**

    - `w`: (..., 3) unit direction.
    - `m`: (..., 3) unit microfacet normal.
    - `alpha`: (...) GGX roughness.

    **Returns:** (...) masking in [0, 1].
    """
    w = as_float(w)
    m = jnp.asarray(m, dtype=w.dtype)
    return smith_g1_from_root(w, m, _smith_root(w, _alpha(alpha, w)))


def ggx_g(
    wi: Float[ArrayLike, "... 3"],
    wo: Float[ArrayLike, "... 3"],
    m: Float[ArrayLike, "... 3"],
    alpha: Float[ArrayLike, "..."],
) -> Float[Array, "..."]:
    """Height-correlated Smith masking-shadowing ``1 / (1 + Lambda(wi) + Lambda(wo))``.

    Written as ``2 |zi| |zo| / (|zo| s_i + |zi| s_o)`` with ``s = sqrt(z^2 + alpha^2
    (x^2 + y^2))``, which is 0 (not 0/0) when one direction is grazing.  Symmetric in
    `wi` and `wo`.  Both side conditions of :func:`ggx_g1` apply.

    **Arguments:**

    - `wi`, `wo`: (..., 3) unit directions.
    - `m`: (..., 3) unit microfacet normal.
    - `alpha`: (...) GGX roughness.

    **Returns:** (...) masking-shadowing in [0, 1].
    """
    wi = as_float(wi)
    wo = jnp.asarray(wo, dtype=wi.dtype)
    m = jnp.asarray(m, dtype=wi.dtype)
    a = _alpha(alpha, wi)
    return smith_g_from_roots(wi, wo, m, _smith_root(wi, a), _smith_root(wo, a))


def ggx_g_separable(
    wi: Float[ArrayLike, "... 3"],
    wo: Float[ArrayLike, "... 3"],
    m: Float[ArrayLike, "... 3"],
    alpha: Float[ArrayLike, "..."],
) -> Float[Array, "..."]:
    """Separable Smith masking-shadowing ``G1(wi, m) G1(wo, m)`` (Mitsuba 3's choice),
    for comparisons against it.  Arguments and returns as :func:`ggx_g`."""
    return ggx_g1(wi, m, alpha) * ggx_g1(wo, m, alpha)


def _visible_frame(wi: Array, a: Array) -> tuple[Array, Array, Array]:
    """The stretched view direction and an orthonormal basis (t1, t2) of its disc."""
    vh = normalize(jnp.stack([a * wi[..., 0], a * wi[..., 1], wi[..., 2]], axis=-1))
    lensq = vh[..., 0] ** 2 + vh[..., 1] ** 2
    inv_len = jnp.where(lensq > 0, 1 / jnp.sqrt(jnp.where(lensq > 0, lensq, 1)), 0)
    zero = jnp.zeros_like(lensq)
    # At normal incidence any tangent works; the +x axis keeps the map continuous there.
    t1 = jnp.where(
        (lensq > 0)[..., None],
        jnp.stack([-vh[..., 1] * inv_len, vh[..., 0] * inv_len, zero], axis=-1),
        jnp.stack([jnp.ones_like(lensq), zero, zero], axis=-1),
    )
    t2 = jnp.cross(vh, t1)
    return vh, t1, t2


def sample_ggx_visible(
    wi: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."], u: Float[ArrayLike, "... 2"]
) -> Float[Array, "... 3"]:
    """Sample a microfacet normal from the distribution of normals visible from `wi`.

    Heitz 2018: stretch `wi` into the configuration where alpha = 1, sample the
    projected area of the hemisphere of that configuration (a disc, of which the
    half that is partly hidden is squashed), lift back onto the hemisphere and
    unstretch.  The density is :func:`ggx_visible_pdf`.

    **Arguments:**

    - `wi`: (..., 3) unit view directions with ``z >= 0`` (flip the frame for a
      direction below the surface).
    - `alpha`: (...) GGX roughness.
    - `u`: (..., 2) uniform samples in [0, 1)^2.

    **Returns:** (..., 3) unit microfacet normals with ``z >= 0``.
    """
    wi = as_float(wi)
    u = jnp.asarray(u, dtype=wi.dtype)
    a = _alpha(alpha, wi)
    vh, t1, t2 = _visible_frame(wi, a)
    p = square_to_uniform_disk_concentric(u)
    p1, p2 = p[..., 0], p[..., 1]
    s = 0.5 * (1 + vh[..., 2])
    p2 = (1 - s) * safe_sqrt(1 - p1 * p1) + s * p2
    lift = safe_sqrt(1 - p1 * p1 - p2 * p2)
    nh = p1[..., None] * t1 + p2[..., None] * t2 + lift[..., None] * vh
    return normalize(jnp.stack([a * nh[..., 0], a * nh[..., 1], jnp.maximum(nh[..., 2], 0)], axis=-1))


def ggx_visible_pdf(
    wi: Float[ArrayLike, "... 3"], m: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."]
) -> Float[Array, "..."]:
    """Density of :func:`sample_ggx_visible`: ``G1(wi, m) max(0, wi . m) D(m) / cos(theta_i)``.

    Evaluated as ``2 max(0, wi . m) D(m) / (|zi| + sqrt(zi^2 + alpha^2 (xi^2 + yi^2)))``
    (the ``cos(theta_i)`` of G1 cancels), which is finite at grazing `wi` and there
    equals the limit of the distribution of visible normals; that limit still
    integrates to 1.

    **Arguments:**

    - `wi`: (..., 3) unit view directions (0 density for ``z < 0``).
    - `m`: (..., 3) unit microfacet normals.
    - `alpha`: (...) GGX roughness.

    **Returns:** (...) density per steradian of `m`.
    """
    wi = as_float(wi)
    m = jnp.asarray(m, dtype=wi.dtype)
    a = _alpha(alpha, wi)
    cos_im = dot(wi, m)
    pdf = safe_div(2 * cos_im * ggx_d(m, a), _smith_denominator(wi, a))
    return jnp.where((cos_im > 0) & (wi[..., 2] >= 0), pdf, 0)


def ggx_visible_to_square(
    wi: Float[ArrayLike, "... 3"], m: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."]
) -> Float[Array, "... 2"]:
    """Inverse of :func:`sample_ggx_visible`: the sample `u` that produces `m`.

    **Arguments:**

    - `wi`: (..., 3) unit view directions with ``z >= 0``.
    - `m`: (..., 3) unit microfacet normals visible from `wi`.
    - `alpha`: (...) GGX roughness.

    **Returns:** (..., 2) samples in [0, 1]^2.
    """
    wi = as_float(wi)
    m = jnp.asarray(m, dtype=wi.dtype)
    a = _alpha(alpha, wi)
    vh, t1, t2 = _visible_frame(wi, a)
    nh = normalize(jnp.stack([m[..., 0] / a, m[..., 1] / a, m[..., 2]], axis=-1))
    p1 = dot(nh, t1)
    p2 = dot(nh, t2)
    # s = (1 + vh.z) / 2 >= 1/2 for wi on the upper hemisphere, so the division is safe.
    s = 0.5 * (1 + vh[..., 2])
    p2 = (p2 - (1 - s) * safe_sqrt(1 - p1 * p1)) / s
    return uniform_disk_to_square_concentric(jnp.stack([p1, p2], axis=-1))
