"""The isotropic Beckmann microfacet distribution: normal density D, exact Smith
masking G1, masking-shadowing G (height-correlated or separable), and exact sampling
of the visible normals with its inverse.

The API mirrors :mod:`jaxrt.bsdfs.microfacet` (GGX) function for function, with the
same conventions: local shading frame, unit vectors, `alpha` per row clamped to
:data:`~jaxrt.bsdfs.microfacet.ALPHA_MIN`, ``D`` normalised in projected form,
directions below the horizon or facets seen from behind masked.

**Smith masking.**  ``Lambda(a) = (erf(a) - 1) / 2 + exp(-a^2) / (2 a sqrt(pi))`` with
``a = 1 / (alpha tan(theta))``, exact (Heitz 2014, "Understanding the
masking-shadowing function", eq. 72).  Every formula uses the "Smith root"
``|z| (1 + 2 Lambda) = |z| erf(a) + s exp(-a^2) / sqrt(pi)`` with ``s = alpha
sqrt(x^2 + y^2)`` and ``a = |z| / s``: a sum of two non-negative terms (no
cancellation), finite at grazing angles (``z = 0`` gives ``s / sqrt(pi)``) and at
normal incidence (``s = 0`` gives ``|z|``), as GGX's ``sqrt(z^2 + alpha^2 (x^2 +
y^2))`` is.  Then ``G1 = 2 |z| / (|z| + root)``, the correlated ``G = 2 |zi| |zo| /
(|zo| root_i + |zi| root_o)`` and the visible-normal pdf ``2 (wi . m) D(m) / (|zi| +
root_i)``, exactly as for GGX.

The exact Lambda is used rather than Mitsuba 3's rational fit of G1 (Walter et al.
2007: ``(3.535 a + 2.181 a^2) / (1 + 2.276 a + 2.577 a^2)`` for ``a < 1.6``, else 1),
because the sampler below draws the *exact* distribution of visible normals, and only
the exact G1 makes :func:`beckmann_visible_pdf` the density it samples (the pdf
integrates to 1, the chi-square test passes, and ``eval / pdf`` is the sample
weight).  Measured in float64 over ``a`` in (0, 1e3): the fit's G1 differs from the
exact one by at most 0.34 % relative (at ``a ~ 0.8``, about 57 deg at ``alpha = 1``),
below 0.1 % for ``a > 1.6`` (where the fit is exactly 1 and the exact G1 is above
0.999), and the absolute difference is at most 1.3e-3.  A rough Beckmann lobe here
therefore differs from Mitsuba's by at most ~0.7 % (two G1 factors) in value, and its
pdf by at most 0.34 %.

**Sampling.**  Heitz and d'Eon 2014 ("Importance sampling microfacet-based BSDFs
using the distribution of visible normals"): stretch `wi` into the alpha = 1
configuration, draw the visible slope along the view's azimuth by inverting its CDF

    F(b) = (z (1 + b) + r exp(-erfinv(b)^2) / sqrt(pi)) / (z (1 + c) + r exp(-cot^2) / sqrt(pi))

in the erf domain ``b = erf(slope)`` on ``[-1, c = erf(cot(theta))]`` (Jakob 2014's
parametrisation, as in Mitsuba 3, but written with the stretched view's ``z =
cos(theta)`` and ``r = sin(theta)`` instead of ``tan`` and ``cot`` so that it is finite
from normal to grazing incidence), draw the other slope from the Gaussian
``erfinv(2 u - 1)``, rotate, unstretch and turn the slope into a normal.  The CDF is
inverted by a bracketed Newton iteration (a bisection step whenever Newton leaves the
bracket) started from Mitsuba's analytic grazing-angle guess; :data:`NEWTON_STEPS`
(per dtype) steps reach the dtype's precision.  Mitsuba runs three unguarded Newton steps, so its
sampler is approximate; this one is exact to rounding.
:func:`beckmann_visible_to_square` is the inverse (the CDF evaluated forward).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import jax.scipy.special as jsp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from jaxrt.vecmath import as_float, dot, normalize, safe_div, safe_sqrt
from jaxrt.bsdfs.microfacet import ALPHA_MIN, smith_g1_from_root, smith_g_from_roots

__all__ = [
    "NEWTON_STEPS",
    "beckmann_d",
    "beckmann_smith_root",
    "beckmann_g1",
    "beckmann_g",
    "beckmann_g_separable",
    "sample_beckmann_visible",
    "beckmann_visible_pdf",
    "beckmann_visible_to_square",
]

# Newton steps per dtype.  From Mitsuba's guess the largest deviation of the sampled
# normal from a 10-step float64 solution (65,536 samples, alpha 1e-3 .. 2) was 1.7e-5
# after 4 steps, 5.9e-9 after 5 and 4.7e-14 after 6: 5 steps are below float32's own
# rounding (3.4e-5 there), 7 below float64's.  Each step costs ~110 ns per sample on
# the CPU (two erfinv-sized polynomials), a quarter of the sampler at 8 steps.
NEWTON_STEPS = {"float32": 5, "float64": 7}
_INV_SQRT_PI = 1 / math.sqrt(math.pi)
# Beyond a = 30, erf(a) is 1 and exp(-a^2) is 0 in float32 (and float64 to 1e-390).
_A_MAX = 30.0
# exp(-80) ~ 2e-35: below it D is 0 in float32; cutting there keeps z^4 normal.
_EXPONENT_MAX = 80.0


def _alpha(alpha: ArrayLike, like: Array) -> Array:
    return jnp.maximum(jnp.asarray(alpha, dtype=like.dtype), ALPHA_MIN)


def _root(z: Array, s: Array) -> Array:
    """``z erf(z / s) + s exp(-(z / s)^2) / sqrt(pi)`` for ``z, s >= 0``, finite with
    finite gradients everywhere (``z`` when ``z / s`` is beyond :data:`_A_MAX`)."""
    large = s * _A_MAX <= z
    s_ = jnp.where(large, 1, s)
    a = jnp.where(large, 0, z) / s_
    return jnp.where(large, z, z * jsp.erf(a) + s_ * jnp.exp(-a * a) * _INV_SQRT_PI)


def beckmann_smith_root(w: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
    """``|z| (1 + 2 Lambda(w))``, the quantity every masking formula is written in.

    **Arguments:** `w` (..., 3) unit directions; `alpha` (...) Beckmann roughness.

    **Returns:** (...) non-negative; ``|z|`` at normal incidence, ``alpha |sin| /
    sqrt(pi)`` at grazing incidence.
    """
    w = as_float(w)
    a = _alpha(alpha, w)
    s = a * safe_sqrt(w[..., 0] ** 2 + w[..., 1] ** 2)
    return _root(jnp.abs(w[..., 2]), s)


def beckmann_d(m: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
    """Beckmann density of microfacet normals, per steradian of `m`.

    ``D(m) = exp(-tan^2 / alpha^2) / (pi alpha^2 cos^4)`` for ``z > 0``, written as
    ``exp(-(x^2 + y^2) / (alpha^2 z^2)) / (pi alpha^2 z^4)``.

    **Arguments:** `m` (..., 3) unit microfacet normals; `alpha` (...) roughness.

    **Returns:** (...) the density; 0 on and below the horizon (its limit there).
    """
    m = as_float(m)
    a2 = _alpha(alpha, m) ** 2
    z2 = m[..., 2] ** 2
    r2 = m[..., 0] ** 2 + m[..., 1] ** 2
    ok = (m[..., 2] > 0) & (r2 < _EXPONENT_MAX * a2 * z2)
    z2_ = jnp.where(ok, z2, 1)
    d = jnp.exp(-r2 / (a2 * z2_)) / (math.pi * a2 * z2_ * z2_)
    return jnp.where(ok, d, 0)


def beckmann_g1(
    w: Float[ArrayLike, "... 3"], m: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."]
) -> Float[Array, "..."]:
    """Exact Smith masking ``1 / (1 + Lambda(w))`` of facets `m` seen from `w`, times the
    side condition ``(w . m) (w . n) > 0``.

    **Arguments:** `w`, `m` (..., 3) unit vectors; `alpha` (...) roughness.

    **Returns:** (...) masking in [0, 1].
    """
    w = as_float(w)
    m = jnp.asarray(m, dtype=w.dtype)
    return smith_g1_from_root(w, m, beckmann_smith_root(w, alpha))


def beckmann_g(
    wi: Float[ArrayLike, "... 3"],
    wo: Float[ArrayLike, "... 3"],
    m: Float[ArrayLike, "... 3"],
    alpha: Float[ArrayLike, "..."],
) -> Float[Array, "..."]:
    """Height-correlated Smith masking-shadowing ``1 / (1 + Lambda(wi) + Lambda(wo))``,
    as ``2 |zi| |zo| / (|zo| root_i + |zi| root_o)``; symmetric, 0 when either
    direction is grazing, both side conditions of :func:`beckmann_g1` applied.

    **Arguments:** `wi`, `wo`, `m` (..., 3) unit vectors; `alpha` (...) roughness.

    **Returns:** (...) masking-shadowing in [0, 1].
    """
    wi = as_float(wi)
    wo = jnp.asarray(wo, dtype=wi.dtype)
    m = jnp.asarray(m, dtype=wi.dtype)
    return smith_g_from_roots(wi, wo, m, beckmann_smith_root(wi, alpha), beckmann_smith_root(wo, alpha))


def beckmann_g_separable(
    wi: Float[ArrayLike, "... 3"],
    wo: Float[ArrayLike, "... 3"],
    m: Float[ArrayLike, "... 3"],
    alpha: Float[ArrayLike, "..."],
) -> Float[Array, "..."]:
    """Separable Smith masking-shadowing ``G1(wi, m) G1(wo, m)`` (Mitsuba 3's form).
    Arguments and returns as :func:`beckmann_g`."""
    return beckmann_g1(wi, m, alpha) * beckmann_g1(wo, m, alpha)


def _stretched_view(wi: Array, a: Array) -> tuple[Array, Array, Array, Array]:
    """Cosine z, sine r and azimuth (cos_phi, sin_phi) of `wi` stretched to alpha = 1."""
    v = normalize(jnp.stack([a * wi[..., 0], a * wi[..., 1], wi[..., 2]], axis=-1))
    z = jnp.maximum(v[..., 2], 0)
    r = safe_sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)
    has_azimuth = r > 0
    r_ = jnp.where(has_azimuth, r, 1)
    cos_phi = jnp.where(has_azimuth, v[..., 0] / r_, 1)
    sin_phi = jnp.where(has_azimuth, v[..., 1] / r_, 0)
    return z, r, cos_phi, sin_phi


def _erf_bounds(dtype) -> tuple[float, float]:
    """The open interval (-1, 1) in `dtype`, where erfinv is finite."""
    eps = float(np.finfo(dtype).epsneg)
    return -1 + eps, 1 - eps


def _cdf_terms(z: Array, r: Array, b: Array) -> tuple[Array, Array]:
    """``z (1 + b) + r exp(-x^2) / sqrt(pi)`` and its derivative ``z - r x`` in b, x = erfinv(b)."""
    x = jsp.erfinv(b)
    return z * (1 + b) + r * jnp.exp(-x * x) * _INV_SQRT_PI, z - r * x


def sample_beckmann_visible(
    wi: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."], u: Float[ArrayLike, "... 2"]
) -> Float[Array, "... 3"]:
    """Sample a microfacet normal from the Beckmann distribution of normals visible from `wi`.

    **Arguments:**

    - `wi`: (..., 3) unit view directions with ``z >= 0``.
    - `alpha`: (...) Beckmann roughness.
    - `u`: (..., 2) uniform samples in [0, 1)^2.

    **Returns:** (..., 3) unit microfacet normals with ``z > 0``; density
    :func:`beckmann_visible_pdf`.
    """
    wi = as_float(wi)
    u = jnp.asarray(u, dtype=wi.dtype)
    a = _alpha(alpha, wi)
    z, r, cos_phi, sin_phi = _stretched_view(wi, a)
    lo_b, hi_b = _erf_bounds(wi.dtype)
    # c = erf(cot(theta)), the largest visible slope in the erf domain.
    c = jnp.clip(jsp.erf(safe_div(z, r) + jnp.where(r > 0, 0, _A_MAX)), lo_b, hi_b)
    total = _root(z, r) + z  # the CDF's normaliser z (1 + c) + r exp(-cot^2) / sqrt(pi)
    target = u[..., 0] * total
    # Mitsuba's initial guess: the exact inverse at grazing incidence (z = 0).
    u0 = jnp.clip(u[..., 0], 1e-12, 1)
    b = c - (c + 1) * jsp.erf(safe_sqrt(-jnp.log(u0)))
    lo, hi = jnp.full_like(c, -1), c

    def newton(_, bracket):
        b, lo, hi = bracket
        outside = ~((b >= lo) & (b <= hi))
        b = jnp.clip(jnp.where(outside, 0.5 * (lo + hi), b), lo_b, hi_b)
        value, derivative = _cdf_terms(z, r, b)
        value = value - target
        lo = jnp.where(value <= 0, b, lo)
        hi = jnp.where(value > 0, b, hi)
        return b - safe_div(value, derivative), lo, hi

    # A loop, not unrolled steps: XLA's CPU backend fused the unrolled steps into one
    # huge loop body that ran 5.7x slower than the loop's small one (10.0 against
    # 1.75 ms for 8192 samples at 5 steps).
    steps = NEWTON_STEPS.get(jnp.dtype(wi.dtype).name, max(NEWTON_STEPS.values()))
    b, lo, hi = jax.lax.fori_loop(0, steps, newton, (b, lo, hi))
    b = jnp.clip(jnp.where((b >= lo) & (b <= hi), b, 0.5 * (lo + hi)), lo_b, hi_b)
    slope_x = jsp.erfinv(b)
    slope_y = jsp.erfinv(jnp.clip(2 * u[..., 1] - 1, lo_b, hi_b))
    sx = a * (cos_phi * slope_x - sin_phi * slope_y)
    sy = a * (sin_phi * slope_x + cos_phi * slope_y)
    return normalize(jnp.stack([-sx, -sy, jnp.ones_like(sx)], axis=-1))


def beckmann_visible_pdf(
    wi: Float[ArrayLike, "... 3"], m: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."]
) -> Float[Array, "..."]:
    """Density of :func:`sample_beckmann_visible`: ``G1(wi, m) max(0, wi . m) D(m) / cos(theta_i)``,
    evaluated as ``2 max(0, wi . m) D(m) / (|zi| + root_i)`` (finite at grazing `wi`).

    **Arguments:** `wi` (..., 3) view directions (0 density for ``z < 0``); `m` (..., 3)
    normals; `alpha` (...) roughness.

    **Returns:** (...) density per steradian of `m`.
    """
    wi = as_float(wi)
    m = jnp.asarray(m, dtype=wi.dtype)
    cos_im = dot(wi, m)
    den = jnp.abs(wi[..., 2]) + beckmann_smith_root(wi, alpha)
    pdf = safe_div(2 * cos_im * beckmann_d(m, alpha), den)
    return jnp.where((cos_im > 0) & (wi[..., 2] >= 0), pdf, 0)


def beckmann_visible_to_square(
    wi: Float[ArrayLike, "... 3"], m: Float[ArrayLike, "... 3"], alpha: Float[ArrayLike, "..."]
) -> Float[Array, "... 2"]:
    """Inverse of :func:`sample_beckmann_visible`: the sample `u` that produces `m`.

    **Arguments:** `wi` (..., 3) with ``z >= 0``; `m` (..., 3) normals visible from
    `wi` with ``z > 0``; `alpha` (...) roughness.

    **Returns:** (..., 2) samples in [0, 1]^2.
    """
    wi = as_float(wi)
    m = jnp.asarray(m, dtype=wi.dtype)
    a = _alpha(alpha, wi)
    z, r, cos_phi, sin_phi = _stretched_view(wi, a)
    sx = safe_div(-m[..., 0], a * m[..., 2])
    sy = safe_div(-m[..., 1], a * m[..., 2])
    slope_x = cos_phi * sx + sin_phi * sy
    slope_y = -sin_phi * sx + cos_phi * sy
    b = jsp.erf(slope_x)
    value = z * (1 + b) + r * jnp.exp(-slope_x * slope_x) * _INV_SQRT_PI
    u0 = safe_div(value, _root(z, r) + z)
    u1 = 0.5 * (1 + jsp.erf(slope_y))
    return jnp.clip(jnp.stack([u0, u1], axis=-1), 0, 1)
