"""The rough conductor: a microfacet BRDF with the conductor Fresnel term, sampled
with the distribution of visible normals.

``f(wi, wo) = F(wi . m) D(m) G(wi, wo, m) / (4 cos(theta_i) cos(theta_o))`` with
``m = normalize(wi + wo)``; ``D`` is GGX or Beckmann and ``G`` height-correlated or
separable per row (:mod:`jaxrt.bsdfs.distribution`; GGX and correlated by default),
one-sided: 0 unless both directions are above the surface.  Single scattering only,
so energy is lost at high roughness (no multiple-scattering compensation).

Sampling draws `m` from :func:`~jaxrt.bsdfs.distribution.sample_visible` and
reflects `wi` about it, so ``pdf(wo) = D_wi(m) / (4 wi . m)``.  Reflections about a
visible normal can still point below the horizon; those samples fail (pdf and weight
0), which is why this pdf integrates to *less* than 1 over the hemisphere: the
missing mass is exactly the probability of a failed sample, the energy the
single-scattering model loses to paths that would bounce again on the microsurface.

`params`: ``eta``, ``k`` (n, 3), ``roughness`` (n,) alpha (clamped to
:data:`~jaxrt.bsdfs.microfacet.ALPHA_MIN`), ``specular_reflectance`` (n, 3), and
optionally ``distribution``, ``shadowing`` (n,) int32 (see
:mod:`~jaxrt.bsdfs.distribution`).
Conventions: :mod:`jaxrt.bsdfs.bsdf_sample`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxrt.vecmath import as_float, dot, normalize, reflect, safe_div
from jaxrt.bsdfs.bsdf_sample import BSDFSample
from jaxrt.bsdfs.fresnel import fresnel_conductor
from jaxrt.bsdfs import distribution

__all__ = ["eval", "pdf", "sample"]


def _fresnel(params: dict, cos_im: Array) -> Array:
    f = fresnel_conductor(cos_im, params["eta"], params["k"])
    return f * jnp.asarray(params["specular_reflectance"], dtype=cos_im.dtype)


def eval(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, "n 3"]:  # noqa: A001
    """``F D G / (4 cos(theta_i))`` (the BRDF times cos(theta_o)) above the surface.

    **Arguments:**

    - `params`: ``eta``, ``k``, ``specular_reflectance`` (n, 3), ``roughness`` (n,).
    - `wi`, `wo`: (n, 3) unit directions in the local frame.

    **Returns:** (n, 3) BSDF times the cosine of `wo`; 0 if either direction is not
    strictly above the surface.
    """
    wi = as_float(wi)
    wo = jnp.asarray(wo, dtype=wi.dtype)
    cos_i = wi[..., 2]
    active = (cos_i > 0) & (wo[..., 2] > 0)
    m = normalize(wi + wo)
    dg = distribution.d(params, m) * distribution.g(params, wi, wo, m)
    value = jnp.where(active, dg / (4 * jnp.where(active, cos_i, 1)), 0)
    return _fresnel(params, dot(wi, m)) * value[..., None]


def pdf(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """Density of :func:`sample`'s successful samples: ``D_wi(m) / (4 wi . m)``.

    **Arguments:** as :func:`eval`.

    **Returns:** (n,) density per steradian of `wo`; 0 if either direction is not
    strictly above the surface.
    """
    wi = as_float(wi)
    wo = jnp.asarray(wo, dtype=wi.dtype)
    active = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    m = normalize(wi + wo)
    # |dm / dwo| = 1 / (4 |wo . m|), the Jacobian of the reflection about m.
    density = safe_div(distribution.visible_pdf(params, wi, m), 4 * dot(wi, m))
    return jnp.where(active, density, 0)


def sample(
    params: dict, wi: Float[Array, "n 3"], u_lobe: Float[Array, " n"], u: Float[Array, "n 2"]
) -> BSDFSample:
    """Reflect `wi` about a visible microfacet normal.

    **Arguments:**

    - `params`: as :func:`eval`.
    - `wi`: (n, 3) unit directions.
    - `u_lobe`: (n,) unused (one lobe), kept so every BSDF samples alike.
    - `u`: (n, 2) uniform samples in [0, 1)^2, driving the microfacet normal.

    **Returns:** a :class:`BSDFSample` with ``weight = F G / G1(wi)``; failed where
    `wi` is not above the surface or `wo` falls below it.
    """
    del u_lobe
    wi = as_float(wi)
    m = distribution.sample_visible(params, wi, jnp.asarray(u, dtype=wi.dtype))
    wo = jax.lax.stop_gradient(reflect(wi, m))
    active = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    # The half vector of (wi, detached wo) equals m up to rounding; recomputing it
    # lets the weight depend on wi the way eval does.
    m = normalize(wi + wo)
    cos_im = dot(wi, m)
    density = jax.lax.stop_gradient(safe_div(distribution.visible_pdf(params, wi, m), 4 * cos_im))
    # f cos / pdf = F D G / (D G1): D cancels in value, but stays in the numerator so
    # that the gradient is d(eval)/d(params) / pdf with the pdf (D G1) detached.
    d = distribution.d(params, m)
    g1_i = distribution.g1(params, wi, m)
    ratio = safe_div(d * distribution.g(params, wi, wo, m), jax.lax.stop_gradient(d * g1_i))
    ratio = jnp.where(active, ratio, 0)
    return BSDFSample(
        wo=wo,
        pdf=jnp.where(active, density, 0),
        weight=_fresnel(params, cos_im) * ratio[..., None],
        delta=jnp.zeros(active.shape, bool),
        eta=jnp.ones(active.shape, wi.dtype),
    )
