"""Small vector helpers shared by sampling, lights, BSDFs and integrators, every one
safe to differentiate.

Each guard uses the double-``where`` pattern: the unsafe operand is replaced before
the operation, so the discarded branch never produces a NaN that would poison the
gradient (``0 * nan = nan`` in the backward pass).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float


def as_float(x: ArrayLike) -> Array:
    x = jnp.asarray(x)
    return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(jnp.float32)


def safe_sqrt(x: Array) -> Array:
    """sqrt(max(x, 0)) with a finite (zero) gradient at and below zero."""
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1)), 0)


def safe_div(a: Array, b: Array) -> Array:
    """a / b where b != 0, else 0, with finite gradients everywhere."""
    nonzero = b != 0
    return jnp.where(nonzero, a / jnp.where(nonzero, b, 1), 0)


def dot(a: Float[Array, "... 3"], b: Float[Array, "... 3"]) -> Float[Array, "..."]:
    return jnp.sum(a * b, axis=-1)


def normalize(v: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    """v / |v|; the zero vector stays zero (and has a zero gradient)."""
    sq = dot(v, v)
    positive = sq > 0
    inv = jnp.where(positive, 1 / jnp.sqrt(jnp.where(positive, sq, 1)), 0)
    return v * inv[..., None]


def reflect(w: Float[Array, "... 3"], m: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    """Mirror `w` about the unit vector `m` (both pointing away from the surface)."""
    return 2 * dot(w, m)[..., None] * m - w


def reflect_z(w: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    """Mirror `w` about the local normal (0, 0, 1)."""
    return jnp.stack([-w[..., 0], -w[..., 1], w[..., 2]], axis=-1)
