"""The smooth conductor: a perfect mirror weighted by the conductor's Fresnel reflectance.

A single delta lobe, one-sided: ``eval`` and ``pdf`` are 0 for every direction pair,
and ``sample`` returns the mirror direction with ``delta=True``, ``pdf = 1`` and
``weight = F(cos_theta_i) * specular_reflectance`` (conventions:
:mod:`jaxrt.bsdfs.bsdf_sample`).

`params`: ``eta``, ``k`` (n, 3) complex index per channel, ``specular_reflectance``
(n, 3) multiplier.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxrt.vecmath import as_float, reflect_z
from jaxrt.bsdfs.bsdf_sample import BSDFSample, delta_eval, delta_pdf
from jaxrt.bsdfs.fresnel import fresnel_conductor

__all__ = ["eval", "pdf", "sample"]


# Delta lobes only: no value and no density for any given pair of directions.
eval = delta_eval  # noqa: A001
pdf = delta_pdf


def sample(
    params: dict, wi: Float[Array, "n 3"], u_lobe: Float[Array, " n"], u: Float[Array, "n 2"]
) -> BSDFSample:
    """The mirror direction of `wi`.

    **Arguments:**

    - `params`: ``eta``, ``k``, ``specular_reflectance``, each (n, 3).
    - `wi`: (n, 3) unit directions.
    - `u_lobe`, `u`: unused (the lobe is deterministic), kept so every BSDF samples alike.

    **Returns:** a delta :class:`BSDFSample`; failed where `wi` is not above the surface.
    """
    del u_lobe, u
    wi = as_float(wi)
    cos_i = wi[..., 2]
    active = cos_i > 0
    f = fresnel_conductor(cos_i, params["eta"], params["k"])
    f = f * jnp.asarray(params["specular_reflectance"], dtype=wi.dtype)
    return BSDFSample(
        wo=reflect_z(wi),
        pdf=active.astype(wi.dtype),
        weight=jnp.where(active[..., None], f, 0),
        delta=jnp.ones(active.shape, bool),
        eta=jnp.ones(active.shape, wi.dtype),
    )
