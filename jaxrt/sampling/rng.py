"""Derived random numbers: one stream per (pixel, sample, bounce, purpose).

Random numbers are never threaded through the integrator by hand.  Each draw names
what it is for, and its key is derived from the render seed by folding in the sample
index, then ``bounce * N_PURPOSES + purpose``, then the pixel index.  Two strategies
rendered with one seed therefore see the same numbers for the same decision, whatever
else they draw, and a pixel's numbers do not depend on the image size or on how the
pixels are batched.
"""

from __future__ import annotations

import enum

import jax
import jax.numpy as jnp


class Purpose(enum.IntEnum):
    """What a draw is for (the fixed dimension layout of one bounce)."""

    FILM = 0  # position inside the pixel (box filter)
    LENS = 1  # point on the aperture
    AMBIENT_OCCLUSION = 2
    BSDF = 3
    LIGHT_SELECT = 4
    LIGHT_POINT = 5
    ROULETTE = 6
    BSDF_LOBE = 7


N_PURPOSES = 16  # room to grow without changing existing streams


def base_key(seed: int | jax.Array) -> jax.Array:
    """The root key of a render (a threefry key from an integer seed)."""
    return jax.random.key(seed) if not isinstance(seed, jax.Array) or not jnp.issubdtype(seed.dtype, jax.dtypes.prng_key) else seed


def uniforms(
    key: jax.Array, sample: jax.Array | int, bounce: int, purpose: Purpose, pixels: jax.Array, dim: int
) -> jax.Array:
    """Uniform samples in [0, 1) for a batch of pixels.

    **Arguments:**

    - `key`: the render's root key; `sample`: the sample index (traced is fine).
    - `bounce`: path vertex index (0 = camera); `purpose`: a :class:`Purpose`.
    - `pixels`: (n,) int32 pixel indices (row-major over the full film).
    - `dim`: numbers per pixel.

    **Returns:** (n, dim) float32.
    """
    k = jax.random.fold_in(key, sample)
    k = jax.random.fold_in(k, bounce * N_PURPOSES + int(purpose))
    return jax.vmap(lambda p: jax.random.uniform(jax.random.fold_in(k, p), (dim,)))(pixels)
