"""Sampling a discrete distribution by binary search on its CDF.

A distribution is built once on the host from non-negative weights
(:func:`build_discrete`, numpy, not jittable) into a small pytree of float32 arrays,
then sampled on the device (:func:`sample_discrete`, jittable, batched).

Conventions:

- ``cdf`` is the *inclusive* running sum: ``cdf[i] = pmf[0] + ... + pmf[i]`` with
  ``cdf[-1] == 1`` exactly.  A sample ``u`` in [0, 1) picks the first ``i`` with
  ``cdf[i] > u``, i.e. ``u`` falls in the half-open interval
  ``[cdf[i - 1], cdf[i])``.  An entry of weight zero has an empty interval, so it is
  never picked, whatever ``u`` is (``u == 1`` included: it is clamped to the last
  entry of positive weight).
- The sampler also returns ``u_reused = (u - cdf[i - 1]) / (cdf[i] - cdf[i - 1])``,
  the position of ``u`` inside the chosen interval.  Conditioned on the choice it is
  again uniform on [0, 1), so the same random number can drive a second decision
  (light selection, then the light's own sample) without drawing another.  It carries
  fewer random bits than a fresh number: an entry of probability p leaves about
  ``24 + log2(p)`` bits (float32), so reuse it for one further decision with a coarse
  need of precision, not as a source for many.
- Weights that differ by more than float32 can resolve (an entry below ~1e-7 of the
  total next to large ones) may round to an empty CDF interval: such an entry is then
  never picked although its ``pmf`` is positive.  Weights that small have no effect on
  an estimator at practical sample counts.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from jaxrt.xla.upload import to_device

__all__ = ["DiscreteDistribution", "build_discrete", "sample_discrete", "discrete_pmf"]

# The largest float32 below 1: u_reused stays in [0, 1) even for u == 1.
_ONE_MINUS_EPS = float(np.nextafter(np.float32(1), np.float32(0)))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class DiscreteDistribution:
    """A normalised discrete distribution over ``m`` entries.

    **Fields:**

    - `pmf`: (m,) float32 probabilities, summing to 1 (zero for zero weights).
    - `cdf`: (m,) float32 inclusive cumulative sum of `pmf`, with ``cdf[-1] == 1``.
    - `last`: int32 scalar, index of the last entry of positive weight (where
      ``u == 1`` lands); an array, not a static value, so that a weight changed to
      zero keeps the compiled program.
    """

    pmf: Float[Array, " m"]
    cdf: Float[Array, " m"]
    last: Int[Array, ""]

    @property
    def size(self) -> int:
        """Number of entries ``m`` (static)."""
        return int(self.pmf.shape[0])


def build_discrete(weights: ArrayLike) -> DiscreteDistribution:
    """Normalise non-negative weights into a :class:`DiscreteDistribution` (host side).

    **Arguments:**

    - `weights`: (m,) non-negative finite weights, m >= 1, not all zero.

    **Returns:** the distribution, its arrays on the default device.

    **Raises:** ``ValueError`` for an empty, non-1D, negative, non-finite or all-zero
    weight vector.
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"weights must be a non-empty 1D array, got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("weights must be finite (found NaN or inf)")
    if np.any(w < 0):
        raise ValueError(f"weights must be non-negative, found {w[w < 0][:4].tolist()}")
    total = w.sum()
    if not total > 0:
        raise ValueError(f"all {w.size} weights are zero: there is nothing to sample")
    pmf = w / total
    # Summed in float64 and pinned so the last positive entry ends exactly at 1 and the
    # zero-weight tail shares that value (an empty interval, never picked).
    cdf = np.cumsum(pmf)
    last = int(np.flatnonzero(w > 0)[-1])
    cdf[last:] = 1.0
    return DiscreteDistribution(
        pmf=to_device(pmf, jnp.float32), cdf=to_device(cdf, jnp.float32), last=to_device(last, np.int32)
    )


def sample_discrete(
    dist: DiscreteDistribution, u: Float[ArrayLike, " n"]
) -> tuple[Int[Array, " n"], Float[Array, " n"], Float[Array, " n"]]:
    """Pick entries with probability `pmf` by binary search of `u` in the CDF.

    **Arguments:**

    - `dist`: the distribution.
    - `u`: (n,) uniform samples in [0, 1) (1 is accepted and maps to the last entry
      of positive weight).

    **Returns:** ``(index, pmf, u_reused)``: (n,) int32 chosen entries, (n,) their
    probabilities, and (n,) the rescaled remainder of `u` inside the chosen entry's CDF
    interval, uniform on [0, 1) given the choice (see the module docstring).
    """
    u = jnp.asarray(u, jnp.float32)
    # First i with cdf[i] > u; a zero-weight entry repeats its predecessor's cdf, so it
    # is never the first.
    index = jnp.searchsorted(dist.cdf, u, side="right").astype(jnp.int32)
    index = jnp.minimum(index, dist.last)
    upper = dist.cdf[index]
    lower = jnp.where(index > 0, dist.cdf[jnp.maximum(index - 1, 0)], jnp.float32(0))
    width = upper - lower
    ok = width > 0
    u_reused = jnp.where(ok, (u - lower) / jnp.where(ok, width, 1), 0)
    # u >= lower by the search, so only the top needs a clamp (u == 1, float rounding).
    u_reused = jnp.minimum(u_reused, _ONE_MINUS_EPS)
    return index, dist.pmf[index], u_reused


def discrete_pmf(dist: DiscreteDistribution, index: Int[ArrayLike, "..."]) -> Float[Array, "..."]:
    """Probability of entries `index` (0 for indices outside ``[0, m)``, e.g. -1).

    **Arguments:**

    - `dist`: the distribution.
    - `index`: (...) integer entries.

    **Returns:** (...) float32 probabilities.
    """
    index = jnp.asarray(index)
    valid = (index >= 0) & (index < dist.size)
    return jnp.where(valid, dist.pmf[jnp.clip(index, 0, dist.size - 1)], jnp.float32(0))
