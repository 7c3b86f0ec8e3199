"""Optimal MIS weights (Kondapaneni et al. 2019) for the direct light at a path's
first vertex, learned per pixel while the render runs (``mis: optimal``).

At the first vertex x of a camera path, the direct light ``I = integral f(w) dw``
(``f`` = BSDF x cos x emitted radiance x visibility) is estimated from N light
samples (next event estimation, density ``p_n``) and one BSDF sample (``p_b``).
With ``D = N p_n + p_b``, every sample t gives the ratios ``r_t = g / D`` of K
normalised densities ``g_k`` and its balance-weighted contribution ``c_t`` (``f / D`` where no light hides another),
and the *direct estimator* of the optimal weights is

    F = sum_k alpha_k + sum_t (c_t - alpha . r_t)

for any fixed ``alpha`` (per pixel, technique and colour channel).  The g_k are
the techniques' densities, NEE split by light: one per continuous light slot (up
to :data:`MAX_SEPARATE_LIGHTS`; else one for them all), one for the delta lights
together, and the BSDF's.  Each integrates to one and the samples come from the
mixture ``D``, so ``E[sum_t r_t] = 1`` per technique and F is unbiased whatever
alpha is; ``alpha = 0`` is the balance heuristic, and the alpha that minimises F's
variance solves ``A alpha = b`` with ``A = E[sum_t r_t r_t^T]``, ``b = E[sum_t c_t
r_t]`` (the paper's technique matrix and contribution vector, estimated from the
same samples).  Where f is a combination of the densities (a diffuse surface
under a constant sky: ``f = rho L p_b``), F has no variance at all.  Splitting NEE
by light matters: a surface lit by four lights of different sizes has an f close to
a combination of the four lights' densities, not of their mixture.

The contributions ``c_t`` are the balance heuristic's, weighted in path space as
the path tracer always does (against the density of the light the sample
reaches), so ``sum_t c_t`` is the balance heuristic's unbiased estimate and
``alpha = 0`` renders exactly what ``mis: balance`` renders.  (Weighting them
against every light along the direction instead would be biased where one light
hides another: the light sample of the hidden one is blocked and adds nothing.)
The ratios r need no visibility and are taken in direction space, where for
``E[sum_t r_t] = 1`` the densities are those over the whole sphere of directions,
not only where the sample finds light:

- NEE's density is that of the direction whatever the ray hits
  (:func:`slot_densities`: every area triangle the direction crosses, every sphere
  light whose cone holds it, the environment), so a BSDF sample towards an
  occluded or missed light still counts;
- samples that are point masses in direction space (a delta light chosen by NEE;
  a delta lobe chosen by the BSDF) and failed BSDF samples (density 0) have the
  ratio of their mass over itself (:func:`ratios`).  Their contribution keeps
  weight 1.

The render (:func:`jaxrt.progressive.render`) accumulates ``A`` and ``b`` per pixel
in extra film channels (:func:`statistics_channels`) and solves for alpha (with a
ridge, :data:`RIDGE`) after the passes that end at 4, 8, 16, ... samples per pixel
(:func:`update_points`); the first 4 samples use alpha = 0 (balance).  Each pass's
alpha depends on earlier passes only, so every pass is unbiased and all of them
count: the training costs no samples, only the first passes' higher variance, and
a render of S spp is the first S spp of a longer one.  Vertices after the first use
the balance heuristic.  :func:`jaxrt.progressive.render_image` (gradients) keeps
the alpha the scene holds (0: balance).

Scope (refused otherwise, :func:`check_supported`): an importance-sampled film (not
``splat``), lights NEE can evaluate for any direction (area triangles and sphere
lights, at most :data:`MAX_LIGHTS` slots, delta lights, a uniform or importance-
sampled environment; not analytic-disk area lights or a tessellated sky).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.lights.environment import environment_pdf
from jaxrt.lights.selection import selection_scale
from jaxrt.lights.sphere import sphere_cone_pdf
from jaxrt.vecmath import dot

__all__ = [
    "MAX_SEPARATE_LIGHTS", "MAX_LIGHTS", "FIRST_UPDATE", "RIDGE", "components", "statistics_channels", "slot_densities",
    "ratios", "statistics", "control", "solve_alpha", "update_points", "check_supported",
]

#: Continuous light slots (area triangles, sphere lights, the environment) that get
#: a weight each; a scene with more has one weight for all of them.
MAX_SEPARATE_LIGHTS = 7
#: Area-triangle and sphere-light slots :func:`slot_densities` tests every direction against.
MAX_LIGHTS = 64
#: Samples per pixel taken with alpha = 0 before the first solve.
FIRST_UPDATE = 4
# Ridge on A, relative to its trace: alpha from a few samples is noisy, and a noisy
# alpha adds variance; shrinking it towards 0 (balance) halved the relMSE of 16-spp
# veach-mis renders against 1e-4 (0.030 against 0.071; 64 spp: 0.0057 against
# 0.0087), with 0.03 to 0.1 alike (experiments/results/estimators.md).
RIDGE = 0.05
# Environment samplers whose sampling density is the density environment_pdf gives.
_ENVIRONMENT_DENSITIES = ("uniform", "importance")


def _continuous_slots(table) -> int:
    return table.n_area + table.n_sphere + table.n_environment


def _has_delta(table) -> bool:
    return table.size > _continuous_slots(table)


def _groups(table) -> int:
    """Weights for the continuous lights: one per slot, or one for all of them."""
    c = _continuous_slots(table)
    return c if c <= MAX_SEPARATE_LIGHTS else min(c, 1)


def components(table) -> int:
    """K, the techniques that get a weight alpha (static): the continuous lights
    (:data:`MAX_SEPARATE_LIGHTS`), the delta lights together if any, and the BSDF."""
    if table is None or not table.size:
        return 0
    return _groups(table) + int(_has_delta(table)) + 1


def statistics_channels(k: int) -> int:
    """Film channels of the statistics for K techniques: A's upper triangle, then b (K x RGB)."""
    return k * (k + 1) // 2 + 3 * k


def slot_densities(scene, spec, x, direction) -> jax.Array:
    """NEE's density (n, C) per steradian, for each continuous light slot (area
    triangles, sphere lights, the environment, in slot order), of one light sample
    leaving points `x` (n, 3) in unit `direction` (n, 3), whatever the direction
    hits: every area triangle it crosses in front of x, every sphere light whose cone
    holds it, the environment; each times its selection probability at x."""
    table, emitters = scene.lights, scene.emitters
    n = x.shape[0]
    pmf = table.pmf
    columns = []
    if table.n_area:
        v = scene.geometry.vertices[table.index[: table.n_area]]  # (A, 3, 3)
        e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
        normal = jnp.cross(e1, e2)  # |normal| = 2 area
        # Moller-Trumbore against every slot, (n, A).
        pv = jnp.cross(direction[:, None, :], e2[None])
        det = dot(pv, e1[None])
        inv = 1.0 / jnp.where(det != 0, det, 1.0)
        tv = x[:, None, :] - v[None, :, 0]
        u = dot(tv, pv) * inv
        qv = jnp.cross(tv, e1[None])
        w = dot(direction[:, None, :], qv) * inv
        t = dot(qv, e2[None]) * inv
        hit = (det != 0) & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
        # Solid angle per area: t^2 / |cos| over the area, |cos| = |n . d| / |n|.
        cos_area = jnp.abs(dot(normal[None], direction[:, None, :])) * 0.5
        per_slot = jnp.where(hit & (cos_area > 0), t * t / jnp.where(cos_area > 0, cos_area, 1.0), 0.0)
        columns.append(per_slot * pmf[None, : table.n_area])
    if table.n_sphere:
        start = table.size - table.n_environment - table.n_sphere
        rows = table.index[start : start + table.n_sphere]
        for k in range(table.n_sphere):
            center = jnp.broadcast_to(emitters.sphere_center[rows[k]], x.shape)
            radius = jnp.broadcast_to(emitters.sphere_radius[rows[k]], (n,))
            columns.append((pmf[start + k] * sphere_cone_pdf(x, center, radius, direction))[:, None])
    if table.n_environment:
        env = table.environment_pmf() * environment_pdf(emitters, table.environment_strategy, direction)
        columns.append(env[:, None])
    if not columns:
        return jnp.zeros((n, 0), jnp.float32)
    density = jnp.concatenate(columns, axis=1)
    return jax.lax.stop_gradient(density * selection_scale(table, emitters, x)[:, None])


def _continuous_pmf(table):
    """(C,) selection probabilities of the continuous slots, in slot order."""
    start = table.size - table.n_environment - table.n_sphere
    return jnp.concatenate([table.pmf[: table.n_area], table.pmf[start:]])


def continuous_column(table, sample) -> jax.Array:
    """The column of :func:`slot_densities` (n,) int32 of the continuous light a
    light sample chose (0 for a delta light's sample)."""
    column = jnp.zeros(sample.index.shape, jnp.int32)
    if table.n_area:
        n = table.area_slot_of_triangle.shape[0]
        area = table.area_slot_of_triangle[jnp.clip(sample.index, 0, n - 1)]
        column = jnp.where(sample.is_area, area, column)
    if table.n_sphere:
        start = table.size - table.n_environment - table.n_sphere
        rows = table.index[start : start + table.n_sphere]
        sphere = table.n_area + jnp.argmax(rows[None] == sample.index[:, None], axis=1).astype(jnp.int32)
        column = jnp.where(sample.is_sphere, sphere, column)
    if table.n_environment:
        column = jnp.where(sample.is_env, _continuous_slots(table) - 1, column)
    return column


def ratios(scene, spec, x, densities, p_bsdf, kind: str, valid, own=None, failed=None, column=None) -> jax.Array:
    """``r`` (n, K) of one sample: ``r_k = g_k / D`` with ``D =
    N p_n + p_b``, ``p_n`` the sum of `densities` ((n, C), :func:`slot_densities`
    at the sample's direction), and ``g_k`` technique k's density normalised to
    integrate to one (a light group's densities over its selection probability).

    `kind` is ``"light"`` (a light sample; `valid` (n,) marks a continuous light's
    sample with a density, `failed` one without (a point of an area light seen
    edge-on: the light's own triangle from a point on it), at `column`; the others
    are delta lights), or ``"bsdf"`` (the BSDF sample; `valid` marks a non-delta,
    non-failed one).  A point mass's ratio is its mass over itself: ``1 / (N
    M_delta)`` (``M_delta`` the probability of choosing a delta light at x) for a
    delta light, ``1 / (N M_group)`` for a failed sample of a group's light, 1 for
    a delta or failed BSDF sample.  `own` (n,): a light
    sample's own density (selection included), a floor for ``p_n``: a direction on
    the rim of a sphere light's cone can fail the recomputed cone test by a
    rounding, and ``D`` without it would make ``r_b`` near 1."""
    table = scene.lights
    count = spec.nee_samples
    groups = _groups(table)
    p_n = jnp.sum(densities, axis=1)
    p_n = p_n if own is None else jnp.maximum(p_n, own)
    denominator = count * p_n + p_bsdf
    ok = valid & (denominator > 0)
    safe = jnp.where(ok, denominator, 1.0)
    scale = selection_scale(table, scene.emitters, x)
    pmf = _continuous_pmf(table)[None] * scale[:, None]  # (n, C)
    if groups == densities.shape[1]:
        mass, group_density = pmf, densities
    else:
        mass, group_density = jnp.sum(pmf, axis=1, keepdims=True), jnp.sum(densities, axis=1, keepdims=True)
    inv_mass = 1.0 / jnp.where(mass > 0, mass, 1.0)
    r_lights = jnp.where(ok[:, None], group_density * inv_mass / safe[:, None], 0.0)
    if failed is not None:
        group = column if groups == densities.shape[1] else jnp.zeros_like(column)
        at = jax.nn.one_hot(group, groups, dtype=r_lights.dtype) * (inv_mass / count)
        r_lights = jnp.where(failed[:, None], at, r_lights)
    parts = [r_lights]
    if _has_delta(table):
        m_delta = 1.0 - jnp.sum(pmf, axis=1)
        point = 1.0 / (count * jnp.where(m_delta > 0, m_delta, 1.0))
        is_delta_light = ~valid & (m_delta > 0)
        if failed is not None:
            is_delta_light = is_delta_light & ~failed
        parts.append(jnp.where(is_delta_light if kind == "light" else False, point, 0.0)[:, None])
    r_b = jnp.where(ok, p_bsdf / safe, 0.0 if kind == "light" else 1.0)
    parts.append(r_b[:, None])
    return jnp.concatenate(parts, axis=1)


def statistics(r, contribution, moments: bool = True) -> jax.Array:
    """One sample's statistics (n, statistics_channels(K)): the upper triangle of
    ``r r^T``, then ``c r`` (K x RGB); `r` (n, K), `contribution` (n, 3) the sample's
    balance-weighted c (zeros when it is not known yet).  ``moments=False``: zeros
    in place of ``r r^T`` (the BSDF sample's c arrives a segment after its r)."""
    k = r.shape[1]
    i, j = np.triu_indices(k)
    a = r[:, i] * r[:, j] if moments else jnp.zeros((r.shape[0], len(i)), r.dtype)
    return jnp.concatenate([a, (contribution[:, None, :] * r[:, :, None]).reshape(r.shape[0], 3 * k)], axis=-1)


def control(alpha, r) -> jax.Array:
    """``alpha . r`` (n, 3) with alpha (n, K, 3) and r (n, K)."""
    return jnp.sum(alpha * r[:, :, None], axis=1)


def solve_alpha(sums: np.ndarray, spp: int, k: int, ridge: float = RIDGE) -> np.ndarray:
    """The optimal alpha (P, K, 3) float32 (per pixel, technique, channel) from the
    statistics' sums (P, statistics_channels(K)) over `spp` samples per pixel:
    ``(A + ridge tr(A) I) alpha = b`` per channel (0 where A is 0)."""
    s = np.asarray(sums, np.float64) / max(spp, 1)
    p = s.shape[0]
    i, j = np.triu_indices(k)
    a = np.zeros((p, k, k))
    a[:, i, j] = s[:, : len(i)]
    a[:, j, i] = s[:, : len(i)]
    b = s[:, len(i) :].reshape(p, k, 3)
    trace = np.trace(a, axis1=1, axis2=2)
    a = a + (ridge * trace + 1e-30)[:, None, None] * np.eye(k)
    alpha = np.linalg.solve(a, b)
    return np.where(trace[:, None, None] > 0, alpha, 0.0).astype(np.float32)


def update_points(spp: int) -> list[int]:
    """Samples per pixel after which alpha is solved again: 4, 8, 16, ... below `spp`."""
    points, k = [], FIRST_UPDATE
    while k < spp:
        points.append(k)
        k *= 2
    return points


def check_supported(table, camera_spec) -> str | None:
    """Why ``mis: optimal`` cannot run on this scene (a one-line reason), or None."""
    if camera_spec.filter_method == "splat":
        return "needs an importance-sampled film (film.filter_method: importance), not splat"
    if table is None:
        return None
    if table.n_area_disks:
        return "does not support analytic-disk area lights (model the disk as a mesh)"
    if table.n_area + table.n_sphere > MAX_LIGHTS:
        return (
            f"tests every direction against each area triangle and sphere light, at most {MAX_LIGHTS}; "
            f"this scene has {table.n_area + table.n_sphere}"
        )
    if table.n_environment and table.environment_strategy not in _ENVIRONMENT_DENSITIES:
        return (
            f"needs env_sampling uniform, importance or compensated (this scene's samples a "
            f"{table.environment_strategy} sky, whose density is not the one its MIS weight uses)"
        )
    return None
