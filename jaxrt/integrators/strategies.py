"""Estimator strategies of the path tracer, selectable per render: MIS weighting and
Russian-roulette survival.

Each strategy is a small pure function of pdfs or path state, chosen by an integer
code that lives in the scene's integrator arrays, not in the program: an experiment
comparing seven MIS heuristics or sweeping a survival probability compiles once.

MIS (the lecture's "MIS revisited" slides; Veach 1997 ch. 9).  Two techniques can
produce a path that ends on an area light, a sphere light or the environment: next
event estimation (density ``p_nee``,
light selection included, per solid angle) and BSDF sampling (``p_bsdf``).  Each
technique's contribution is multiplied by its weight, and for every path the weights
of the techniques that can produce it sum to one:

- ``bsdf``: BSDF sampling only (NEE weight 0);
- ``nee``: NEE only (BSDF-sampled hits on lights weight 0);
- ``uniform``: 1/2 each (1 for a technique whose partner cannot produce the path);
- ``balance``: ``p_a / (p_a + p_b)``;
- ``power``: ``p_a^beta / (p_a^beta + p_b^beta)`` (beta = ``mis_beta``, default 2);
- ``max``: 1 for the technique with the larger density, 0 for the other (NEE wins
  exact ties, so exactly one technique counts);
- ``one_sample``: the lecture's "randomly pick a distribution": at each vertex one
  of the two techniques is picked with probability 1/2 (a per-vertex random bit),
  and only the picked one counts, with the one-sample balance weight
  ``p_a / (c_a (p_a + p_b)) * p_a``, i.e. twice the balance weight (Veach 1997,
  9.2.4).  Both techniques still draw their samples (the BSDF sample continues the
  path); NEE skips its shadow ray when it is not picked.

Paths only one technique can produce always get weight 1 from it, under every mode
(so every mode is unbiased): emission reached through a delta BSDF lobe (NEE cannot
sample it), and point, spot, projector or directional lights (BSDF sampling cannot
hit them; so ``bsdf`` means "BSDF sampling wherever NEE has a partner").

Russian roulette, applied to indirect light only, after NEE at a vertex has been
added (a terminated path keeps it), at vertices whose path has at least
``rr_depth`` segments.  A surviving path is divided by its survival probability q:

- ``off``: q = 1;
- ``fixed``: q = ``rr_p``;
- ``albedo``: the lecture's first rule, ``clamp((r + g + b) / 3 of the vertex albedo, 0.1, 0.9)``;
- ``throughput``: the lecture's "better" rule, ``clamp(max(r, g, b) of the throughput, 0, 1)``;
- ``pbrt``: pbrt-v4's, ``min(1, max(throughput * eta_scale))`` (pbrt terminates with
  probability ``1 - max(...)`` when that maximum is below 1);
- ``mitsuba``: Mitsuba 3's, ``min(max(throughput) * eta_scale, 0.95)``;
- ``max_albedo``: the lecture's "better" rule as its slide writes it,
  ``clamp(max(r, g, b) of the vertex albedo, 0, 1)``: the colour of the last vertex,
  not of the path.  It is 0 only where the albedo is black, where the BSDF (whose
  normal-incidence reflectance the albedo is) sends nothing onwards, so it stays
  unbiased; a glass vertex's albedo is its reflectance alone (about 0.04), which
  kills most paths through glass and weights the survivors 25-fold.

``eta_scale`` is the product of the squared relative IORs of the refractions so far,
which cancels the radiance scaling a refraction puts in the throughput.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.vecmath import component_max, component_sum
from jaxrt.vocabulary import MIS_MODES, RR_MODES

_SMALLEST_NORMAL = float(np.finfo(np.float32).tiny)
_BSDF, _NEE, _UNIFORM, _BALANCE, _POWER, _ONE_SAMPLE = (
    MIS_MODES.index(m) for m in ("bsdf", "nee", "uniform", "balance", "power", "one_sample")
)


def mis_weight(
    mode: jax.Array, beta: jax.Array, p_this: jax.Array, p_other: jax.Array, this_is_nee: bool,
    picked: jax.Array | None = None,
) -> jax.Array:
    """Weight of a sample drawn by one technique (density `p_this`) against the other
    (density `p_other` of the same path), for the heuristic with code `mode`.

    Densities must be detached (MIS weights carry no gradient).  A zero `p_other`
    means the other technique cannot produce the path: weight 1.  `picked` (n,) bool:
    whether ``one_sample`` picked this technique at the vertex (None: picked).
    """
    p_this = jax.lax.stop_gradient(p_this)
    p_other = jax.lax.stop_gradient(p_other)
    alone = p_other <= 0
    # Double where: 0/0 cannot arise in the selected branch, and gradients stay finite.
    total = p_this + p_other
    balance = p_this / jnp.where(total > 0, total, 1.0)

    # p^b / (p^b + q^b) from t = (smaller / larger)^b in [0, 1]: the larger density's
    # weight is 1 / (1 + t), the smaller's t / (1 + t).  t underflows only towards the
    # right limit, where p^b and q^b would both underflow to 0 (or overflow) at a
    # large beta and the weights would stop summing to one; and both techniques of a
    # path compute the same t, so their weights sum to one within a rounding.
    # Densities below float32's smallest normal count as 0 (XLA:CPU flushes subnormals,
    # so a subnormal divisor would give 0/0 there; a NaN weight in a dead lane would
    # turn reverse mode's zero cotangents into NaN).
    larger = jnp.maximum(p_this, p_other)
    normal = larger >= _SMALLEST_NORMAL
    tie = jnp.where(p_this == p_other, 1.0, 0.0)  # both techniques take 1 / (1 + t) at a tie: t = 1
    ratio = jnp.where(normal, jnp.minimum(p_this, p_other) / jnp.where(normal, larger, 1.0), tie)

    def power(raise_to):
        t = raise_to(ratio)
        return jnp.where(p_this >= p_other, 1.0, t) / (1.0 + t)

    # The ratio's power only under the power heuristic: XLA:CPU's pow is as costly as
    # the rest of the weight fifteen times over (0.11 against 0.007 ms for 8192
    # lanes, and three weights per path vertex): a call to libm's scalar powf per
    # element.  So the usual beta = 2 (Veach's, and Mitsuba's fixed choice) squares.
    # Likewise a chain of selects on the mode, not a stack of every mode's weight and
    # a gather from it.
    def power_any_beta():
        return jax.lax.cond(
            beta == 2.0, lambda: power(lambda r: r * r), lambda: power(lambda r: jnp.power(r, beta))
        )

    power_weight = jax.lax.cond(mode == _POWER, power_any_beta, lambda: jnp.zeros_like(p_this))
    wins = p_this >= p_other if this_is_nee else p_this > p_other
    w = jnp.where(mode == _BALANCE, balance, jnp.where(mode == _POWER, power_weight, wins.astype(p_this.dtype)))
    w = jnp.where(mode == _UNIFORM, 0.5, w)
    # One-sample MIS with probability 1/2 each: the picked technique's estimate is
    # divided by 1/2 too (pure selects: no second conditional on the mode).
    chosen = jnp.ones_like(alone) if picked is None else picked
    w = jnp.where(mode == _ONE_SAMPLE, jnp.where(chosen, 2.0 * balance, 0.0), w)
    w = jnp.where(mode == _BSDF, 0.0 if this_is_nee else 1.0, w)
    w = jnp.where(mode == _NEE, 1.0 if this_is_nee else 0.0, w)
    # A path only this technique can produce gets weight 1 under every mode, so
    # every mode is unbiased (``bsdf`` still uses NEE for point lights, which BSDF
    # sampling can never hit).
    return jnp.where(alone, 1.0, w)


def survival_probability(
    mode: jax.Array, fixed_p: jax.Array, throughput: jax.Array, albedo: Callable[[], jax.Array], eta_scale: jax.Array
) -> jax.Array:
    """Survival probability q (n,) of each path under the RR policy with code `mode`.

    `throughput` (n, 3) after the BSDF sample at this vertex, `albedo()` the (n, 3)
    albedo of the vertex, `eta_scale` (n,).  Detached: RR decisions carry no
    gradient.

    Only the ``albedo`` and ``max_albedo`` policies read the albedo, and the policy is a run-time code,
    so `albedo` is called under a conditional on it: the other policies skip its
    work (every material kind's albedo with its texture lookups, on every lane: 8.6 %
    of the kernel time of a thinlens vertex when it was always computed).
    """
    throughput = jax.lax.stop_gradient(throughput)
    reads_albedo = (mode == RR_MODES.index("albedo")) | (mode == RR_MODES.index("max_albedo"))
    albedo = jax.lax.stop_gradient(jax.lax.cond(reads_albedo, albedo, lambda: jnp.zeros_like(throughput)))
    t_max = component_max(throughput)
    by_mode = jnp.stack(
        [
            jnp.ones_like(t_max),
            jnp.broadcast_to(fixed_p, t_max.shape),
            jnp.clip(component_sum(albedo) / 3.0, 0.1, 0.9),
            jnp.clip(t_max, 0.0, 1.0),
            jnp.minimum(1.0, t_max * eta_scale),
            jnp.minimum(t_max * eta_scale, 0.95),
            jnp.clip(component_max(albedo), 0.0, 1.0),
        ]
    )
    return jnp.take(by_mode, mode, axis=0)
