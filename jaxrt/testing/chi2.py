"""Chi-square goodness-of-fit test of a sampling routine against its pdf.

In the spirit of ``mitsuba.chi2``: draw N samples, bin them into a ``res_x x res_y``
histogram over a 2D parametrisation of the domain, integrate the pdf over every cell
(composite Simpson on a sub-grid, times the parametrisation's Jacobian) to get the
expected counts, pool cells whose expected count is below 5, and compare with
Pearson's statistic.  A small p-value rejects the hypothesis "the sampler draws from
this pdf": either the sampler or the pdf is wrong.

A domain is a map from the parameter square [0, 1]^2 to the points the sampler
returns, its inverse (to bin samples) and its Jacobian (the area or solid-angle
element per unit parameter area).  Built in:

====================  =========================================  ==================
name                  parameters (x, y)                          Jacobian
====================  =========================================  ==================
``"square"``          the point itself                           1
``"disk"``            (phi / 2 pi, r^2) on the unit disc         pi
``"sphere"``          (phi / 2 pi, (cos(theta) + 1) / 2)         4 pi
``"hemisphere"``      (phi / 2 pi, cos(theta)), +z hemisphere    2 pi
====================  =========================================  ==================

All four are area-preserving up to the constant Jacobian, so equal cells carry equal
measure.  Any other domain is a :class:`Domain` built from the three functions, or a
star-shaped planar region from :func:`polar_domain`.  Cells are integrated accurately
only where the pdf is smooth inside them: give a pdf with a sharp edge (an n-gon, a
spherical cap) a domain whose cell boundaries follow that edge, otherwise the
integration error of the cut cells alone can fail the test.

Usage::

    result = chi2_test(square_to_cosine_hemisphere, square_to_cosine_hemisphere_pdf,
                       "hemisphere")
    assert result.passed(test_count=5), result.summary()
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import jax.numpy as jnp
import numpy as np
import scipy.stats

__all__ = [
    "Domain",
    "SQUARE",
    "DISK",
    "SPHERE",
    "HEMISPHERE",
    "as_domain",
    "polar_domain",
    "Chi2Result",
    "chi2_test",
    "pdf_integral",
    "pooled_chi2",
    "sidak_significance",
]

# Parameters computed in float32 from points on a domain's edge land a few ulps
# outside [0, 1]; these are still on the domain.
_PARAM_TOL = 1e-5


@dataclasses.dataclass(frozen=True)
class Domain:
    """A sampling domain given by a parametrisation of the unit square.

    **Fields:**

    - `name`: for messages.
    - `to_point`: (m, 2) parameters in [0, 1]^2 -> (m, d) points (what the sampler
      returns and the pdf accepts).
    - `from_point`: (m, d) points -> (m, 2) parameters; NaN or values outside [0, 1]
      for points not on the domain (they are counted as out-of-domain samples).
    - `jacobian`: (m, 2) parameters -> (m,) measure of the domain per unit parameter
      area at those parameters (area for planar domains, solid angle for spheres),
      so that the pdf integrates as ``sum pdf(to_point(x)) * jacobian(x) dx``.

    All three take and return ``jax.numpy`` (or numpy) arrays.
    """

    name: str
    to_point: Callable
    from_point: Callable
    jacobian: Callable


def _constant(value: float) -> Callable:
    return lambda x: jnp.full(x.shape[:-1], value, dtype=jnp.float32)


def _azimuth01(x, y):
    """atan2(y, x) / (2 pi) wrapped to [0, 1)."""
    return jnp.mod(jnp.arctan2(y, x) * (0.5 / math.pi), 1.0)


def _square_from_point(p):
    return jnp.asarray(p)[..., :2]


def _disk_to_point(x):
    r = jnp.sqrt(jnp.maximum(x[..., 1], 0))
    phi = (2 * math.pi) * x[..., 0]
    return jnp.stack([r * jnp.cos(phi), r * jnp.sin(phi)], axis=-1)


def _disk_from_point(p):
    p = jnp.asarray(p)
    return jnp.stack([_azimuth01(p[..., 0], p[..., 1]), p[..., 0] ** 2 + p[..., 1] ** 2], axis=-1)


def _sphere_point(phi01, z):
    r = jnp.sqrt(jnp.maximum(1 - z * z, 0))
    phi = (2 * math.pi) * phi01
    return jnp.stack([r * jnp.cos(phi), r * jnp.sin(phi), z], axis=-1)


def _unit_or_nan(p, x):
    """`x` where `p` is a unit vector, NaN elsewhere: a sampler returning non-unit
    directions must fail rather than be binned by its z alone."""
    norm = jnp.sqrt(jnp.sum(p * p, axis=-1))
    return jnp.where((jnp.abs(norm - 1) < 1e-3)[..., None], x, jnp.nan)


def _sphere_from_point(p):
    p = jnp.asarray(p)
    x = jnp.stack([_azimuth01(p[..., 0], p[..., 1]), (p[..., 2] + 1) * 0.5], axis=-1)
    return _unit_or_nan(p, x)


def _hemisphere_from_point(p):
    p = jnp.asarray(p)
    x = jnp.stack([_azimuth01(p[..., 0], p[..., 1]), p[..., 2]], axis=-1)
    return _unit_or_nan(p, x)


SQUARE = Domain("square", lambda x: x, _square_from_point, _constant(1.0))
DISK = Domain("disk", _disk_to_point, _disk_from_point, _constant(math.pi))
SPHERE = Domain(
    "sphere", lambda x: _sphere_point(x[..., 0], 2 * x[..., 1] - 1), _sphere_from_point, _constant(4 * math.pi)
)
HEMISPHERE = Domain(
    "hemisphere", lambda x: _sphere_point(x[..., 0], x[..., 1]), _hemisphere_from_point, _constant(2 * math.pi)
)
_BUILT_IN = {d.name: d for d in (SQUARE, DISK, SPHERE, HEMISPHERE)}


def polar_domain(name: str, radius: Callable) -> Domain:
    """The planar star-shaped region ``r <= radius(phi)`` around the origin.

    Parametrised by ``(phi / 2 pi, (r / radius(phi))^2)``: the cells' outer edge is
    the region's boundary, so a pdf that is smooth inside the region (a uniform n-gon)
    has no cell cut by its edge.  Area element ``pi radius(phi)^2 dx dy``.

    **Arguments:**

    - `name`: for messages.
    - `radius`: (m,) azimuth in radians, in [0, 2 pi) -> (m,) boundary distance > 0.

    **Returns:** the :class:`Domain`; points are (m, 2).
    """

    def to_point(x):
        phi = (2 * math.pi) * x[..., 0]
        r = jnp.sqrt(jnp.maximum(x[..., 1], 0)) * radius(phi)
        return jnp.stack([r * jnp.cos(phi), r * jnp.sin(phi)], axis=-1)

    def from_point(p):
        p = jnp.asarray(p)
        x = _azimuth01(p[..., 0], p[..., 1])
        boundary = radius((2 * math.pi) * x)
        return jnp.stack([x, (p[..., 0] ** 2 + p[..., 1] ** 2) / boundary**2], axis=-1)

    def jacobian(x):
        return math.pi * radius((2 * math.pi) * x[..., 0]) ** 2

    return Domain(name, to_point, from_point, jacobian)


def as_domain(domain: str | Domain) -> Domain:
    """A :class:`Domain` from one of the built-in names or a :class:`Domain` itself."""
    if isinstance(domain, Domain):
        return domain
    try:
        return _BUILT_IN[domain]
    except KeyError:
        raise ValueError(f"unknown domain {domain!r}; expected one of {sorted(_BUILT_IN)} or a Domain") from None


def _as_res(res: int | tuple[int, int]) -> tuple[int, int]:
    res_x, res_y = (res, res) if isinstance(res, int) else res
    if res_x < 1 or res_y < 1:
        raise ValueError(f"res must be positive, got {res}")
    return int(res_x), int(res_y)


def _simpson_weights(cells: int, ires: int) -> np.ndarray:
    """(cells, cells * ires + 1) weights of composite Simpson per cell on [0, 1]."""
    h = 1.0 / (cells * ires)
    local = np.ones(ires + 1)
    local[1:-1:2] = 4.0
    local[2:-1:2] = 2.0
    w = np.zeros((cells, cells * ires + 1))
    for i in range(cells):
        w[i, i * ires : (i + 1) * ires + 1] = local * (h / 3.0)
    return w


def _cell_integrals(pdf: Callable, domain: Domain, res: tuple[int, int], ires: int) -> np.ndarray:
    """(res_y, res_x) integral of the pdf over every cell, in float64."""
    if ires < 2 or ires % 2:
        raise ValueError(f"ires (Simpson sub-intervals per cell) must be even and >= 2, got {ires}")
    res_x, res_y = res
    nodes_x = np.linspace(0.0, 1.0, res_x * ires + 1)
    nodes_y = np.linspace(0.0, 1.0, res_y * ires + 1)
    gx, gy = np.meshgrid(nodes_x, nodes_y)
    params = jnp.asarray(np.stack([gx.ravel(), gy.ravel()], axis=-1), dtype=jnp.float32)
    density = np.asarray(pdf(domain.to_point(params)), dtype=np.float64)
    jacobian = np.asarray(domain.jacobian(params), dtype=np.float64)
    # A (m, 1) pdf would broadcast against the (m,) Jacobian into an (m, m) array.
    if density.shape != (params.shape[0],) or jacobian.shape != (params.shape[0],):
        raise ValueError(
            f"pdf and jacobian must return ({params.shape[0]},) for {params.shape[0]} points, "
            f"got {density.shape} and {jacobian.shape}"
        )
    f = (density * jacobian).reshape(gy.shape)
    if not np.all(np.isfinite(f)):
        raise ValueError(f"pdf is not finite everywhere on the {domain.name} domain")
    return _simpson_weights(res_y, ires) @ f @ _simpson_weights(res_x, ires).T


def pdf_integral(
    pdf: Callable, domain: str | Domain, *, res: int | tuple[int, int] = 64, ires: int = 8
) -> float:
    """Integral of `pdf` over `domain` (1 for a normalised density).

    **Arguments:**

    - `pdf`: (m, d) points -> (m,) density with respect to the domain's measure.
    - `domain`: a built-in name or a :class:`Domain`.
    - `res`, `ires`: cells per axis and (even) Simpson sub-intervals per cell.

    **Returns:** the integral, as a Python float.
    """
    return float(_cell_integrals(pdf, as_domain(domain), _as_res(res), ires).sum())


def pooled_chi2(
    observed: np.ndarray, expected: np.ndarray, min_expected: float = 5.0
) -> tuple[float, int, int, int]:
    """Pearson's statistic with low-expectation cells pooled, as Mitsuba does.

    Cells are visited in order of increasing expected count; those below
    `min_expected` are accumulated into a pool that becomes one cell each time its
    expected count reaches `min_expected`.  A remainder too small to stand alone joins
    the last pool (or, if there is none, the smallest regular cell), so every sample
    is counted.  Cells with expected and observed counts both 0 carry no information
    and are dropped; samples in a cell of expected count 0 make the statistic inf.

    **Arguments:**

    - `observed`, `expected`: counts of the same shape (any).
    - `min_expected`: pooling threshold.

    **Returns:** ``(statistic, dof, pooled_in, pooled_out)``: the statistic, its
    degrees of freedom (cells after pooling - 1), how many cells were pooled and into
    how many.
    """
    obs = np.asarray(observed, dtype=np.float64).ravel()
    exp = np.asarray(expected, dtype=np.float64).ravel()
    if obs.shape != exp.shape:
        raise ValueError(f"observed {obs.shape} and expected {exp.shape} differ in size")
    if np.any((exp <= 0) & (obs > 0)):
        return math.inf, max(int(np.count_nonzero(exp > 0)) - 1, 0), 0, 0
    keep = exp > 0
    obs, exp = obs[keep], exp[keep]
    order = np.argsort(exp, kind="stable")
    obs, exp = obs[order], exp[order]

    cells_obs: list[float] = []
    cells_exp: list[float] = []
    pool_obs = pool_exp = 0.0
    pooled_in = pooled_out = 0
    low = int(np.searchsorted(exp, min_expected, side="left"))
    for o, e in zip(obs[:low], exp[:low]):
        pool_obs += o
        pool_exp += e
        pooled_in += 1
        if pool_exp >= min_expected:
            cells_obs.append(pool_obs)
            cells_exp.append(pool_exp)
            pool_obs = pool_exp = 0.0
            pooled_out += 1
    cells_obs.extend(obs[low:])
    cells_exp.extend(exp[low:])
    if pool_exp > 0:
        # Index pooled_out - 1 is the last pool; 0 is the smallest regular cell.
        target = pooled_out - 1 if pooled_out > 0 else 0
        if cells_exp:
            cells_obs[target] += pool_obs
            cells_exp[target] += pool_exp
        else:
            cells_obs.append(pool_obs)
            cells_exp.append(pool_exp)
            pooled_out += 1
    o = np.asarray(cells_obs)
    e = np.asarray(cells_exp)
    statistic = float(np.sum((o - e) ** 2 / e)) if e.size else 0.0
    return statistic, max(e.size - 1, 0), pooled_in, pooled_out


def sidak_significance(significance_level: float = 0.01, test_count: int = 1) -> float:
    """Per-test threshold so that `test_count` independent tests together reject a
    correct sampler with probability `significance_level` (Sidak correction):
    ``1 - (1 - significance_level) ** (1 / test_count)``."""
    if not 0.0 < significance_level < 1.0:
        raise ValueError(f"significance_level must be in (0, 1), got {significance_level}")
    if test_count < 1:
        raise ValueError(f"test_count must be >= 1, got {test_count}")
    return 1.0 - (1.0 - significance_level) ** (1.0 / test_count)


@dataclasses.dataclass(frozen=True)
class Chi2Result:
    """Outcome of :func:`chi2_test`.

    **Fields:**

    - `p_value`: probability of a statistic at least this large if the sampler drew
      from the pdf; 0 when samples fell off the domain or into cells of zero
      expected count (those reject outright, as in Mitsuba).
    - `statistic`, `dof`: Pearson's statistic after pooling and its degrees of freedom.
    - `pdf_integral`: integral of the pdf over the whole domain (must be ~1).
    - `observed`: (res_y, res_x) int64 sample counts (rows are the parameter y).
    - `expected`: (res_y, res_x) float64 expected counts.
    - `sample_count`, `out_of_domain`: samples drawn and those not on the domain.
    - `pooled_in`, `pooled_out`: low-expectation cells pooled, and into how many cells.
    - `domain`: the domain's name.
    """

    p_value: float
    statistic: float
    dof: int
    pdf_integral: float
    observed: np.ndarray
    expected: np.ndarray
    sample_count: int
    out_of_domain: int
    pooled_in: int
    pooled_out: int
    domain: str

    def passed(
        self, significance_level: float = 0.01, test_count: int = 1, integral_tolerance: float = 1e-3
    ) -> bool:
        """Whether the sampler is accepted.

        Accepted when ``p_value`` exceeds the Sidak-corrected threshold
        :func:`sidak_significance` (``significance_level`` for the whole family of
        `test_count` tests run together, 0.01 by convention), the pdf integrates to 1
        within `integral_tolerance`, and there is at least one degree of freedom.
        Pass the number of chi-square tests in the module (or family) as `test_count`.
        """
        threshold = sidak_significance(significance_level, test_count)
        return (
            self.dof >= 1
            and abs(self.pdf_integral - 1.0) <= integral_tolerance
            and self.p_value > threshold
        )

    def summary(self) -> str:
        """One line for an assertion message."""
        return (
            f"chi2 on {self.domain}: p={self.p_value:.3g} statistic={self.statistic:.1f} dof={self.dof} "
            f"pdf_integral={self.pdf_integral:.6f} samples={self.sample_count} "
            f"out_of_domain={self.out_of_domain} pooled {self.pooled_in} -> {self.pooled_out} cells"
        )


def chi2_test(
    sample: Callable,
    pdf: Callable,
    domain: str | Domain,
    *,
    sample_count: int = 1_000_000,
    res: int | tuple[int, int] = 32,
    ires: int = 8,
    sample_dim: int = 2,
    seed: int = 0,
    min_expected: float = 5.0,
) -> Chi2Result:
    """Chi-square test of `sample` against `pdf` on `domain`.

    Decide with :meth:`Chi2Result.passed`: at significance level 0.01 for a single
    test, and with the Sidak correction (``passed(test_count=k)``) when k tests run
    together, so that a correct suite fails with probability 0.01 overall.  The test
    is deterministic for a given `seed`.

    **Arguments:**

    - `sample`: (n, sample_dim) float32 uniforms in [0, 1) -> (n, d) points (jit it).
    - `pdf`: (m, d) points -> (m,) density w.r.t. the domain's measure (area or solid
      angle); evaluated on ``(res_x * ires + 1) * (res_y * ires + 1)`` points at once.
    - `domain`: ``"square"``, ``"disk"``, ``"sphere"``, ``"hemisphere"`` or a
      :class:`Domain`.
    - `sample_count`: samples drawn, in one batch.
    - `res`: histogram cells per axis, an int or ``(res_x, res_y)``.
    - `ires`: Simpson sub-intervals per cell and axis (even).
    - `sample_dim`: width of `u` (more than 2 for samplers that also pick a component).
    - `seed`: seed of the numpy generator drawing `u`.
    - `min_expected`: cells expecting fewer samples are pooled (see :func:`pooled_chi2`).

    **Returns:** a :class:`Chi2Result`.
    """
    domain = as_domain(domain)
    res_x, res_y = _as_res(res)
    rng = np.random.default_rng(seed)
    u = jnp.asarray(rng.random((sample_count, sample_dim), dtype=np.float32))
    points = sample(u)
    params = np.asarray(domain.from_point(points), dtype=np.float64).reshape(sample_count, 2)

    on_domain = np.all(np.isfinite(params) & (params >= -_PARAM_TOL) & (params <= 1 + _PARAM_TOL), axis=-1)
    out_of_domain = int(sample_count - np.count_nonzero(on_domain))
    ix = np.clip(np.floor(params[on_domain, 0] * res_x), 0, res_x - 1).astype(np.int64)
    iy = np.clip(np.floor(params[on_domain, 1] * res_y), 0, res_y - 1).astype(np.int64)
    observed = np.bincount(iy * res_x + ix, minlength=res_x * res_y).reshape(res_y, res_x)

    cell_mass = _cell_integrals(pdf, domain, (res_x, res_y), ires)
    expected = sample_count * cell_mass
    statistic, dof, pooled_in, pooled_out = pooled_chi2(observed, expected, min_expected)
    if out_of_domain > 0 or not math.isfinite(statistic) or dof < 1:
        p_value = 0.0
    else:
        p_value = float(scipy.stats.chi2.sf(statistic, dof))
    return Chi2Result(
        p_value=p_value,
        statistic=statistic,
        dof=dof,
        pdf_integral=float(cell_mass.sum()),
        observed=observed,
        expected=expected,
        sample_count=sample_count,
        out_of_domain=out_of_domain,
        pooled_in=pooled_in,
        pooled_out=pooled_out,
        domain=domain.name,
    )
