"""Transfer curves between linear values and display / file encodings: sRGB
(IEC 61966-2-1), a pure power gamma, and :func:`to_display` (exposure, curve, clamp).

The sRGB curve is written out here rather than taken from colour-science at run time:
importing colour imports matplotlib and scipy (1.1-2 s on every PNG written).  The
tests hold it to colour-science's ``eotf_inverse_sRGB`` / ``eotf_sRGB``.
"""

from __future__ import annotations

import numpy as np

TRANSFERS = ("srgb", "gamma", "linear")


# IEC 61966-2-1: the linear segment's end, and the same point encoded.
_SRGB_LINEAR_END = 0.0031308
_SRGB_ENCODED_END = 12.92 * _SRGB_LINEAR_END


def _float_array(x) -> np.ndarray:
    x = np.asarray(x)
    return x if np.issubdtype(x.dtype, np.floating) else x.astype(np.float32)


def encode_srgb(linear) -> np.ndarray:
    """Linear -> sRGB-encoded (IEC 61966-2-1 inverse EOTF), same float dtype, any shape.

    12.92 x up to 0.0031308 (negative values included), 1.055 x**(1/2.4) - 0.055
    above; no clamping.  Computed in float64.
    """
    x = _float_array(linear)
    v = x.astype(np.float64)
    curve = 1.055 * np.power(np.maximum(v, _SRGB_LINEAR_END), 1.0 / 2.4) - 0.055  # used above the end only
    return np.where(v <= _SRGB_LINEAR_END, 12.92 * v, curve).astype(x.dtype)


def decode_srgb(encoded) -> np.ndarray:
    """sRGB-encoded -> linear (IEC 61966-2-1 EOTF), same float dtype, any shape."""
    x = _float_array(encoded)
    v = x.astype(np.float64)
    curve = np.power((np.maximum(v, _SRGB_ENCODED_END) + 0.055) / 1.055, 2.4)
    return np.where(v <= _SRGB_ENCODED_END, v / 12.92, curve).astype(x.dtype)


def encode_gamma(linear, gamma: float) -> np.ndarray:
    """Linear -> x**(1/gamma), mirrored for x < 0 so that it stays invertible."""
    x = _float_array(linear)
    return (np.sign(x) * np.abs(x) ** (1.0 / gamma)).astype(x.dtype)


def decode_gamma(encoded, gamma: float) -> np.ndarray:
    """Encoded -> x**gamma, mirrored for x < 0: the inverse of :func:`encode_gamma`."""
    x = _float_array(encoded)
    return (np.sign(x) * np.abs(x) ** gamma).astype(x.dtype)


def _check_transfer(transfer: str) -> None:
    if transfer not in TRANSFERS:
        raise ValueError(f"transfer must be one of {TRANSFERS}, got {transfer!r}")


def to_display(linear, exposure: float = 0.0, transfer: str = "srgb", gamma: float = 2.2):
    """Map linear values to display values in [0, 1].

    **Arguments:**

    - `linear`: linear values, any shape.
    - `exposure`: in stops; values are multiplied by 2**exposure first.
    - `transfer`: "srgb", "gamma" (x**(1/gamma)) or "linear" (none).
    - `gamma`: the exponent for transfer="gamma".

    **Returns:** float32 array of the same shape, in [0, 1]; NaN maps to 0.
    """
    _check_transfer(transfer)
    x = np.asarray(linear, np.float32) * np.float32(2.0**exposure)
    # Clamp below before the curve so negatives cannot pass through a mirrored power;
    # +inf becomes float32 max and saturates to 1 after it.
    x = np.clip(np.nan_to_num(x, nan=0.0), 0.0, np.finfo(np.float32).max)
    if transfer == "srgb":
        x = encode_srgb(x)
    elif transfer == "gamma":
        x = encode_gamma(x, gamma)
    return np.clip(x, 0.0, 1.0).astype(np.float32)
