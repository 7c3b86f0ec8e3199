"""Host-side tables of a rough dielectric interface's directional albedos, for
``model: mitsuba`` plastic rows (Mitsuba 3's ``roughplastic``).

For ``mu = cos(theta_i)``, the fractions of light from `wi` that the rough interface
(relative index `eta`, the coat's microfacet lobe) reflects and transmits, single
scattering::

    E_spec(mu; eta) = int F(wi . m) D G / (4 cos(theta_i)) dwo          (upper hemisphere)
    T_spec(mu; eta) = int (1 - F) |wi.m| |wo.m| eta_o^2 D G / (...) dwo  (lower hemisphere)

``E_spec + T_spec < 1``: the difference is the single-scattering loss.  Mitsuba's
roughplastic tabulates the *external transmittance* ``t(mu) = T_spec(mu; eta)`` (its
``eval_transmittance``, not ``1 - E_spec``: measured against Mitsuba 3.x, ``1 -
E_spec`` puts its diffuse lobe off by 3-7 % at alpha = 0.1-0.3, ``T_spec`` matches to
5e-4) at the 64 cosines :func:`table_cosines`, and the internal diffuse reflectance
``2 mean(E_spec(mu; 1 / eta) mu)`` over the same cosines, once per material.

Both integrals are taken, as in Mitsuba's ``eval_reflectance`` /
``eval_transmittance``, over the square of the lobe's own visible-normal sampler
(:func:`jaxrt.bsdfs.distribution.sample_visible`), whose sample weights are ``F G /
G1(wi)`` and ``(1 - F) G / G1(wi)`` (``F G1(wo)`` and ``(1 - F) G1(wo)`` for separable
shadowing; the correlated G of a refraction is taken as ``1 / (1 + Lambda_i +
Lambda_o)``), with a tensor Gauss-Legendre rule.  The integrands kink where the
outgoing direction crosses the horizon (and at the critical angle inside, ``eta <
1``), so the rule converges only algebraically: :data:`NODES` per axis
(:data:`INTERNAL_NODES` for ``eta < 1``) keep the external tables (eta 1.49) within
2e-4 of a 256-node reference; the internal ones (``1 / eta``, with total internal
reflection) are within 1.3e-3 pointwise for GGX, less after the 64-angle average that
makes the internal reflectance (measured against a 256-node rule; Mitsuba
itself uses 32 and 128 nodes).  Runs in float32 on
the default JAX device, jitted once per node count; results are cached per (eta,
alpha, distribution, shadowing).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.bsdfs import distribution
from jaxrt.vecmath import dot, reflect
from jaxrt.bsdfs.fresnel import fresnel_dielectric
from jaxrt.xla.table_cache import cached_tables

__all__ = [
    "NODES",
    "INTERNAL_NODES",
    "table_cosines",
    "specular_albedo",
    "specular_transmittance",
    "mitsuba_plastic_tables",
]

NODES = 64
INTERNAL_NODES = 128


def table_cosines(size: int = 64) -> np.ndarray:
    """(size,) Mitsuba's table abscissae ``max(i / (size - 1), 1e-6)``."""
    return np.maximum(np.linspace(0, 1, size), 1e-6)


@functools.lru_cache(maxsize=4)
def _rule(nodes: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(nodes)
    ux, uy = np.meshgrid(0.5 * (x + 1), 0.5 * (x + 1))
    wx, wy = np.meshgrid(0.5 * w, 0.5 * w)
    return np.stack([ux.ravel(), uy.ravel()], -1).astype(np.float32), (wx * wy).ravel()


@functools.partial(jax.jit, static_argnames=("nodes",))
def _albedo(mu, eta, alpha, dist, shadowing, *, nodes: int):
    u, weight = (jnp.asarray(a, jnp.float32) for a in _rule(nodes))
    k, q = mu.shape[0], u.shape[0]
    wi = jnp.stack([jnp.sqrt(jnp.maximum(1 - mu * mu, 0)), jnp.zeros_like(mu), mu], -1)
    wi = jnp.broadcast_to(wi[:, None, :], (k, q, 3)).reshape(k * q, 3)
    uu = jnp.broadcast_to(u[None], (k, q, 2)).reshape(k * q, 2)
    params = {
        "roughness": jnp.full((k * q,), alpha, jnp.float32),
        "distribution": jnp.full((k * q,), dist, jnp.int32),
        "shadowing": jnp.full((k * q,), shadowing, jnp.int32),
    }
    m = distribution.sample_visible(params, wi, uu)
    cos_im = dot(wi, m)
    f, cos_t, _, eta_ti = fresnel_dielectric(cos_im, jnp.full((k * q,), eta, jnp.float32))
    g1_i = distribution.g1(params, wi, m)
    inv_g1_i = jnp.where(g1_i > 0, 1 / jnp.where(g1_i > 0, g1_i, 1), 0)
    wo = reflect(wi, m)
    reflected = jnp.where(wo[:, 2] > 0, f * distribution.g(params, wi, wo, m) * inv_g1_i, 0)
    wt = m * (cos_im * eta_ti + cos_t)[:, None] - wi * eta_ti[:, None]
    transmitted = jnp.where(wt[:, 2] < 0, (1 - f) * distribution.g(params, wi, wt, m) * inv_g1_i, 0)
    return (jnp.sum(reflected.reshape(k, q) * weight[None], axis=-1),
            jnp.sum(transmitted.reshape(k, q) * weight[None], axis=-1))


def _integrals(mu, eta, alpha, dist, shadowing, nodes):
    if nodes is None:
        nodes = NODES if eta >= 1 else INTERNAL_NODES
    mu = jnp.asarray(np.asarray(mu, np.float32))
    r, t = _albedo(mu, jnp.float32(eta), jnp.float32(alpha), jnp.int32(dist), jnp.int32(shadowing), nodes=nodes)
    return np.asarray(r, np.float64), np.asarray(t, np.float64)


def specular_transmittance(
    mu: np.ndarray, eta: float, alpha: float, dist: int = distribution.GGX,
    shadowing: int = distribution.CORRELATED, nodes: int | None = None,
) -> np.ndarray:
    """``T_spec``: directional transmittance of the rough dielectric interface (the
    light from `wi` refracted through it, single scattering).  Arguments and returns
    as :func:`specular_albedo`."""
    return _integrals(mu, eta, alpha, dist, shadowing, nodes)[1]


def specular_albedo(
    mu: np.ndarray, eta: float, alpha: float, dist: int = distribution.GGX,
    shadowing: int = distribution.CORRELATED, nodes: int | None = None,
) -> np.ndarray:
    """``E_spec``: directional albedo of the rough dielectric reflection lobe.

    **Arguments:**

    - `mu`: (k,) cosines of the incident direction, in (0, 1].
    - `eta`: relative index of the interface (interior over exterior; < 1 from inside).
    - `alpha`: roughness; `dist`, `shadowing`: :mod:`~jaxrt.bsdfs.distribution` codes.
    - `nodes`: Gauss-Legendre nodes per axis (default :data:`NODES`, or
      :data:`INTERNAL_NODES` for ``eta < 1``).

    **Returns:** (k,) float64 albedo in [0, 1].
    """
    return _integrals(mu, eta, alpha, dist, shadowing, nodes)[0]


@functools.lru_cache(maxsize=1024)
def mitsuba_plastic_tables(
    eta: float, alpha: float, dist: int = distribution.GGX, shadowing: int = distribution.CORRELATED,
    size: int = 64,
) -> tuple[np.ndarray, float]:
    """Mitsuba ``roughplastic``'s precomputed tables for one material.

    **Arguments:** `eta` the coat's relative index (> 0); `alpha`, `dist`,
    `shadowing` the coat's lobe; `size` the table length.

    **Returns:** ``(transmittance, internal_reflectance)``: (size,) ``T_spec(mu;
    eta)`` at :func:`table_cosines`, and ``2 mean(E_spec(mu; 1 / eta) mu)``.  Read-only.
    """
    def compute():
        mu = table_cosines(size)
        internal = 2 * np.mean(specular_albedo(mu, 1 / eta, alpha, dist, shadowing) * mu)
        return {"transmittance": specular_transmittance(mu, eta, alpha, dist, shadowing), "internal": internal}

    # Kept on disk: computing them is a JAX program of its own, seconds per load.
    tables = cached_tables(("mitsuba_plastic_tables", float(eta), float(alpha), int(dist), int(shadowing), size), compute)
    transmittance = np.array(tables["transmittance"], np.float64)
    transmittance.setflags(write=False)
    return transmittance, float(tables["internal"])
