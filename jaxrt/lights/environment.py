"""Environment light for next event estimation: directions towards the sky.

A constant environment of radiance L (the sum of a scene's constant emitters) is
sampled uniformly over the sphere, density 1/(4 pi) per steradian.  Every direction
carries the same radiance, so no other density over directions alone does better
for every shading point; cosine weighting would, but its density would depend on
the shading point's normal, which a BSDF-sampled ray that escapes would then have to
carry for its MIS weight.  Image-based environments bring their own distribution.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxrt.sampling.warp import square_to_uniform_sphere, square_to_uniform_sphere_pdf


def sample_environment(emitters, u: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Directions towards the environment for (n, 2) uniforms: ``(direction (n, 3)
    unit, radiance (n, 3) arriving along it, density (n,) per steradian)``."""
    direction = square_to_uniform_sphere(u)
    radiance = jnp.broadcast_to(emitters.constant_radiance, direction.shape)
    return direction, radiance, square_to_uniform_sphere_pdf(direction)


def environment_pdf(emitters, direction: jax.Array) -> jax.Array:
    """Density per steradian (n,) with which :func:`sample_environment` picks
    `direction` (n, 3), for the MIS weight of BSDF-sampled rays that escape."""
    del emitters
    return square_to_uniform_sphere_pdf(direction)
