"""Host arrays onto the default device without running a program.

``jnp.asarray`` of a host array without a dtype, of a list, or with a dtype to
convert to runs (so compiles, once per shape) a small conversion program; the
builders of a scene made 14-40 such programs for one scene, 0.15-0.45 s of a cached
render's start-up.  :func:`to_device` converts on the host with numpy and copies
with ``jax.device_put`` (a copy: the caller's array may change later).
"""

from __future__ import annotations

import jax
import numpy as np


def to_device(x, dtype=None) -> jax.Array:
    """`x` (array-like, on the host) as a device array of `dtype`, or of x's own dtype
    made canonical (float64 -> float32 unless x64 is on), like ``jnp.asarray``."""
    a = np.asarray(x, dtype)
    return jax.device_put(a.astype(jax.dtypes.canonicalize_dtype(a.dtype), copy=False), may_alias=False)
