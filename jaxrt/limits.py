"""The largest values counts and seeds may take, where the arrays that hold them
end: a value past them is refused when read, never wrapped."""

from __future__ import annotations

#: A render's seed becomes a JAX key through a signed 64-bit integer.
MAX_SEED = 2**63 - 1
#: Sample indices, path depths and pixel indices are int32 on the device.
MAX_INT32 = 2**31 - 1
#: Scene values are float32 on the device.
FLOAT32_MAX = 3.4028234663852886e38
#: The widest Gaussian a splatting film takes, in pixels of standard deviation:
#: radius 16 pixels, a 33 x 33 footprint, each sample added to 1089 pixels.
MAX_SPLAT_STDDEV = 4.0
