"""The BSDFs' vector helpers now live in :mod:`jaxrt.vecmath` (shared with sampling,
lights and integrators); this name stays for the BSDF modules' imports."""

from jaxrt.vecmath import as_float, dot, normalize, reflect, reflect_z, safe_div, safe_sqrt  # noqa: F401
