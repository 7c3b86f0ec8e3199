"""Compaction of a masked batch into a fixed number of lanes, under jit.

Loops over ray or path batches keep every lane in step; when few lanes still work,
moving those into a narrower batch makes each step cheaper (the BVH walk's tail in
:mod:`jaxrt.bvh.traverse`, the path loop's in :mod:`jaxrt.integrators.path_refill`).
Shapes stay static: the narrower width is chosen at trace time.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def in_order(mask: jax.Array, size: int) -> jax.Array:
    """Indices (size,) of the true entries of `mask`, in order, then zeros (those
    past `size` are dropped)."""
    i32 = jnp.int32
    at = jnp.where(mask, jnp.cumsum(mask.astype(i32)) - 1, size)
    return jnp.zeros(size, i32).at[at].set(jnp.arange(mask.shape[0], dtype=i32), mode="drop")
