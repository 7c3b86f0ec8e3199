"""A 2-D density on the unit square proportional to a bilinear interpolant.

Built once on the host (numpy, not jittable) from non-negative knot values
``f[r, c]`` on a grid whose columns sit at ``x_c = c / (C - 1)`` and whose rows sit
at given heights ``y_0 = 0 < y_1 < ... < y_{R-1} = 1``.  Inside each patch between
neighbouring knots the density is the bilinear interpolation of its four corners,
divided by the integral of that interpolant over the square.

This is the density an environment map needs when its radiance is looked up
bilinearly (Mitsuba 3's ``envmap`` samples this way, with ``Hierarchical2D``): a
small bright sun, blended by the lookup into a tent over its neighbours, is then
sampled in proportion to the radiance actually seen, where a piecewise-constant
density over the pixels leaves the ratio radiance / pdf varying across the tent.

Sampling (jittable, batched) inverts the marginal and conditional CDFs exactly:

1. ``u[:, 1]`` picks a strip between knot rows ``r`` and ``r + 1`` in proportion to
   its mass (:func:`jaxrt.sampling.discrete.sample_discrete`); inside the strip the
   marginal density of the fraction ``t`` is linear, ``(1 - t) a_r + t a_{r+1}`` with
   ``a_r`` the integral of row ``r`` along x, and the remainder of ``u[:, 1]`` is
   pushed through that linear CDF.
2. Given ``t``, the columns' CDF is ``(1 - t) P_r + t P_{r+1}`` with ``P_r`` the
   prefix integrals of row ``r``: a binary search of ``u[:, 0]`` in it picks the
   patch column, and inside the patch the density in x is again linear.

Both inversions solve ``a s + (b - a) s^2 / 2 = x (a + b) / 2`` in the cancellation-
free form ``s = x (a + b) / (a + sqrt(lerp(a^2, b^2, x)))``.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from jaxrt.sampling.discrete import DiscreteDistribution, build_discrete, sample_discrete
from jaxrt.xla.upload import to_device

__all__ = ["Bilinear2D", "build_bilinear_2d", "sample_bilinear_2d", "pdf_bilinear_2d", "sample_linear"]

_ONE_MINUS_EPS = float(np.nextafter(np.float32(1), np.float32(0)))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Bilinear2D:
    """A normalised bilinear density on [0, 1]^2.

    **Fields:**

    - `values`: (R, C) float32 density w.r.t. area at the knots (the interpolant
      integrates to 1).
    - `row_y`: (R,) float32 knot heights, ``row_y[0] == 0``, ``row_y[-1] == 1``.
    - `strips`: the :class:`DiscreteDistribution` over the R - 1 strips.
    - `prefix`: (R, C) float32 integrals of each knot row's interpolant along x from 0
      to ``x_c`` (so ``prefix[r, -1]`` is row r's integral).
    - `even_rows`: static, whether the knot rows are evenly spaced (``r / (R - 1)``,
      as in Mitsuba's environment-map layout): :func:`pdf_bilinear_2d` then finds a
      point's strip by a product instead of a binary search of `row_y`.
    """

    values: Float[Array, "R C"]
    row_y: Float[Array, " R"]
    strips: DiscreteDistribution
    prefix: Float[Array, "R C"]
    even_rows: bool = dataclasses.field(default=False, metadata=dict(static=True))

    @property
    def shape(self) -> tuple[int, int]:
        """``(R, C)``: knot rows and columns (static)."""
        return tuple(int(s) for s in self.values.shape)


def build_bilinear_2d(values: ArrayLike, row_y: ArrayLike | None = None) -> Bilinear2D:
    """Normalise non-negative (R, C) knot values into a :class:`Bilinear2D` (host side).

    **Arguments:**

    - `values`: (R, C) knot values, R, C >= 2.
    - `row_y`: (R,) strictly increasing knot heights from 0 to 1; evenly spaced
      (``r / (R - 1)``) by default.

    All-zero values fall back to the uniform density.

    **Raises:** ``ValueError`` for a bad shape, negative or non-finite values, or
    knot heights that do not run strictly from 0 to 1.
    """
    f = np.asarray(values, np.float64)
    if f.ndim != 2 or f.shape[0] < 2 or f.shape[1] < 2:
        raise ValueError(f"values must be an (R, C) array with R, C >= 2, got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError("values must be finite (found NaN or inf)")
    if np.any(f < 0):
        raise ValueError("values must be non-negative")
    rows, cols = f.shape
    y = np.linspace(0.0, 1.0, rows) if row_y is None else np.asarray(row_y, np.float64)
    if y.shape != (rows,) or y[0] != 0 or y[-1] != 1 or np.any(np.diff(y) <= 0):
        raise ValueError(f"row_y must be {rows} strictly increasing heights from 0 to 1")
    if not np.any(f > 0):
        f = np.ones_like(f)
    dx = 1.0 / (cols - 1)
    # Integral of each knot row's piecewise-linear interpolant, cell by cell.
    cell = 0.5 * dx * (f[:, :-1] + f[:, 1:])
    prefix = np.concatenate([np.zeros((rows, 1)), np.cumsum(cell, axis=1)], axis=1)
    heights = np.diff(y)
    strip_mass = 0.5 * heights * (prefix[:-1, -1] + prefix[1:, -1])
    total = strip_mass.sum()
    return Bilinear2D(
        values=to_device(f / total, jnp.float32),
        row_y=to_device(y, jnp.float32),
        strips=build_discrete(strip_mass),
        prefix=to_device(prefix / total, jnp.float32),
        even_rows=bool(np.array_equal(y, np.linspace(0.0, 1.0, rows))),
    )


def sample_linear(x: Float[ArrayLike, " n"], a: Float[ArrayLike, " n"], b: Float[ArrayLike, " n"]) -> Float[Array, " n"]:
    """Invert the CDF of the density ``(1 - s) a + s b`` on [0, 1] (a, b >= 0): the
    ``s`` in [0, 1) whose CDF is `x`.  ``a = b = 0`` gives ``s = x``."""
    x = jnp.asarray(x, jnp.float32)
    a = jnp.asarray(a, jnp.float32)
    b = jnp.asarray(b, jnp.float32)
    root = jnp.sqrt(jnp.maximum(a * a + (b * b - a * a) * x, 0.0))
    den = a + root
    s = jnp.where(den > 0, x * (a + b) / jnp.where(den > 0, den, 1.0), x)
    return jnp.clip(s, 0.0, _ONE_MINUS_EPS)


def sample_bilinear_2d(
    dist: Bilinear2D, u: Float[ArrayLike, "n 2"]
) -> tuple[Float[Array, "n 2"], Float[Array, " n"]]:
    """Points distributed with density :func:`pdf_bilinear_2d`, by inversion of `u`.

    **Arguments:**

    - `dist`: the distribution.
    - `u`: (n, 2) uniforms in [0, 1): ``u[:, 1]`` picks y, ``u[:, 0]`` then x.

    **Returns:** ``(point, pdf)``: (n, 2) points ``(x, y)`` in [0, 1)^2 and (n,) their
    density w.r.t. area.
    """
    rows, cols = dist.shape
    u = jnp.asarray(u, jnp.float32)
    r, _, t_rest = sample_discrete(dist.strips, u[:, 1])
    last = cols - 1
    a0, a1 = dist.prefix[r, last], dist.prefix[r + 1, last]
    t = sample_linear(t_rest, a0, a1)
    target = jnp.minimum(u[:, 0], _ONE_MINUS_EPS) * ((1 - t) * a0 + t * a1)

    def cdf(c):
        # Gathers of single entries: a whole (n, C) row block would not fit in memory
        # for a large batch and a wide map.
        return (1 - t) * dist.prefix[r, c] + t * dist.prefix[r + 1, c]

    # First cell c with cdf(c + 1) > target, in [lo, hi] throughout.  A loop, not
    # unrolled steps: XLA fused the unrolled chain of selects into every later gather
    # and recomputed it there (3.2 -> 2.0 ms for 8192 samples of a 1k map).
    def step(_, bounds):
        lo, hi = bounds
        mid = (lo + hi) >> 1
        above = cdf(mid + 1) > target
        return jnp.where(above, lo, mid + 1), jnp.where(above, mid, hi)

    steps = math.ceil(math.log2(cols - 1)) if cols > 2 else 0
    lo, _ = jax.lax.fori_loop(0, steps, step, (jnp.zeros_like(r), jnp.full_like(r, cols - 2)))
    c = lo
    lower, upper = cdf(c), cdf(c + 1)
    width = upper - lower
    rest = jnp.clip(jnp.where(width > 0, (target - lower) / jnp.where(width > 0, width, 1.0), 0.0), 0.0, _ONE_MINUS_EPS)
    f = dist.values
    g0 = (1 - t) * f[r, c] + t * f[r + 1, c]
    g1 = (1 - t) * f[r, c + 1] + t * f[r + 1, c + 1]
    s = sample_linear(rest, g0, g1)
    x = jnp.minimum((c + s) / (cols - 1), _ONE_MINUS_EPS)
    y = jnp.minimum(dist.row_y[r] + t * (dist.row_y[r + 1] - dist.row_y[r]), _ONE_MINUS_EPS)
    return jnp.stack([x, y], axis=-1), (1 - s) * g0 + s * g1


def pdf_bilinear_2d(dist: Bilinear2D, point: Float[ArrayLike, "n 2"]) -> Float[Array, " n"]:
    """Density w.r.t. area (n,) of :func:`sample_bilinear_2d` at (n, 2) points
    ``(x, y)``; 0 outside [0, 1]^2."""
    rows, cols = dist.shape
    p = jnp.asarray(point, jnp.float32)
    inside = (p[:, 0] >= 0) & (p[:, 0] <= 1) & (p[:, 1] >= 0) & (p[:, 1] <= 1)
    gx = p[:, 0] * (cols - 1)
    c = jnp.clip(jnp.floor(gx).astype(jnp.int32), 0, cols - 2)
    s = jnp.clip(gx - c, 0.0, 1.0)
    if dist.even_rows:
        # The interpolant is continuous, so a point that rounds onto the neighbouring
        # strip at a knot row gets the same density.  (The binary search below was a
        # loop of nine trips, twice per path vertex of an environment-lit scene.)
        gy = p[:, 1] * (rows - 1)
        r = jnp.clip(jnp.floor(gy).astype(jnp.int32), 0, rows - 2)
        t = jnp.clip(gy - r, 0.0, 1.0)
    else:
        r = jnp.clip(jnp.searchsorted(dist.row_y, p[:, 1], side="right").astype(jnp.int32) - 1, 0, rows - 2)
        y0, y1 = dist.row_y[r], dist.row_y[r + 1]
        t = jnp.clip((p[:, 1] - y0) / (y1 - y0), 0.0, 1.0)
    f = dist.values
    top = (1 - s) * f[r, c] + s * f[r, c + 1]
    bottom = (1 - s) * f[r + 1, c] + s * f[r + 1, c + 1]
    return jnp.where(inside, (1 - t) * top + t * bottom, 0.0)
