"""The ``plastic`` material kind: a diffuse base under a dielectric coat, smooth or
rough per row by its roughness (Mitsuba 3's ``plastic`` and ``roughplastic``).

**Model.**  Two lobes, one-sided (0 unless `wi` and `wo` are both above the surface):

- *Specular*, reflection off the coat.  Smooth rows (``roughness <
  SMOOTH_ROUGHNESS``, the threshold of :mod:`jaxrt.bsdfs.conductor`) have a delta
  mirror of value ``F(cos theta_i)``; rough rows the GGX lobe of
  :mod:`jaxrt.bsdfs.rough_conductor` (height-correlated G, single scattering) with the
  *dielectric* Fresnel term ``F(wi . m)``.  ``eta = int_ior / ext_ior``; the exact
  unpolarised F of :func:`~jaxrt.bsdfs.fresnel.fresnel_dielectric`.
- *Diffuse*, light that enters the coat, is scattered by the base and leaves again::

      f_diffuse = (1 - F(cos theta_i)) (1 - F(cos theta_o)) reflectance / (pi (1 - Fdr))

  with ``Fdr = int F(mu, eta) 2 mu dmu`` the coat's diffuse Fresnel reflectance from
  outside (:func:`diffuse_transmittance` is ``1 - Fdr``).  This is Mitsuba 3's default
  (``nonlinear = false``) ``reflectance / (eta^2 (1 - Fdr_int))``, rewritten with
  the exact identity ``eta^2 (1 - Fdr_int) = 1 - Fdr_ext`` (the diffuse transmittance
  of an interface is reciprocal up to the ``eta^2`` of radiance).  It is chosen over
  the "nonlinear" ``reflectance / (1 - reflectance Fdr_int)`` (the geometric series of
  internal bounces, which shifts and saturates colours; the material table has no
  flag for it) because it keeps the base colour linear in the reflectance as painted
  or textured, and because it conserves
  energy exactly: the directional albedo of a smooth row is ``F_i + (1 - F_i)
  reflectance``, which is at most 1 and equals 1 for a white base (the two models
  agree there).  It is also exactly the normal-incidence albedo that
  :func:`jaxrt.materials.albedo` reports for Russian roulette.  Rough rows keep the
  same (smooth-interface) diffuse base instead of Mitsuba's precomputed
  rough-transmittance tables ``1 - E_spec(cos theta)``, which would be a table per
  (alpha, eta) here, where both vary per row.  Their albedo is
  ``E_spec(wi) + (1 - F_i) reflectance`` with ``E_spec`` the GGX lobe's directional
  albedo.  The single-scattering loss keeps ``E_spec`` below ``F_i`` almost
  everywhere, but F is convex in the facet angle, so averaging it over the visible
  normals can make ``E_spec`` exceed ``F_i`` by up to ~5e-4 (alpha <= 0.1, theta_i 30-55
  deg; float64 Monte Carlo).  A white rough base can therefore reflect up to 1.0005:
  energy is conserved to that tolerance, which the tests hold it to, and not exactly.

``Fdr`` is integrated by 16-node Gauss-Legendre quadrature in ``mu = cos theta``: for
``eta > 1`` the integrand is analytic on [0, 1] and the rule's error is below float32
precision (2e-7 at ``eta = 1.001``, 1e-15 beyond 1.1, in float64); for ``eta < 1`` (a
coat of lower index than the outside, whose integrand kinks at the critical angle)
the identity above is applied to ``1 / eta``, which keeps that accuracy.

**Sampling.**  The specular lobe is chosen with probability

    p_spec = F_i / (F_i + (1 - F_i) mean(reflectance))

(Mitsuba's ``F_i w / (F_i w + (1 - F_i)(1 - w))`` with its specular sampling weight
``w = 1 / (1 + mean(reflectance))``), i.e. in proportion to the two lobes' albedos on a
smooth row, and iff ``u_lobe < p_spec``; the diffuse lobe is cosine-sampled.  On smooth
rows the specular sample is a delta sample with ``pdf = p_spec`` and ``weight = F_i /
p_spec``; :func:`eval` and :func:`pdf` there cover the diffuse lobe only, with ``pdf =
(1 - p_spec) cos theta_o / pi``.  On rough rows the specular lobe samples GGX visible
normals and :func:`pdf` is the mixture ``p_spec pdf_spec + (1 - p_spec) cos / pi``, the
density of either choice, so ``weight = eval / pdf`` whichever lobe drew `wo` (the
one-sample MIS of the two lobes) and NEE's MIS sees the same density.  A GGX
reflection below the horizon fails (pdf and weight 0), so on rough rows :func:`pdf`
integrates to ``1 - p_spec P(below)``: the single-scattering loss, as in
:mod:`jaxrt.bsdfs.rough_conductor`.  ``p_spec`` depends on the reflectance; like every
sampling decision it is detached in :func:`sample`, so weights have the gradient of
``eval / pdf`` with the pdf held fixed.  Conventions: :mod:`jaxrt.bsdfs.bsdf_sample`.

**``model: mitsuba``** (``params["model"] == MITSUBA``) on rough rows follows Mitsuba 3's
``roughplastic`` instead: ``f_diffuse cos_o = reflectance t(cos_i) t(cos_o) cos_o / (pi
eta^2 (1 - R_int))`` and ``p_spec = (1 - t_i) w / ((1 - t_i) w + t_i (1 - w))``, with
``t`` the per-row 64-entry rough transmittance table and ``R_int`` the internal
reflectance of :mod:`jaxrt.bsdfs.specular_albedo` (computed on the host when the scene
is packed), ``t`` interpolated as Mitsuba's ``lerp_gather`` (:func:`table_lookup`).
Mitsuba's ``w`` uses the mean of a texture over the whole image; here the per-point
reflectance is used (a sampling choice only: the expected image is the same).  Smooth
rows ignore the model: they already agree with Mitsuba's ``plastic`` (checked against
Mitsuba 3: eval within 0.12 %, the gap between Mitsuba's fitted Fdr and the exact
quadrature here; pdf exact).  The specular lobe's distribution and shadowing are the
row's (:mod:`jaxrt.bsdfs.distribution`).

`params`: ``reflectance`` (n, 3) diffuse base, linear RGB, textures already looked up;
``int_ior``, ``ext_ior`` (n,); ``roughness`` (n,) alpha (0 = smooth coat); optionally
``distribution``, ``shadowing``, ``model`` (n,) int32, ``transmittance`` (n, 64) and
``internal_reflectance`` (n,), and ``diffuse_transmittance`` (n,) as
:func:`material_constants` computes it (else it is computed here, per row).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float

from jaxrt.vecmath import as_float, dot, normalize, reflect, reflect_z, safe_div
from jaxrt.vecmath import component_sum
from jaxrt.bsdfs.bsdf_sample import BSDFSample
from jaxrt.bsdfs.conductor import SMOOTH_ROUGHNESS, shared_smoothness
from jaxrt.bsdfs.fresnel import fresnel_dielectric
from jaxrt.bsdfs import distribution
from jaxrt.sampling.warp import square_to_cosine_hemisphere

__all__ = [
    "SMOOTH_ROUGHNESS",
    "is_smooth",
    "relative_ior",
    "diffuse_transmittance",
    "material_constants",
    "specular_probability",
    "MODELS",
    "JAXRT",
    "MITSUBA",
    "TABLE_SIZE",
    "is_mitsuba_rough",
    "table_lookup",
    "eval",
    "pdf",
    "sample",
]

MODELS = ("jaxrt", "mitsuba")
JAXRT, MITSUBA = 0, 1
# Entries of the ``model: mitsuba`` transmittance table, at mu = i / (TABLE_SIZE - 1).
TABLE_SIZE = 64

# Gauss-Legendre nodes and weights on [0, 1], for the integral over mu = cos(theta).
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)
_GL_MU, _GL_WEIGHT = 0.5 * (_GL_NODES + 1), 0.5 * _GL_WEIGHTS


def is_smooth(params: dict) -> Bool[Array, " n"]:
    """(n,) whether each row's coat is a perfect mirror (a delta specular lobe)."""
    return jnp.asarray(params["roughness"]) < SMOOTH_ROUGHNESS


def relative_ior(params: dict, dtype=jnp.float32) -> Float[Array, " n"]:
    """(n,) ``int_ior / ext_ior``, the coat's index relative to the outside."""
    return safe_div(jnp.asarray(params["int_ior"], dtype), jnp.asarray(params["ext_ior"], dtype))


def diffuse_transmittance(eta: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
    """``1 - Fdr(eta) = int (1 - F(mu, eta)) 2 mu dmu``: the fraction of diffuse light
    from outside that enters an interface of relative index `eta`.

    **Arguments:**

    - `eta`: (...) relative index, interior over exterior, > 0.

    **Returns:** (...) transmittance in (0, 1]; exactly 1 for ``eta == 1``.
    """
    eta = as_float(eta)
    above = eta >= 1
    # For eta < 1 the integrand kinks at the critical angle; 1 - Fdr(eta) =
    # eta^2 (1 - Fdr(1 / eta)) moves the quadrature to the smooth side.
    e = jnp.where(above, eta, safe_div(jnp.ones_like(eta), eta))
    shape = e.shape + _GL_MU.shape
    mu = jnp.broadcast_to(jnp.asarray(_GL_MU, eta.dtype), shape)
    f, _, _, _ = fresnel_dielectric(mu, jnp.broadcast_to(e[..., None], shape))
    weight = jnp.broadcast_to(jnp.asarray(2 * _GL_WEIGHT * _GL_MU, eta.dtype), shape)
    t = jnp.sum(weight * (1 - f), axis=-1)
    return jnp.where(above, t, eta * eta * t)


def _has_mitsuba_rows(params: dict) -> bool:
    """Whether any row may follow ``model: mitsuba`` on a rough coat (static: the
    ``model`` codes are present, not fixed to ``jaxrt``, and not every coat is smooth)."""
    model = params.get("model")
    if model is None or shared_smoothness(params) is True:
        return False
    return not isinstance(model, int) or model == MITSUBA


def is_mitsuba_rough(params: dict) -> Bool[Array, " n"]:
    """(n,) rows that follow Mitsuba 3's ``roughplastic`` (``model: mitsuba``, not smooth)."""
    if not _has_mitsuba_rows(params):
        return jnp.zeros(jnp.shape(params["roughness"]), bool)
    return (jnp.asarray(params["model"]) == MITSUBA) & ~is_smooth(params)


def _coat(params: dict, rough):
    """The rough coat's term `rough()` on rough rows, 0 on smooth ones (only the
    branches the rows can take are traced: :func:`shared_smoothness`)."""
    shared = shared_smoothness(params)
    if shared:
        return 0.0
    return rough() if shared is False else jnp.where(is_smooth(params), 0, rough())


def table_lookup(table: Float[Array, "n k"], mu: Float[Array, " n"]) -> Float[Array, " n"]:
    """Linear interpolation of per-row tables sampled at ``mu = i / (k - 1)``, as
    Mitsuba's ``lerp_gather`` (the last interval is extrapolated into for ``mu = 1``).

    **Arguments:** `table` (n, k); `mu` (n,) in [0, 1] (clipped).

    **Returns:** (n,) interpolated values.
    """
    k = table.shape[-1]
    x = jnp.clip(mu, 0, 1) * (k - 1)
    index = jnp.minimum(jnp.floor(x).astype(jnp.int32), k - 2)
    v0 = jnp.take_along_axis(table, index[..., None], axis=-1)[..., 0]
    v1 = jnp.take_along_axis(table, index[..., None] + 1, axis=-1)[..., 0]
    t = x - index.astype(x.dtype)
    return v0 + (v1 - v0) * t


def _mitsuba_transmittance(params: dict, cos_theta: Array) -> Array:
    """(n,) Mitsuba's rough external transmittance ``1 - E_spec(cos_theta)`` (1 off those rows)."""
    if not _has_mitsuba_rows(params):
        return jnp.ones_like(cos_theta)
    return table_lookup(jnp.asarray(params["transmittance"], cos_theta.dtype), cos_theta)


def _reflectance(params: dict, like: Array) -> Array:
    return jnp.asarray(params["reflectance"], dtype=like.dtype)


def _fresnel(cos_theta: Array, eta: Array) -> Array:
    return fresnel_dielectric(cos_theta, eta)[0]


def material_constants(params: dict) -> dict:
    """Per-material values that depend on no direction, computed once per row of the
    material table and gathered per lane by the integrator's dispatch
    (:func:`jaxrt.integrators.bsdf_dispatch`): ``diffuse_transmittance`` (16 Fresnel
    evaluations, otherwise repeated at every lane and every call).  Still a function
    of the scene's parameters, so derivatives flow through it."""
    return {"diffuse_transmittance": diffuse_transmittance(relative_ior(params))}


def specular_probability(params: dict, wi: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """(n,) probability ``p_spec`` with which :func:`sample` picks the specular lobe.

    ``F_i / (F_i + (1 - F_i) mean(reflectance))``; 0 where both lobes are black (an
    index-matched coat over a black base).  On ``model: mitsuba`` rough rows Mitsuba's
    ``(1 - t_i) w / ((1 - t_i) w + t_i (1 - w))``, ``w = 1 / (1 + mean(reflectance))``,
    with ``t_i`` the tabulated rough transmittance.  Not detached (callers that sample
    detach it).

    **Arguments:** `params` as the module; `wi` (n, 3) unit directions.
    """
    wi = as_float(wi)
    f_i = _fresnel(wi[..., 2], relative_ior(params, wi.dtype))
    diffuse_mean = jnp.maximum(component_sum(_reflectance(params, wi)) / 3, 0)
    p_jaxrt = safe_div(f_i, f_i + (1 - f_i) * diffuse_mean)
    if not _has_mitsuba_rows(params):
        return p_jaxrt
    # (1 - t_i) w / ((1 - t_i) w + t_i (1 - w)) multiplied through by 1 + mean.
    r_i = 1 - _mitsuba_transmittance(params, wi[..., 2])
    p_mitsuba = safe_div(r_i, r_i + (1 - r_i) * diffuse_mean)
    return jnp.where(is_mitsuba_rough(params), p_mitsuba, p_jaxrt)


def _diffuse(params: dict, wi: Array, wo: Array, eta: Array) -> Array:
    """(n, 3) diffuse lobe times cos(theta_o), without the one-sided mask."""
    t_i = 1 - _fresnel(wi[..., 2], eta)
    t_o = 1 - _fresnel(wo[..., 2], eta)
    if "diffuse_transmittance" in params:
        transmitted = jnp.asarray(params["diffuse_transmittance"], wi.dtype)
    else:
        transmitted = diffuse_transmittance(eta)
    scale = safe_div(t_i * t_o * jnp.maximum(wo[..., 2], 0), math.pi * transmitted)
    if _has_mitsuba_rows(params):
        # Mitsuba's roughplastic: rough transmittances and its internal reflectance.
        t_i = _mitsuba_transmittance(params, wi[..., 2])
        t_o = _mitsuba_transmittance(params, wo[..., 2])
        internal = jnp.asarray(params["internal_reflectance"], wi.dtype)
        rough = safe_div(t_i * t_o * jnp.maximum(wo[..., 2], 0), math.pi * eta * eta * (1 - internal))
        scale = jnp.where(is_mitsuba_rough(params), rough, scale)
    return _reflectance(params, wi) * scale[..., None]


def _rough_specular(params: dict, wi: Array, wo: Array, eta: Array) -> Array:
    """(n,) microfacet lobe times cos(theta_o) (grey), for both directions above the surface."""
    cos_i = wi[..., 2]
    m = normalize(wi + wo)
    dg = distribution.d(params, m) * distribution.g(params, wi, wo, m)
    return _fresnel(dot(wi, m), eta) * safe_div(dg, 4 * cos_i)


def _rough_specular_pdf(params: dict, wi: Array, wo: Array) -> Array:
    m = normalize(wi + wo)
    # |dm / dwo| = 1 / (4 |wo . m|), the Jacobian of the reflection about m.
    return safe_div(distribution.visible_pdf(params, wi, m), 4 * dot(wi, m))


def eval(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, "n 3"]:  # noqa: A001
    """BSDF times cos(theta_o): diffuse base on smooth rows, GGX coat + base on rough rows.

    **Arguments:**

    - `params`: ``reflectance`` (n, 3), ``int_ior``, ``ext_ior``, ``roughness`` (n,).
    - `wi`, `wo`: (n, 3) unit directions in the local frame.

    **Returns:** (n, 3); 0 unless both directions are strictly above the surface.
    """
    wi = as_float(wi)
    wo = jnp.asarray(wo, dtype=wi.dtype)
    eta = relative_ior(params, wi.dtype)
    active = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    value = _diffuse(params, wi, wo, eta)
    if shared_smoothness(params) is not True:
        value = value + _coat(params, lambda: _rough_specular(params, wi, wo, eta))[..., None]
    return jnp.where(active[..., None], value, 0)


def pdf(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """Solid-angle density of :func:`sample`'s non-delta samples.

    ``(1 - p_spec) cos(theta_o) / pi`` on smooth rows, plus ``p_spec D_wi(m) / (4 wi . m)``
    on rough rows (the mixture).

    **Arguments:** as :func:`eval`.

    **Returns:** (n,) density per steradian; 0 unless both directions are above.
    """
    wi = as_float(wi)
    wo = jnp.asarray(wo, dtype=wi.dtype)
    active = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    p_spec = specular_probability(params, wi)
    specular = _coat(params, lambda: _rough_specular_pdf(params, wi, wo))
    density = p_spec * specular + (1 - p_spec) * jnp.maximum(wo[..., 2], 0) * (1 / math.pi)
    return jnp.where(active, density, 0)


def sample(
    params: dict, wi: Float[Array, "n 3"], u_lobe: Float[Array, " n"], u: Float[Array, "n 2"]
) -> BSDFSample:
    """The coat's reflection with probability ``p_spec`` (``u_lobe < p_spec``), else a
    cosine-weighted direction into the base.

    **Arguments:**

    - `params`: as :func:`eval`.
    - `wi`: (n, 3) unit directions.
    - `u_lobe`: (n,) uniform in [0, 1), picks the lobe.
    - `u`: (n, 2) uniforms in [0, 1)^2, driving the GGX normal or the cosine direction.

    **Returns:** a :class:`BSDFSample`: ``delta`` where a smooth row chose its mirror
    (``pdf = p_spec``, ``weight = F_i / p_spec``), otherwise ``pdf`` = :func:`pdf` and
    ``weight`` = :func:`eval` / :func:`pdf` at `wo`; failed where `wi` is not above
    the surface or a GGX reflection went below it.
    """
    wi = as_float(wi)
    u = jnp.asarray(u, dtype=wi.dtype)
    u_lobe = jnp.asarray(u_lobe, dtype=wi.dtype)
    shared = shared_smoothness(params)
    smooth = is_smooth(params) if shared is None else shared
    eta = relative_ior(params, wi.dtype)
    p_spec = specular_probability(params, wi)
    specular = u_lobe < jax.lax.stop_gradient(p_spec)
    delta = specular & smooth

    wo_diffuse = jax.lax.stop_gradient(square_to_cosine_hemisphere(u))
    if shared:
        # Every coat is a mirror: a specular choice is the delta lobe below.
        wo_sampled = wo_diffuse
    else:
        m = distribution.sample_visible(params, wi, u)
        wo_glossy = jax.lax.stop_gradient(reflect(wi, m))
        wo_sampled = jnp.where(specular[..., None], wo_glossy, wo_diffuse)
    # The mirror direction moves with wi, so it keeps its gradient (a delta lobe).
    wo = jnp.where(delta[..., None], reflect_z(wi), wo_sampled)

    active = (wi[..., 2] > 0) & (wo[..., 2] > 0)
    # Non-delta: eval over the detached mixture density, whichever lobe drew wo.
    density = jax.lax.stop_gradient(pdf(params, wi, wo_sampled))
    ratio = eval(params, wi, wo_sampled) * safe_div(jnp.ones_like(density), density)[..., None]
    # Delta: the mirror's value F_i over its detached probability.
    f_i = _fresnel(wi[..., 2], eta)
    p_detached = jax.lax.stop_gradient(p_spec)
    mirror = safe_div(f_i, p_detached)
    weight = jnp.where(delta[..., None], mirror[..., None], ratio)
    return BSDFSample(
        wo=wo,
        pdf=jnp.where(active, jnp.where(delta, p_detached, density), 0),
        weight=jnp.where(active[..., None], weight, 0),
        delta=delta,
        eta=jnp.ones(delta.shape, wi.dtype),
    )
