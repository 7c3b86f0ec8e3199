"""The environment as a light: radiance of escaping rays, and NEE directions.

A scene has at most one environment: a constant radiance, an equirectangular map
(:mod:`jaxrt.lights.envmap`) or a cube-map skybox (:mod:`jaxrt.lights.cubemap`).
NEE samples it with one of four strategies (``integrator.env_sampling``):

- ``uniform``: directions uniform over the sphere, density 1/(4 pi) per sr; the
  constant environment's (every direction carries the same radiance, and a density
  that also followed the shading normal would have to be carried by every escaping
  BSDF-sampled ray for its MIS weight);
- ``importance``: an equirectangular map's pixels in proportion to luminance x
  sin(theta), with the exact density (:func:`jaxrt.lights.envmap.sample_env`);
- ``tessellated``: the lecture's tessellated sky, used to choose directions
  (:mod:`jaxrt.lights.tessellated_sky`); MIS weights then use its tabulated
  density on both sides, which keeps them a partition of unity;
- ``tessellated_average``: the lecture's tessellated sky as the lecture lights
  with it: NEE takes each triangle's *average* radiance instead of the sky's
  radiance along the sampled direction (escaping BSDF samples still see the sky
  itself).  **Biased**: a sun is smeared over its triangle, so shadows soften and
  glossy highlights blur.  It is there as a labelled baseline beside the unbiased
  strategies.

Each sampler returns the exact density (the NEE estimate divides by it) and the
density its MIS weight uses (equal to it except for ``tessellated``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxrt.lights.cubemap import cube_radiance
from jaxrt.lights.envmap import env_pdf, env_radiance, sample_env
from jaxrt.lights.tessellated_sky import sample_tessellated_sky_triangle, tessellated_sky_mis_pdf
from jaxrt.sampling.warp import square_to_uniform_sphere, square_to_uniform_sphere_pdf


def environment_radiance(emitters, direction: jax.Array) -> jax.Array:
    """Radiance (n, 3) arriving along `direction` (n, 3, unit) from the environment."""
    if emitters.envmap is not None:
        return env_radiance(emitters.envmap, direction)
    if emitters.skybox is not None:
        return cube_radiance(emitters.skybox, direction)
    return jnp.broadcast_to(emitters.constant_radiance, direction.shape)


def sample_environment(emitters, strategy: str, u: jax.Array, u_choice: jax.Array):
    """Directions towards the environment for (n, 2) and (n,) uniforms:
    ``(direction (n, 3) unit, radiance (n, 3), density (n,), mis density (n,))``,
    densities per steradian."""
    if strategy == "importance":
        direction, radiance, pdf = sample_env(emitters.envmap, u)
        return direction, radiance, pdf, pdf
    if strategy in ("tessellated", "tessellated_average"):
        sky = emitters.sky_sampler
        direction, pdf, triangle = sample_tessellated_sky_triangle(sky, u_choice, u)
        radiance = sky.radiance[triangle] if strategy == "tessellated_average" else environment_radiance(emitters, direction)
        return direction, radiance, pdf, tessellated_sky_mis_pdf(sky, direction)
    direction = square_to_uniform_sphere(u)
    pdf = square_to_uniform_sphere_pdf(direction)
    return direction, environment_radiance(emitters, direction), pdf, pdf


def environment_pdf(emitters, strategy: str, direction: jax.Array) -> jax.Array:
    """The density (n,) an MIS weight uses for an escaping ray's `direction` (n, 3)
    (see :func:`sample_environment`)."""
    if strategy == "importance":
        return env_pdf(emitters.envmap, direction)
    if strategy in ("tessellated", "tessellated_average"):
        return tessellated_sky_mis_pdf(emitters.sky_sampler, direction)
    return square_to_uniform_sphere_pdf(direction)
