"""Where XLA's CPU back end must compute a value once: :func:`materialize`.

XLA fuses elementwise work into loops and copies a producer into every consumer
fusion it judges cheap to recompute.  For long producers that is a loss we have
measured again and again: the triangle test's edge functions recomputed for each of
hit, t, b1 and b2 (four copies of the test per traversal step); a ray's setup
(shadow-ray origin, shear) recomputed for every triangle of the triangle list; the
20 Threefry rounds of a random draw copied into every stage that reads the draw;
and a material's whole BSDF sample copied into each of the three consumers of its
weight.  Stages hand their results on through :func:`materialize` where that
happens.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax


def materialize(values):
    """Compute `values` once, as buffers, before any consumer reads them.

    XLA's CPU fusion copies a cheap-looking elementwise producer into every consumer
    fusion (see the module docstring).  Operands of a conditional must exist as
    buffers, so passing the values through a `cond` whose predicate XLA cannot fold
    forces one computation.  The branch not taken returns zeros: XLA (jaxlib 0.10)
    turns a conditional whose branches are both the identity into a select and fuses
    straight through it (tests/test_bvh.py and tests/test_fusion.py check the
    conditional survives).  (`lax.optimization_barrier` does not help: the CPU
    pipeline strips it before fusion.)  Any pytree of arrays, boolean-only included.
    """
    # x == x is always true for an integer, and XLA folds it: the predicate reads a
    # float (a leaf's own, its real part for the random draws' complex pairs, or one
    # converted from the first leaf, which XLA keeps).
    leaves = jax.tree_util.tree_leaves(values)
    floats = [x for x in leaves if jnp.issubdtype(x.dtype, jnp.inexact)]
    first = jnp.real((floats[0] if floats else leaves[0]).reshape(-1)[0]).astype(jnp.float32)
    keep = (first == first) | (first != first)  # always true, but not a constant
    return lax.cond(keep, lambda v: v, lambda v: jax.tree_util.tree_map(jnp.zeros_like, v), values)
