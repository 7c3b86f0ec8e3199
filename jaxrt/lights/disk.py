"""Disk lights: points uniform by area on emissive disks (Mitsuba's ``disk`` shape),
for next event estimation.  The ray query of disks is :mod:`jaxrt.bvh.disks`."""

from __future__ import annotations

import math

import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxrt.float_error import disk_point_error
from jaxrt.sampling.warp import square_to_uniform_disk_concentric
from jaxrt.vecmath import dot

__all__ = ["disk_area", "sample_disk"]


def disk_area(axes: Float[Array, "... 3 3"]) -> Float[Array, "..."]:
    """Area ``pi |a_u x a_v|`` of disks with rows `axes` (an affine map multiplies
    every area by the same factor, so the unit disk's pi scales by it)."""
    c = jnp.cross(axes[..., 0, :], axes[..., 1, :])
    return math.pi * jnp.sqrt(dot(c, c))


def sample_disk(center, axes, u):
    """Points uniform by area on disks: ``(p (n, 3), normal (n, 3), pdf (n,) per
    unit area, p_error (n, 3))`` for (n, 2) uniforms (the concentric map, as
    Mitsuba's disk samples its positions), each ray's disk given by `center` (n, 3)
    and `axes` (n, 3, 3).  Uniform on the unit disk maps to uniform on its affine
    image, so the density is ``1 / area``."""
    q = square_to_uniform_disk_concentric(u)
    xu, yv = q[:, :1] * axes[:, 0], q[:, 1:] * axes[:, 1]
    return center + xu + yv, axes[:, 2], 1.0 / disk_area(axes), disk_point_error(center, xu, yv, axes)
