"""Fresnel reflectance of a smooth interface: dielectric (real IOR) and conductor
(complex IOR, per RGB channel).

Both are unpolarised (the mean of the s and p reflectances) and exact; neither uses
Schlick's approximation.  `cos_theta_i` is measured against the local normal, so its
sign says which side the light is on.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from jaxrt.vecmath import as_float, safe_div, safe_sqrt

__all__ = ["fresnel_dielectric", "fresnel_conductor"]


def fresnel_dielectric(
    cos_theta_i: Float[ArrayLike, "..."], eta: Float[ArrayLike, "..."]
) -> tuple[Float[Array, "..."], Float[Array, "..."], Float[Array, "..."], Float[Array, "..."]]:
    """Unpolarised Fresnel reflectance of a dielectric interface, from either side.

    The interface separates an exterior (the +z side) from an interior of relative
    index `eta` = n_interior / n_exterior.  ``cos_theta_i < 0`` means the incident
    direction lies inside, and the roles of the two media swap.  Beyond the critical
    angle F is exactly 1 and ``cos_theta_t`` is 0 (total internal reflection).  At
    grazing incidence (``cos_theta_i == 0``) F = 1, except for a matched interface
    (``eta == 1``), which never reflects.

    **Arguments:**

    - `cos_theta_i`: (...) cosine between the incident direction and the normal.
    - `eta`: (...) relative index of refraction, > 0 (broadcasts against `cos_theta_i`).

    **Returns:** ``(F, cos_theta_t, eta_it, eta_ti)``, each (...): the reflectance;
    the cosine of the refracted direction, signed (it lies on the other side, so its
    sign is opposite to `cos_theta_i`'s; 0 under total internal reflection); the
    relative index of the transmitted over the incident side, ``eta_it``
    (``eta`` from outside, ``1/eta`` from inside); and its reciprocal ``eta_ti``.
    """
    cos_theta_i = as_float(cos_theta_i)
    eta = jnp.asarray(eta, dtype=cos_theta_i.dtype)
    outside = cos_theta_i >= 0
    inv_eta = safe_div(jnp.ones_like(eta), eta)
    eta_it = jnp.where(outside, eta, inv_eta)
    eta_ti = jnp.where(outside, inv_eta, eta)

    cos_i = jnp.abs(cos_theta_i)
    # Snell: sin_t = eta_ti sin_i, so cos_t^2 = 1 - eta_ti^2 (1 - cos_i^2), grouped as
    # (1 - eta_ti^2) + (eta_ti cos_i)^2: exact for a matched interface (cos_t = cos_i,
    # where the textbook form rounds 1 - cos_i^2 to 1 at grazing angles and reports
    # total internal reflection), and the cancellation near the critical angle
    # happens once, between two exactly-known terms.
    cos_t_sqr = (1 - eta_ti * eta_ti) + (eta_ti * cos_i) ** 2
    total_internal = cos_t_sqr < 0
    cos_t = safe_sqrt(cos_t_sqr)

    # Both denominators vanish only where cos_i = cos_t = 0, i.e. at grazing
    # incidence on a matched interface; safe_div turns that 0/0 into 0, so F = 0
    # there.  Grazing on an unmatched interface gives a_s = a_p = -1 (F = 1) and the
    # critical angle itself a_s = a_p = 1 (F = 1) with no special case.
    a_s = safe_div(cos_i - eta_it * cos_t, cos_i + eta_it * cos_t)
    a_p = safe_div(eta_it * cos_i - cos_t, eta_it * cos_i + cos_t)
    f = 0.5 * (a_s * a_s + a_p * a_p)
    f = jnp.where(total_internal, jnp.ones_like(f), f)
    cos_theta_t = jnp.where(outside, -cos_t, cos_t)
    return f, cos_theta_t, eta_it, eta_ti


def fresnel_conductor(
    cos_theta_i: Float[ArrayLike, "..."], eta: Float[ArrayLike, "... 3"], k: Float[ArrayLike, "... 3"]
) -> Float[Array, "... 3"]:
    """Unpolarised Fresnel reflectance of a conductor of complex index ``eta + i k``.

    The exact formula for an absorbing medium (Moeller, *Optics*, 1988, as in
    Mitsuba 3's ``fresnel_conductor``), evaluated per channel with real arithmetic.
    The exterior is taken to have index 1 (the scene's conductor `eta`, `k` are
    relative to it).  Only ``|cos_theta_i|`` matters: a conductor is opaque, and the
    caller decides what the back side means.

    **Arguments:**

    - `cos_theta_i`: (...) cosine between the incident direction and the normal
      (or the microfacet normal).
    - `eta`, `k`: (..., 3) real and imaginary parts of the relative index per channel.

    **Returns:** (..., 3) reflectance in [0, 1].
    """
    cos_theta_i = as_float(cos_theta_i)
    eta = jnp.asarray(eta, dtype=cos_theta_i.dtype)
    k = jnp.asarray(k, dtype=cos_theta_i.dtype)
    c = jnp.abs(cos_theta_i)[..., None]
    cos2 = c * c
    sin2 = 1 - cos2
    sin4 = sin2 * sin2

    # a^2 + b^2 = |n^2 - sin^2|, a = Re sqrt(n^2 - sin^2).
    temp = eta * eta - k * k - sin2
    a2_plus_b2 = safe_sqrt(temp * temp + 4 * eta * eta * k * k)
    a = safe_sqrt(0.5 * (a2_plus_b2 + temp))

    term_1 = a2_plus_b2 + cos2
    term_2 = 2 * c * a
    r_s = safe_div(term_1 - term_2, term_1 + term_2)
    term_3 = a2_plus_b2 * cos2 + sin4
    term_4 = term_2 * sin2
    r_p = r_s * safe_div(term_3 - term_4, term_3 + term_4)
    return 0.5 * (r_s + r_p)
