"""Directions by spherical angles, for BSDF and light tests."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["direction"]


def direction(theta_deg: float, phi_deg: float = 0.0) -> np.ndarray:
    """The unit vector (3,) float32 at polar angle `theta_deg` from +z and azimuth
    `phi_deg` from +x, both in degrees."""
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)], np.float32)
