"""Colour helpers on linear RGB with sRGB / Rec. 709 primaries (numpy or jnp)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

__all__ = ["REC709_LUMINANCE", "luminance"]

# Rec. 709 luminance weights of linear R, G, B.
REC709_LUMINANCE = (0.2126, 0.7152, 0.0722)


def luminance(rgb: Float[ArrayLike, "... 3"]) -> Float[Array, "..."]:
    """Rec. 709 / sRGB-primaries luminance of linear RGB (works on numpy and jnp).

    **Arguments:**

    - `rgb`: (..., 3) linear RGB.

    **Returns:** (...) ``0.2126 r + 0.7152 g + 0.0722 b``.
    """
    w = np.asarray(REC709_LUMINANCE, np.float32)
    if isinstance(rgb, np.ndarray):
        return rgb @ w.astype(rgb.dtype)
    rgb = jnp.asarray(rgb, jnp.float32)
    return rgb @ jnp.asarray(w)
