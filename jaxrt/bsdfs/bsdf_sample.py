"""What every BSDF's ``sample`` returns, and the conventions the integrator relies on.

Every BSDF module (:mod:`~jaxrt.bsdfs.diffuse`, :mod:`~jaxrt.bsdfs.conductor`,
:mod:`~jaxrt.bsdfs.dielectric`, ...) offers the same three pure functions over a
batch of n shading points, in the local shading frame (z = shading normal; `wi` and
`wo` unit vectors pointing *away* from the surface, Mitsuba's convention; `wi` is
the direction the path arrived from, towards the camera):

- ``eval(params, wi, wo) -> (n, 3)``: ``f(wi, wo) |cos(theta_o)|``, the BSDF times
  the foreshortening of `wo`, for the non-delta part of the BSDF only.
- ``pdf(params, wi, wo) -> (n,)``: the solid-angle density with which ``sample``
  produces `wo`, again for the non-delta part only.
- ``sample(params, wi, u_lobe, u) -> BSDFSample``: `u_lobe` (n,) picks a lobe where
  there is a choice, `u` (n, 2) drives the direction.

`params` is a dict of the kind's rows of the material table (``table.params[kind]``
indexed by material, textures already looked up): (n,) scalars and (n, 3) RGB.

**Radiance, not importance.**  Paths start at the camera, so the BSDFs transport
radiance: refraction into a denser medium scales by ``(eta_i / eta_t)^2`` (see
:mod:`jaxrt.bsdfs.dielectric`).  A light tracer would need the unscaled (importance)
form; none is provided yet.

**Delta lobes** (mirror, smooth glass): ``eval`` and ``pdf`` return 0 for every
direction pair, since a delta lobe has no density; the lobe is reachable only
through ``sample``, which returns ``delta=True``, a ``pdf`` that is the *discrete
probability* of the chosen lobe (1 for a mirror, F or 1 - F for glass) rather than a
density, and ``weight = value / pdf``.  The MIS code must therefore:

1. give emission reached through a ``delta`` sample full weight (NEE cannot sample
   that path, so BSDF sampling is its only strategy) and never feed a delta
   sample's ``pdf`` into a heuristic;
2. expect NEE at a purely delta surface to contribute nothing (``eval`` is 0
   there), so it may skip the shadow ray;
3. for non-delta samples, use ``sample.pdf`` as the BSDF strategy's density of the
   sampled direction and ``pdf(params, wi, wo_light)`` for directions NEE chose;
   both are the same function.

**Failed samples** (`wi` below a one-sided surface, a reflected direction below the
horizon) have ``pdf == 0`` and ``weight == 0``; `wo` is still the direction the
construction produced.  The integrator ends those paths.

**Gradients.**  For non-delta lobes `wo` and `pdf` are detached (``stop_gradient``)
and the gradient of `weight` is that of ``eval(params, wi, wo) / pdf`` with the pdf
held fixed: the derivative of the unbiased estimator under detached sampling.  A
delta lobe's `wo` is a deterministic function of `wi` and the material, so it keeps
its gradient (refraction moves with the IOR); its `weight` is ``value / pdf`` with
the lobe probability `pdf` detached.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from jaxrt.vecmath import as_float

__all__ = ["BSDFSample", "delta_eval", "delta_pdf"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class BSDFSample:
    """A batch of sampled BSDF directions.

    **Fields:**

    - `wo`: (n, 3) sampled unit direction, local frame, pointing away from the surface.
    - `pdf`: (n,) solid-angle density of `wo` (non-delta), or the probability of the
      chosen delta lobe; 0 marks a failed sample.
    - `weight`: (n, 3) ``f |cos(theta_o)| / pdf`` (for delta lobes: lobe value /
      lobe probability), the factor the path throughput is multiplied by.
    - `delta`: (n,) bool, whether `wo` came from a delta lobe.
    - `eta`: (n,) relative index of refraction across the sampled event: eta_t /
      eta_i for a refraction, 1 for a reflection (Mitsuba 3's Russian roulette
      multiplies the throughput by the product of eta^2 along the path).
    """

    wo: Float[Array, "n 3"]
    pdf: Float[Array, " n"]
    weight: Float[Array, "n 3"]
    delta: Bool[Array, " n"]
    eta: Float[Array, " n"]


def delta_eval(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, "n 3"]:
    """``eval`` of a BSDF made of delta lobes only: 0, since a delta lobe has no value
    for any given pair of directions.  Shapes as everywhere."""
    del params, wo
    wi = as_float(wi)
    return jnp.zeros(wi.shape, wi.dtype)


def delta_pdf(params: dict, wi: Float[Array, "n 3"], wo: Float[Array, "n 3"]) -> Float[Array, " n"]:
    """``pdf`` of a BSDF made of delta lobes only: 0 (no density)."""
    del params, wo
    wi = as_float(wi)
    return jnp.zeros(wi.shape[:-1], wi.dtype)
