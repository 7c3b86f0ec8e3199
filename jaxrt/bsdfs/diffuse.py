"""The smooth diffuse (Lambertian) BSDF, one-sided, sampled by cosine-weighted directions.

``f = reflectance / pi`` for `wi` and `wo` both above the surface, 0 otherwise
(Mitsuba's one-sided semantics; two-sided materials flip the shading frame in the
integrator so that `wi` is always above).  Conventions: :mod:`jaxrt.bsdfs.bsdf_sample`.

`params`: ``reflectance`` (n, 3), linear RGB, textures already looked up.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxrt.vecmath import as_float
from jaxrt.bsdfs.bsdf_sample import BSDFSample
from jaxrt.sampling.warp import square_to_cosine_hemisphere

__all__ = ["eval", "pdf", "sample"]


def eval(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, "n 3"]:  # noqa: A001
    """``reflectance / pi * cos(theta_o)`` for both directions above the surface.

    **Arguments:**

    - `params`: ``{"reflectance": (n, 3)}``.
    - `wi`, `wo`: (n, 3) unit directions in the local frame.

    **Returns:** (n, 3) BSDF times the cosine of `wo`.
    """
    wi = as_float(wi)
    wo = jnp.asarray(wo, dtype=wi.dtype)
    reflectance = jnp.asarray(params["reflectance"], dtype=wi.dtype)
    active = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    cos_o = jnp.where(active, wo[..., 2], 0)
    return reflectance * (cos_o * (1 / math.pi))[..., None]


def pdf(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """Density of :func:`sample`: ``cos(theta_o) / pi`` for both directions above the surface.

    **Arguments:** as :func:`eval` (`params` is unused: the density is the same for
    every reflectance).

    **Returns:** (n,) density per steradian.
    """
    wi = as_float(wi)
    wo = jnp.asarray(wo, dtype=wi.dtype)
    active = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    return jnp.where(active, wo[..., 2], 0) * (1 / math.pi)


def sample(
    params: dict, wi: Float[Array, "n 3"], u_lobe: Float[Array, " n"], u: Float[Array, "n 2"]
) -> BSDFSample:
    """Cosine-weighted direction; the weight is the reflectance itself.

    **Arguments:**

    - `params`: ``{"reflectance": (n, 3)}``.
    - `wi`: (n, 3) unit directions.
    - `u_lobe`: (n,) uniform sample, unused (one lobe), kept so every BSDF samples alike.
    - `u`: (n, 2) uniform samples in [0, 1)^2.

    **Returns:** a :class:`BSDFSample`; failed where `wi` is not above the surface
    (or, measure zero, where `wo` lands on the horizon).
    """
    del u_lobe
    wi = as_float(wi)
    reflectance = jnp.asarray(params["reflectance"], dtype=wi.dtype)
    wo = jax.lax.stop_gradient(square_to_cosine_hemisphere(jnp.asarray(u, dtype=wi.dtype)))
    active = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    # The density does not depend on the reflectance, so weight = f cos / pdf =
    # reflectance exactly, with exactly the gradient of eval / detached pdf.
    return BSDFSample(
        wo=wo,
        pdf=jnp.where(active, wo[..., 2] * (1 / math.pi), 0),
        weight=jnp.where(active[..., None], reflectance, 0),
        delta=jnp.zeros(active.shape, bool),
        eta=jnp.ones(active.shape, wi.dtype),
    )
