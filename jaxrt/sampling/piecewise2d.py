"""A 2-D piecewise-constant distribution on the unit square, sampled by inversion.

Built once on the host (numpy, not jittable) from non-negative (H, W) weights: cell
(row ``j``, column ``i``) covers ``[i / W, (i + 1) / W) x [j / H, (j + 1) / H)`` and
carries probability ``w[j, i] / sum(w)``.  Points are ``(x, y)`` with ``x`` along the
width W (columns) and ``y`` along the height H (rows), matching image coordinates.

Sampling (jittable, batched) is the classic marginal / conditional inversion:

1. ``u[:, 1]`` picks a row from the marginal distribution (row sums) with
   :func:`jaxrt.sampling.discrete.sample_discrete`; its rescaled remainder inside
   the row's CDF interval places ``y`` continuously inside the row.
2. ``u[:, 0]`` picks a column from that row's conditional CDF by a binary search (a
   fixed number of gather steps, so memory stays O(n) rather than O(n W)); the
   remainder inside the column's CDF interval places ``x`` inside the cell.

Inside a cell the point is therefore uniform, so the density w.r.t. area on the
unit square is exactly the piecewise-constant ``H W w[j, i] / sum(w)``, and
:func:`pdf_2d` evaluates that same table.  Zero-weight cells have empty CDF
intervals and are never sampled (see :mod:`jaxrt.sampling.discrete` for the float32
caveat about weights below ~1e-7 of their row / of the total).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from jaxrt.sampling.discrete import DiscreteDistribution, build_discrete, sample_discrete

__all__ = ["Piecewise2D", "build_piecewise_2d", "sample_2d", "pdf_2d"]

# The largest float32 below 1: sampled coordinates stay in [0, 1).
_ONE_MINUS_EPS = float(np.nextafter(np.float32(1), np.float32(0)))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Piecewise2D:
    """A normalised piecewise-constant density on [0, 1)^2 over an (H, W) grid.

    **Fields:**

    - `pdf`: (H, W) float32 density w.r.t. area of each cell (``H W pmf``), so
      ``pdf.mean() == 1``.
    - `rows`: the marginal :class:`DiscreteDistribution` over the H rows.
    - `cond_cdf`: (H, W) float32 inclusive conditional CDF of the columns in each
      row, ``cond_cdf[j, -1] == 1`` (uniform for rows of zero weight, never used).
    """

    pdf: Float[Array, "H W"]
    rows: DiscreteDistribution
    cond_cdf: Float[Array, "H W"]

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` (static)."""
        return tuple(int(s) for s in self.pdf.shape)


def build_piecewise_2d(weights: ArrayLike) -> Piecewise2D:
    """Normalise non-negative (H, W) weights into a :class:`Piecewise2D` (host side).

    All-zero weights fall back to the uniform distribution (a map that is black
    everywhere is still a valid, if useless, light to sample).

    **Raises:** ``ValueError`` for a non-2D, empty, negative or non-finite array.
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 2 or w.size == 0:
        raise ValueError(f"weights must be a non-empty 2D array, got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("weights must be finite (found NaN or inf)")
    if np.any(w < 0):
        raise ValueError("weights must be non-negative")
    total = w.sum()
    if not total > 0:
        w = np.ones_like(w)
        total = w.sum()
    h, wd = w.shape
    row_sum = w.sum(axis=1)
    # Rows of zero weight get a uniform conditional: never sampled (their marginal
    # interval is empty), but it keeps the CDF well formed.
    safe = np.where(row_sum > 0, row_sum, 1.0)[:, None]
    cond = np.where(row_sum[:, None] > 0, w / safe, 1.0 / wd)
    cdf = np.cumsum(cond, axis=1)
    # Pin each row's last positive entry (and the zero tail after it) to exactly 1,
    # as build_discrete does: u < 1 then never lands on a zero-weight column.
    for j in range(h):
        last = int(np.flatnonzero(cond[j] > 0)[-1])
        cdf[j, last:] = 1.0
    return Piecewise2D(
        pdf=jnp.asarray(w * (h * wd / total), jnp.float32),
        rows=build_discrete(row_sum),
        cond_cdf=jnp.asarray(cdf, jnp.float32),
    )


def sample_2d(
    dist: Piecewise2D, u: Float[ArrayLike, "n 2"]
) -> tuple[Float[Array, "n 2"], Float[Array, " n"]]:
    """Points distributed with density :func:`pdf_2d`, by inversion of `u`.

    **Arguments:**

    - `dist`: the distribution.
    - `u`: (n, 2) uniforms in [0, 1): ``u[:, 1]`` picks the row, ``u[:, 0]`` the
      column (nearby `u` give nearby points, which keeps stratification).

    **Returns:** ``(point, pdf)``: (n, 2) points ``(x, y)`` in [0, 1)^2 and (n,) their
    density w.r.t. area on the unit square (the chosen cell's).
    """
    h, w = dist.shape
    u = jnp.asarray(u, jnp.float32)
    row, _, v_rest = sample_discrete(dist.rows, u[:, 1])
    u0 = jnp.minimum(u[:, 0], _ONE_MINUS_EPS)

    # Binary search for the first column with cond_cdf[row, c] > u0; the answer is
    # in [lo, hi] throughout, and ceil(log2 W) halvings pin it down.
    lo = jnp.zeros_like(row)
    hi = jnp.full_like(row, w - 1)
    for _ in range(math.ceil(math.log2(w)) if w > 1 else 0):
        mid = (lo + hi) // 2
        above = dist.cond_cdf[row, mid] > u0
        hi = jnp.where(above, mid, hi)
        lo = jnp.where(above, lo, mid + 1)
    col = lo
    upper = dist.cond_cdf[row, col]
    lower = jnp.where(col > 0, dist.cond_cdf[row, jnp.maximum(col - 1, 0)], 0.0)
    width = upper - lower
    u_rest = jnp.where(width > 0, (u0 - lower) / jnp.where(width > 0, width, 1.0), 0.0)
    u_rest = jnp.clip(u_rest, 0.0, _ONE_MINUS_EPS)

    # (index + remainder) / size can round up to 1 for the last cell: clamp.
    x = jnp.minimum((col + u_rest) / w, _ONE_MINUS_EPS)
    y = jnp.minimum((row + v_rest) / h, _ONE_MINUS_EPS)
    return jnp.stack([x, y], axis=-1), dist.pdf[row, col]


def pdf_2d(dist: Piecewise2D, point: Float[ArrayLike, "n 2"]) -> Float[Array, " n"]:
    """Density w.r.t. area (n,) of :func:`sample_2d` at (n, 2) points ``(x, y)``.

    Points outside [0, 1]^2 have density 0; ``x == 1`` or ``y == 1`` (the closed
    edge) count as the last cell.
    """
    h, w = dist.shape
    p = jnp.asarray(point, jnp.float32)
    inside = jnp.all((p >= 0) & (p <= 1), axis=-1)
    col = jnp.clip(jnp.floor(p[:, 0] * w).astype(jnp.int32), 0, w - 1)
    row = jnp.clip(jnp.floor(p[:, 1] * h).astype(jnp.int32), 0, h - 1)
    return jnp.where(inside, dist.pdf[row, col], 0.0)
