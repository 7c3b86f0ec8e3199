"""Pixel reconstruction filters, applied by filter importance sampling.

A filter ``f(x, y) = f1(x) f1(y)`` weighs radiance around a pixel centre (offsets in
pixels).  Instead of splatting every sample into all pixels the filter covers
(Mitsuba's film does that), each camera sample's offset from its pixel's centre is
drawn from the normalised filter and the sample counts in its own pixel only, with
weight 1.  Its expected value is then the filtered image exactly (``integral f1 = 1``
after normalisation): an unbiased estimate of the same image Mitsuba converges to,
with pixels that stay independent (each owns its samples).  Filters with negative
lobes could not be sampled this way; the Gaussian has none.

``gaussian`` is Mitsuba 3's ``gaussian`` rfilter: ``f1(x) = max(0, exp(-x^2 / (2 s^2))
- exp(-r^2 / (2 s^2)))`` on ``|x| < r = 4 s``.  The sampler tabulates ``f1`` at
``TABLE_SEGMENTS + 1`` equally spaced nodes over ``[-r, r]`` and samples the
piecewise-linear interpolation of those values exactly (inverting its piecewise
quadratic CDF), so the density drawn is :func:`filter_offset_pdf`: the filter up
to interpolation error below 1e-5 relative.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

__all__ = [
    "FILTERS",
    "TABLE_SEGMENTS",
    "gaussian_filter",
    "filter_table",
    "sample_filter_offset",
    "filter_offset_pdf",
    "gaussian_filter_cdf",
]

FILTERS = ("box", "gaussian")
TABLE_SEGMENTS = 1024
GAUSSIAN_RADIUS_STDDEVS = 4.0  # Mitsuba 3: radius = 4 stddev


def gaussian_filter(x: Float[ArrayLike, "..."], stddev: float) -> np.ndarray:
    """Mitsuba 3's 1-D Gaussian filter value (not normalised) at offsets `x` (pixels)."""
    x = np.asarray(x, np.float64)
    radius = GAUSSIAN_RADIUS_STDDEVS * stddev
    value = np.exp(-(x**2) / (2 * stddev**2)) - np.exp(-(radius**2) / (2 * stddev**2))
    return np.where(np.abs(x) < radius, np.maximum(value, 0.0), 0.0)


def filter_table(stddev: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The tabulated Gaussian of `stddev` pixels, normalised.

    **Returns:** ``(pdf, cdf, radius)``: (TABLE_SEGMENTS + 1,) float32 density (per
    pixel) and cumulative distribution at the nodes ``-r + 2 r k / TABLE_SEGMENTS``,
    and the radius ``r`` in pixels.  The density between nodes is linear.
    """
    radius = GAUSSIAN_RADIUS_STDDEVS * float(stddev)
    nodes = np.linspace(-radius, radius, TABLE_SEGMENTS + 1)
    f = gaussian_filter(nodes, stddev)
    h = 2 * radius / TABLE_SEGMENTS
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * h * (f[1:] + f[:-1]))])
    total = cdf[-1]
    return (f / total).astype(np.float32), (cdf / total).astype(np.float32), radius


def sample_filter_offset(
    pdf: Float[ArrayLike, "m"], cdf: Float[ArrayLike, "m"], radius: Float[ArrayLike, ""], u: Float[ArrayLike, "..."]
) -> Float[Array, "..."]:
    """Offsets (pixels) with density :func:`filter_offset_pdf` from uniforms `u` in
    [0, 1).

    The segment comes from a binary search of the CDF; inside it (width h, density
    ``f0 + (f1 - f0) t / h``) the offset t solves ``f0 t + (f1 - f0) t^2 / (2 h) = du``,
    in the cancellation-free form ``t = 2 du / (f0 + sqrt(f0^2 + 2 (f1 - f0) du / h))``.
    """
    pdf, cdf = jnp.asarray(pdf, jnp.float32), jnp.asarray(cdf, jnp.float32)
    u = jnp.asarray(u, jnp.float32)
    m = pdf.shape[0] - 1
    h = 2 * radius / m
    k = jnp.clip(jnp.searchsorted(cdf, u, side="right") - 1, 0, m - 1)
    f0, f1 = pdf[k], pdf[k + 1]
    du = jnp.maximum(u - cdf[k], 0.0)
    disc = jnp.maximum(f0 * f0 + 2 * (f1 - f0) * du / h, 0.0)
    den = f0 + jnp.sqrt(disc)
    t = jnp.where(den > 0, 2 * du / jnp.where(den > 0, den, 1.0), 0.0)
    return -radius + h * k + jnp.clip(t, 0.0, h)


def filter_offset_pdf(
    pdf: Float[ArrayLike, "m"], radius: Float[ArrayLike, ""], x: Float[ArrayLike, "..."]
) -> Float[Array, "..."]:
    """Density (per pixel) of :func:`sample_filter_offset` at offsets `x`: the
    table's values interpolated linearly, zero outside ``[-r, r]``."""
    pdf = jnp.asarray(pdf, jnp.float32)
    x = jnp.asarray(x, jnp.float32)
    nodes = jnp.linspace(-radius, radius, pdf.shape[0])
    return jnp.where(jnp.abs(x) <= radius, jnp.interp(x, nodes, pdf), 0.0)


def gaussian_filter_cdf(x: Float[ArrayLike, "..."], stddev: float) -> np.ndarray:
    """Exact CDF of the normalised 1-D Gaussian filter at `x` (pixels), float64 (for
    tests and checks): ``integral_{-r}^{x} f1 / integral_{-r}^{r} f1``."""
    from math import erf, sqrt

    radius = GAUSSIAN_RADIUS_STDDEVS * stddev
    c = np.exp(-(radius**2) / (2 * stddev**2))
    xs = np.clip(np.asarray(x, np.float64), -radius, radius)
    g = np.vectorize(lambda t: stddev * sqrt(np.pi / 2) * (erf(t / (stddev * sqrt(2))) + erf(radius / (stddev * sqrt(2)))))
    primitive = g(xs) - c * (xs + radius)
    total = g(radius) - c * 2 * radius
    return primitive / total
