"""The smooth dielectric: an interface between two transparent media (glass, water).

Two delta lobes, the mirror reflection and the Snell refraction, chosen with
probabilities F and 1 - F from the exact Fresnel reflectance
(:func:`~jaxrt.bsdfs.fresnel.fresnel_dielectric`), so both lobes are sampled in
proportion to their value and the weight is 1 for reflection.  Beyond the critical
angle F = 1 and every sample reflects (total internal reflection).  Two-sided by
nature: ``wi.z < 0`` means the path arrives from inside, and the relative index is
inverted there.  ``eval`` and ``pdf`` are 0 everywhere (delta lobes; conventions:
:mod:`jaxrt.bsdfs.bsdf_sample`).

**Radiance scaling.**  The path tracer traces from the camera, so it transports
radiance, and radiance is not conserved across a refraction: the flux crossing the
interface is squeezed into a solid angle changed by the squared ratio of the
indices.  Light arrives along `wo` on the side of index n_o and leaves along `wi` on
the side of index n_i, so ``L(wi) = (n_i / n_o)^2 (1 - F) L(wo)``.  In the naming of
:func:`~jaxrt.bsdfs.fresnel.fresnel_dielectric` (incident = the `wi` side),
``n_i / n_o = eta_ti``, and a refraction sample's weight is ``eta_ti^2`` (Mitsuba 3's
``TransportMode::Radiance``).  Importance (light tracing from the emitters) carries no
such factor; it is not implemented.

The material's ``roughness`` is ignored: the rough dielectric is not implemented yet.

`params`: ``int_ior``, ``ext_ior`` (n,) indices inside and outside.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxrt.vecmath import as_float, reflect_z, safe_div
from jaxrt.bsdfs.bsdf_sample import BSDFSample, delta_eval, delta_pdf
from jaxrt.bsdfs.fresnel import fresnel_dielectric

__all__ = ["eval", "pdf", "sample", "relative_ior"]


def relative_ior(params: dict) -> Float[Array, " n"]:
    """(n,) ``int_ior / ext_ior``, the index of the inside (-z side) relative to the outside."""
    return safe_div(jnp.asarray(params["int_ior"]), jnp.asarray(params["ext_ior"]))


# Delta lobes only: no value and no density for any given pair of directions.
eval = delta_eval  # noqa: A001
pdf = delta_pdf


def sample(
    params: dict, wi: Float[Array, "n 3"], u_lobe: Float[Array, " n"], u: Float[Array, "n 2"]
) -> BSDFSample:
    """Reflect with probability F, refract otherwise.

    **Arguments:**

    - `params`: ``int_ior``, ``ext_ior``, each (n,).
    - `wi`: (n, 3) unit directions, on either side.
    - `u_lobe`: (n,) uniform in [0, 1): reflection iff ``u_lobe < F``, so F = 0 never
      reflects and F = 1 always does.
    - `u`: (n, 2) unused (both lobes are deterministic), kept so every BSDF samples alike.

    **Returns:** a delta :class:`BSDFSample`: `pdf` is F or 1 - F, `weight` is 1 for a
    reflection and ``eta_ti^2`` for a refraction (radiance), `eta` is 1 or ``eta_it``.
    The refracted `wo` lies on the other side of the surface.
    """
    del u
    wi = as_float(wi)
    u_lobe = jnp.asarray(u_lobe, dtype=wi.dtype)
    eta = relative_ior(params).astype(wi.dtype)
    f, cos_theta_t, eta_it, eta_ti = fresnel_dielectric(wi[..., 2], eta)
    reflected = u_lobe < f

    # Snell: the tangential part scales by eta_ti and flips (wo points away from the surface).
    refracted = jnp.stack([-eta_ti * wi[..., 0], -eta_ti * wi[..., 1], cos_theta_t], axis=-1)
    wo = jnp.where(reflected[..., None], reflect_z(wi), refracted)

    lobe_probability = jnp.where(reflected, f, 1 - f)
    detached = jax.lax.stop_gradient(lobe_probability)
    # value / probability is 1 (times eta_ti^2) in value; dividing by the detached
    # probability keeps d(value)/d(ior) in the gradient, as detached sampling needs.
    ratio = safe_div(lobe_probability, detached)
    weight = jnp.where(reflected, ratio, ratio * eta_ti * eta_ti)
    return BSDFSample(
        wo=wo,
        pdf=detached,
        weight=jnp.broadcast_to(weight[..., None], wi.shape),
        delta=jnp.ones(reflected.shape, bool),
        eta=jnp.where(reflected, jnp.ones_like(eta_it), eta_it),
    )
