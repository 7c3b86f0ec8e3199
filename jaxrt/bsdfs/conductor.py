"""The ``conductor`` material kind: smooth or rough, chosen per row by its roughness.

Rows with ``roughness < SMOOTH_ROUGHNESS`` use the delta mirror of
:mod:`jaxrt.bsdfs.smooth_conductor` (the scene format's ``roughness: 0``), the others
the GGX lobe of :mod:`jaxrt.bsdfs.rough_conductor`.  The threshold is pbrt-v4's
"effectively smooth" alpha: below it a GGX lobe is so narrow that sampling it is a
mirror in all but name while evaluating it (for NEE and MIS) only adds noise.
Both branches are computed for every row and selected, so the batch stays a single
program; each branch is NaN-free on the other's rows, which keeps ``where``'s
gradient clean.  Where every row of the scene is smooth (or every one rough), only
that branch is traced (:func:`shared_smoothness`).  Conventions: :mod:`jaxrt.bsdfs.bsdf_sample`.

`params`: ``eta``, ``k``, ``specular_reflectance`` (n, 3), ``roughness`` (n,).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from jaxrt.bsdfs import rough_conductor, smooth_conductor
from jaxrt.vecmath import as_float
from jaxrt.bsdfs.bsdf_sample import BSDFSample

__all__ = ["SMOOTH_ROUGHNESS", "is_smooth", "shared_smoothness", "eval", "pdf", "sample"]

SMOOTH_ROUGHNESS = 1e-3


def shared_smoothness(params: dict) -> bool | None:
    """True (False) where every row is smooth (rough), fixed in the program by a
    Python bool ``params["smooth"]`` (:func:`jaxrt.materials.shared_choices`): the
    other branch is then not traced.  None: decided per row."""
    smooth = params.get("smooth")
    return smooth if isinstance(smooth, bool) else None


def is_smooth(params: dict) -> Bool[Array, " n"]:
    """(n,) whether each row is treated as a perfect mirror."""
    return jnp.asarray(params["roughness"]) < SMOOTH_ROUGHNESS


def eval(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, "n 3"]:  # noqa: A001
    """(n, 3) BSDF times cos(theta_o): the GGX lobe on rough rows, 0 on smooth (delta) rows."""
    shared = shared_smoothness(params)
    if shared:
        return jnp.zeros_like(as_float(wo))
    value = rough_conductor.eval(params, wi, wo)
    return value if shared is False else jnp.where(is_smooth(params)[..., None], 0, value)


def pdf(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """(n,) solid-angle density of :func:`sample`: the GGX one on rough rows, 0 on smooth rows."""
    shared = shared_smoothness(params)
    if shared:
        return jnp.zeros_like(as_float(wo)[..., 0])
    density = rough_conductor.pdf(params, wi, wo)
    return density if shared is False else jnp.where(is_smooth(params), 0, density)


def sample(
    params: dict, wi: Float[Array, "n 3"], u_lobe: Float[Array, " n"], u: Float[Array, "n 2"]
) -> BSDFSample:
    """Mirror direction on smooth rows, visible-normal GGX sample on rough rows.

    **Arguments:** `params` as above; `wi` (n, 3); `u_lobe` (n,) and `u` (n, 2) uniforms.

    **Returns:** a :class:`BSDFSample` (``delta`` True on the smooth rows).
    """
    shared = shared_smoothness(params)
    if shared is not None:
        return (smooth_conductor if shared else rough_conductor).sample(params, wi, u_lobe, u)
    smooth = is_smooth(params)
    a = smooth_conductor.sample(params, wi, u_lobe, u)
    b = rough_conductor.sample(params, wi, u_lobe, u)

    def pick(x, y):
        mask = smooth.reshape(smooth.shape + (1,) * (x.ndim - smooth.ndim))
        return jnp.where(mask, x, y)

    return jax.tree_util.tree_map(pick, a, b)
