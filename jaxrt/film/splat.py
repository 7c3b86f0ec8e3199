"""Film accumulation: the importance-sampled film and Mitsuba 3's splatting film.

A render accumulates two per-pixel films, *first-order* sums and *second-order*
sums, whose channels depend on ``film.filter_method`` (:func:`film_channels`):

- ``importance`` (every box render, and the Gaussian by filter importance sampling,
  :mod:`jaxrt.film.filters`): each sample counts in its own pixel with weight 1;
  first = ``sum L`` (3), second = ``sum L^2`` (3).
- ``splat`` (Mitsuba 3's ``ImageBlock::put``): the film position ``p`` is uniform in
  its pixel, and the sample's radiance is added with weight ``w = f1(cx - px) f1(cy
  - py)`` to every pixel whose centre ``c`` lies within the filter radius ``r`` of it:
  the ``(2 n + 1)^2`` pixels around ``floor(p)``, ``n = ceil(r - 1/2)`` (Mitsuba's
  footprint; 5 x 5 for the default stddev 0.5, r = 2).  first = ``[sum w L (3),
  sum w]``, second = ``[sum w^2 L^2 (3), sum w^2 L (3), sum w^2]``.  The pixel value
  is the ratio ``sum w L / sum w``, consistent for the filtered image (the same one
  importance sampling estimates without bias), and its variance the ratio
  estimator's delta-method one, ``sum w^2 (L - mu)^2 / (sum w)^2``, divided by
  ``1 - sum w^2 / (sum w)^2`` (the weighted ``n / (n - 1)``) (:func:`develop`).

Weights are the filter's analytic value in float32 (what Mitsuba's JIT variants
evaluate, ``rfilter->eval``; only its scalar variants use a 32-entry table).  Like
Mitsuba, samples are only drawn for pixels of the image and splats onto pixels
outside it are dropped, so a border pixel's ratio is normalised over the weights it
did receive (fewer, one-sided samples): its expectation is then the filter
renormalised over the image, not the filtered image with a black outside.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from jaxrt.film.filters import GAUSSIAN_RADIUS_STDDEVS

__all__ = ["FILTER_METHODS", "UNROLLED_SPLAT_REACH", "film_channels", "splat_reach", "filter_weight", "accumulate", "develop", "develop_jax"]

FILTER_METHODS = ("importance", "splat")

#: Footprints up to this reach (5 x 5, the default stddev 0.5's) are unrolled into
#: the program, where XLA fuses them; wider ones are a loop of constant program size.
UNROLLED_SPLAT_REACH = 2


def film_channels(camera_spec) -> tuple[int, int]:
    """Channel counts ``(first, second)`` of the two films of a camera's renders."""
    return (4, 7) if camera_spec.filter_method == "splat" else (3, 3)


def splat_reach(stddev: float) -> int:
    """Pixels ``n`` a splat reaches on each side of the sample's own pixel, for a
    Gaussian of `stddev` pixels: ``ceil(r - 1/2)`` with ``r = 4 stddev`` (Mitsuba 3's
    coalesced footprint), at least 0."""
    return max(0, math.ceil(GAUSSIAN_RADIUS_STDDEVS * float(stddev) - 0.5))


def filter_weight(x: Float[Array, "..."], stddev: Float[Array, ""]) -> Float[Array, "..."]:
    """Mitsuba 3's 1-D Gaussian filter value at offsets `x` (pixels), float32:
    ``max(0, exp(-x^2 / 2s^2) - exp(-r^2 / 2s^2))`` for ``|x| < r = 4 s``, else 0."""
    x = jnp.asarray(x, jnp.float32)
    radius = GAUSSIAN_RADIUS_STDDEVS * stddev
    inv = 1.0 / (2.0 * stddev * stddev)
    value = jnp.exp(-x * x * inv) - jnp.exp(-radius * radius * inv)
    return jnp.where(jnp.abs(x) < radius, jnp.maximum(value, 0.0), 0.0)


def accumulate(
    camera,
    camera_spec,
    first: Float[Array, "p c1"],
    second: Float[Array, "p c2"],
    pixels: Array,
    film_xy: Float[Array, "n 2"],
    radiance: Float[Array, "n 3"],
    active: Bool[Array, "n"],
) -> tuple[Float[Array, "p c1"], Float[Array, "p c2"]]:
    """Add the `active` samples to the films (shapes from :func:`film_channels`).

    `pixels` (n,) are the samples' own (row-major) pixels, `film_xy` (n, 2) their
    continuous film positions (used by ``splat`` only), `radiance` (n, 3) their
    estimates.  Inactive lanes and splats off the image are dropped; their radiance
    may be anything (it never reaches the film)."""
    n_pix = first.shape[0]
    if camera_spec.filter_method != "splat":
        at = jnp.where(active, pixels, n_pix)  # out of range: dropped
        return first.at[at].add(radiance, mode="drop"), second.at[at].add(radiance * radiance, mode="drop")
    width, height, reach = camera_spec.width, camera_spec.height, camera_spec.splat_reach
    stddev = camera.filter_stddev
    steps = jnp.arange(-reach, reach + 1, dtype=jnp.int32)
    base = jnp.floor(film_xy).astype(jnp.int32)
    px = base[:, :1] + steps  # (n, K) pixel columns
    wx = jnp.where((px >= 0) & (px < width), filter_weight(px + 0.5 - film_xy[:, :1], stddev), 0.0)
    value = jnp.where(active[:, None], radiance, 0.0)

    def add_rows(films, py):
        """Splat onto the footprint's rows `py` ((n, R) pixel rows)."""
        wy = jnp.where((py >= 0) & (py < height), filter_weight(py + 0.5 - film_xy[:, 1:], stddev), 0.0)
        w = wy[:, :, None] * wx[:, None, :]  # (n, R, K)
        use = active[:, None, None] & (w > 0)
        at = jnp.where(use, py[:, :, None] * width + px[:, None, :], n_pix).reshape(-1)
        w = jnp.where(use, w, 0.0)[..., None]
        wl = w * value[:, None, None, :]
        first_add = jnp.concatenate([wl, w], axis=-1).reshape(-1, 4)
        second_add = jnp.concatenate([wl * wl, w * wl, w * w], axis=-1).reshape(-1, 7)
        return films[0].at[at].add(first_add, mode="drop"), films[1].at[at].add(second_add, mode="drop")

    if reach <= UNROLLED_SPLAT_REACH:
        return add_rows((first, second), base[:, 1:] + steps)
    # A wide footprint row by row: memory and program size do not grow with its area.
    return jax.lax.fori_loop(
        -reach, reach + 1, lambda dy, films: add_rows(films, base[:, 1:] + dy), (first, second)
    )


def develop(
    first: np.ndarray, second: np.ndarray, spp: int, camera_spec
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The pixel estimate from the films after `spp` samples per pixel.

    **Returns:** ``(image, second_moment, variance)``, each (p, 3), float32 for
    ``importance`` and float64 for ``splat``.  ``importance``: the sample mean, the
    mean of squared samples, and None (the caller divides the sample variance by
    spp).  ``splat``: ``sum w L / sum w`` (0 where no weight arrived), the
    delta-method variance of that ratio with the weighted ``n / (n - 1)``
    correction (NaN where under two samples' worth of weight arrived), and as
    `second_moment` the per-sample second moment an estimator of `spp` independent
    samples with that variance would have, ``image^2 + (spp - 1) variance``, so the
    moment-based variance formula (``(m2 - m1^2) / (spp - 1)``) gives it back."""
    scale = 1.0 / max(spp, 1)
    if camera_spec.filter_method != "splat":
        return np.asarray(first) * scale, np.asarray(second) * scale, None
    first = np.asarray(first, np.float64)
    second = np.asarray(second, np.float64)
    s_w = first[:, 3:4]
    has = s_w > 0
    safe = np.where(has, s_w, 1.0)
    mu = np.where(has, first[:, :3] / safe, 0.0)
    w2l2, w2l, w2 = second[:, :3], second[:, 3:6], second[:, 6:7]
    # The plug-in estimate sum w^2 (L - mu)^2 / (sum w)^2 is low by the factor
    # 1 - sum w^2 / (sum w)^2 (1 - 1 / effective sample count): dividing by it is the
    # weighted form of the n / (n - 1) correction (exact for equal weights).
    keep = 1.0 - w2 / (safe * safe)
    ok = has & (keep > 0)
    plug_in = np.maximum(w2l2 - 2 * mu * w2l + mu * mu * w2, 0.0) / (safe * safe)
    variance = np.where(ok, plug_in / np.where(ok, keep, 1.0), np.nan)
    return mu, mu * mu + max(spp - 1, 0) * variance, variance


def develop_jax(first: Float[Array, "p c1"], camera_spec, spp) -> Float[Array, "p 3"]:
    """The differentiable pixel estimate of :func:`develop` (no variance)."""
    if camera_spec.filter_method != "splat":
        return first / spp
    s_w = first[:, 3:4]
    return jnp.where(s_w > 0, first[:, :3] / jnp.where(s_w > 0, s_w, 1.0), 0.0)
