"""The microfacet model of a rough lobe, chosen per row: the normal distribution
(GGX or Beckmann) and the shadowing term (height-correlated or separable Smith).

The scene format's ``distribution`` and ``shadowing`` keys arrive as the (n,) int32
arrays ``params["distribution"]`` (:data:`GGX` = 0, :data:`BECKMANN` = 1) and
``params["shadowing"]`` (:data:`CORRELATED` = 0, :data:`SEPARABLE` = 1), so changing
them does not change the compiled program: where the arrays are present both
distributions are evaluated for every row and selected (each is NaN-free on the
other's rows, which keeps ``where``'s gradients clean).  Where they are absent (params
built by hand) the lobe is GGX with correlated shadowing and only that code is traced.
Where a key holds a Python int, every row shares that choice and only its code is
traced (the integrator's dispatch does this for choices a scene's rough rows all
share: :func:`jaxrt.materials.shared_choices`).

The functions take the row's `params` (``roughness`` is the alpha of either
distribution) and otherwise follow :mod:`jaxrt.bsdfs.microfacet` and
:mod:`jaxrt.bsdfs.beckmann`.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxrt.bsdfs import beckmann, microfacet

__all__ = [
    "DISTRIBUTIONS",
    "SHADOWINGS",
    "GGX",
    "BECKMANN",
    "CORRELATED",
    "SEPARABLE",
    "d",
    "g1",
    "g",
    "sample_visible",
    "visible_pdf",
]

DISTRIBUTIONS = ("ggx", "beckmann")
SHADOWINGS = ("correlated", "separable")
GGX, BECKMANN = 0, 1
CORRELATED, SEPARABLE = 0, 1


def _pick(params: dict, key: str, value: int, if_true: Array, if_false: Array) -> Array:
    """`if_true` on rows whose ``params[key] == value``, else `if_false`.  A Python int
    ``params[key]`` is a choice every row shares, fixed in the program: the other
    branch is dead code, which XLA drops."""
    if isinstance(params[key], int):
        return if_true if params[key] == value else if_false
    mask = jnp.asarray(params[key]) == value
    return jnp.where(mask.reshape(mask.shape + (1,) * (if_true.ndim - mask.ndim)), if_true, if_false)


def d(params: dict, m: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """(n,) density of normals `m` (n, 3), per steradian."""
    alpha = params["roughness"]
    ggx = microfacet.ggx_d(m, alpha)
    if "distribution" not in params:
        return ggx
    return _pick(params, "distribution", BECKMANN, beckmann.beckmann_d(m, alpha), ggx)


def g1(params: dict, w: Float[Array, "n 3"], m: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """(n,) Smith masking of facets `m` seen from `w`."""
    alpha = params["roughness"]
    ggx = microfacet.ggx_g1(w, m, alpha)
    if "distribution" not in params:
        return ggx
    return _pick(params, "distribution", BECKMANN, beckmann.beckmann_g1(w, m, alpha), ggx)


def g(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"], m: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """(n,) masking-shadowing: correlated ``1 / (1 + Lambda_i + Lambda_o)`` or separable
    ``G1(wi) G1(wo)`` per row."""
    alpha = params["roughness"]
    correlated = microfacet.ggx_g(wi, wo, m, alpha)
    if "distribution" in params:
        correlated = _pick(params, "distribution", BECKMANN, beckmann.beckmann_g(wi, wo, m, alpha), correlated)
    if "shadowing" not in params:
        return correlated
    separable = g1(params, wi, m) * g1(params, wo, m)
    return _pick(params, "shadowing", SEPARABLE, separable, correlated)


def sample_visible(params: dict, wi: Float[Array, "n 3"], u: Float[Array, "n 2"]) -> Float[Array, "n 3"]:
    """(n, 3) normals drawn from the distribution of normals visible from `wi` (z >= 0)."""
    alpha = params["roughness"]
    ggx = microfacet.sample_ggx_visible(wi, alpha, u)
    if "distribution" not in params:
        return ggx
    return _pick(params, "distribution", BECKMANN, beckmann.sample_beckmann_visible(wi, alpha, u), ggx)


def visible_pdf(params: dict, wi: Float[Array, "n 3"], m: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """(n,) density of :func:`sample_visible`, per steradian of `m`."""
    alpha = params["roughness"]
    ggx = microfacet.ggx_visible_pdf(wi, m, alpha)
    if "distribution" not in params:
        return ggx
    return _pick(params, "distribution", BECKMANN, beckmann.beckmann_visible_pdf(wi, m, alpha), ggx)
