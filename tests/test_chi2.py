"""The chi-square harness itself: it rejects wrong samplers and pdfs decisively, accepts
right ones (also when cells must be pooled or the domain is custom), and its pieces
(pooling, Sidak threshold, integration) compute what they claim."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

from jaxrt.sampling import warp
from jaxrt.testing import (
    DISK,
    HEMISPHERE,
    SPHERE,
    SQUARE,
    Domain,
    chi2_test,
    pdf_integral,
    pooled_chi2,
    sidak_significance,
)

# Chi-square tests in this module that a correct sampler must pass (Sidak correction).
CHI2_PASS_COUNT = 3
SMALL = dict(sample_count=200_000, res=16)  # enough to reject gross errors quickly


pytestmark = pytest.mark.usefixtures("strict_promotion")


@pytest.fixture(scope="module")
def jitted():
    names = [
        "square_to_uniform_disk_concentric",
        "square_to_uniform_disk_concentric_pdf",
        "square_to_cosine_hemisphere",
        "square_to_uniform_hemisphere_pdf",
        "square_to_uniform_sphere",
        "square_to_uniform_sphere_pdf",
    ]
    fns = {name: jax.jit(getattr(warp, name)) for name in names}
    fns["naive_polar_disk"] = jax.jit(naive_polar_disk)
    fns["sqrtless_ngon"] = jax.jit(lambda u: warp.square_to_uniform_ngon(jnp.stack([u[:, 0] ** 2, u[:, 1]], -1), 6))
    fns["ngon_pdf"] = jax.jit(lambda p: warp.square_to_uniform_ngon_pdf(p, 6))
    return fns


def naive_polar_disk(u):
    """The classic mistake: r = u0 instead of sqrt(u0) crowds samples at the centre."""
    phi = (2 * math.pi) * u[:, 1]
    return jnp.stack([u[:, 0] * jnp.cos(phi), u[:, 0] * jnp.sin(phi)], axis=-1)


# ------------------------------------------------------------------ it can fail


def test_uniform_pdf_for_the_cosine_sampler_is_rejected(jitted):
    result = chi2_test(jitted["square_to_cosine_hemisphere"], jitted["square_to_uniform_hemisphere_pdf"], "hemisphere")
    assert result.pdf_integral == pytest.approx(1.0, abs=1e-4)  # a normalised, merely wrong, pdf
    assert result.p_value < 1e-6, result.summary()
    assert not result.passed()


def test_naive_polar_disk_against_the_uniform_pdf_is_rejected(jitted):
    result = chi2_test(jitted["naive_polar_disk"], jitted["square_to_uniform_disk_concentric_pdf"], "disk")
    assert result.p_value < 1e-6, result.summary()
    assert not result.passed()


def test_ngon_without_the_sqrt_warp_is_rejected_on_a_coarse_histogram(jitted):
    result = chi2_test(jitted["sqrtless_ngon"], jitted["ngon_pdf"], "disk", **SMALL)
    # Rejected by the statistic itself, not by a sample in an empty cell.
    assert math.isfinite(result.statistic)
    assert result.p_value < 1e-6, result.summary()


def test_subtly_biased_sphere_sampler_is_rejected(jitted):
    # z = 1 - 2 u^1.02: a 2% exponent error, invisible to the eye, must not pass.
    biased = jax.jit(lambda u: warp.square_to_uniform_sphere(jnp.stack([u[:, 0], u[:, 1] ** 1.02], -1)))
    result = chi2_test(biased, jitted["square_to_uniform_sphere_pdf"], "sphere")
    assert result.p_value < 1e-6, result.summary()


def test_samples_off_the_domain_reject_outright(jitted):
    # A full-sphere sampler tested on the hemisphere: half its samples are off the domain.
    result = chi2_test(jitted["square_to_uniform_sphere"], jitted["square_to_uniform_hemisphere_pdf"], "hemisphere", **SMALL)
    assert result.out_of_domain > 0
    assert result.p_value == 0.0


def test_non_unit_directions_are_off_the_sphere(jitted):
    scaled = jax.jit(lambda u: 1.1 * warp.square_to_uniform_sphere(u))
    result = chi2_test(scaled, jitted["square_to_uniform_sphere_pdf"], "sphere", **SMALL)
    assert result.out_of_domain == SMALL["sample_count"]
    assert result.p_value == 0.0


def test_samples_where_the_pdf_is_zero_reject_outright(jitted):
    # Claims all mass on the right half-disc (normalised to 1) while sampling the whole disc.
    half_disk_pdf = lambda p: (p[:, 0] > 0).astype(jnp.float32) * (2 / math.pi)  # noqa: E731
    result = chi2_test(jitted["square_to_uniform_disk_concentric"], half_disk_pdf, "disk", **SMALL)
    # The jump at x = 0 lies on a column of Simpson nodes (cos(pi/2) rounds below 0),
    # which costs the integral a few 1e-3; the rejection below does not depend on it.
    assert result.pdf_integral == pytest.approx(1.0, abs=5e-3)
    assert result.out_of_domain == 0
    assert result.p_value == 0.0


def test_unnormalised_pdf_fails_even_with_matching_shape(jitted):
    # Twice the right density: the shape matches, so only the normalisation check catches it.
    double = lambda p: 2 * jitted["square_to_uniform_sphere_pdf"](p)  # noqa: E731
    result = chi2_test(jitted["square_to_uniform_sphere"], double, "sphere", **SMALL)
    assert result.pdf_integral == pytest.approx(2.0, abs=1e-4)
    assert not result.passed()


# ------------------------------------------------------------------ it can pass


def test_non_uniform_square_sampler_passes_against_its_pdf():
    # x = sqrt(u0) has density 2x; y = u1 is uniform.
    sample = jax.jit(lambda u: jnp.stack([jnp.sqrt(u[:, 0]), u[:, 1]], -1))
    pdf = lambda p: 2 * p[:, 0]  # noqa: E731
    result = chi2_test(sample, pdf, "square")
    assert result.passed(test_count=CHI2_PASS_COUNT), result.summary()


def test_cells_with_few_expected_samples_are_pooled_and_still_pass(jitted):
    # 4000 samples over 32 x 32 cells: ~4 per cell, below the threshold of 5.
    result = chi2_test(
        jitted["square_to_uniform_disk_concentric"], jitted["square_to_uniform_disk_concentric_pdf"], "disk",
        sample_count=4000,
    )
    assert result.pooled_in == 32 * 32
    assert 0 < result.pooled_out < 32 * 32
    assert result.dof == result.pooled_out - 1
    assert result.passed(test_count=CHI2_PASS_COUNT), result.summary()


def test_custom_domain_with_a_jacobian_passes():
    # The rectangle [0, 2] x [0, 1]: twice the parameter area, so Jacobian 2.
    rectangle = Domain(
        "rectangle",
        to_point=lambda x: x * jnp.asarray([[2.0, 1.0]], jnp.float32),
        from_point=lambda p: p * jnp.asarray([[0.5, 1.0]], jnp.float32),
        jacobian=lambda x: jnp.full(x.shape[:-1], 2.0, jnp.float32),
    )
    sample = jax.jit(lambda u: u * jnp.asarray([[2.0, 1.0]], jnp.float32))
    uniform = lambda p: jnp.full(p.shape[:-1], 0.5, jnp.float32)  # noqa: E731
    result = chi2_test(sample, uniform, rectangle, res=(40, 20))
    assert result.observed.shape == (20, 40)
    assert result.passed(test_count=CHI2_PASS_COUNT), result.summary()
    # Forgetting the Jacobian in the pdf (density 1 per unit area) doubles the integral.
    assert pdf_integral(lambda p: jnp.ones(p.shape[:-1], jnp.float32), rectangle) == pytest.approx(2.0)


def test_result_histograms_count_every_sample(jitted):
    result = chi2_test(jitted["square_to_uniform_sphere"], jitted["square_to_uniform_sphere_pdf"], "sphere", **SMALL)
    assert result.observed.shape == result.expected.shape == (16, 16)
    assert int(result.observed.sum()) == SMALL["sample_count"]
    assert result.expected.sum() == pytest.approx(SMALL["sample_count"], rel=1e-5)


def test_result_is_deterministic_for_a_seed(jitted):
    args = (jitted["square_to_uniform_sphere"], jitted["square_to_uniform_sphere_pdf"], "sphere")
    a, b = chi2_test(*args, **SMALL), chi2_test(*args, **SMALL)
    c = chi2_test(*args, **SMALL, seed=1)
    assert a.statistic == b.statistic
    assert a.statistic != c.statistic


# ------------------------------------------------------------------ pieces


@pytest.mark.parametrize(
    "domain, measure", [(SQUARE, 1.0), (DISK, math.pi), (SPHERE, 4 * math.pi), (HEMISPHERE, 2 * math.pi)]
)
def test_builtin_domains_have_their_measure(domain, measure):
    ones = lambda p: jnp.ones(p.shape[:-1], jnp.float32)  # noqa: E731
    assert pdf_integral(ones, domain) == pytest.approx(measure, rel=1e-6)


def test_pdf_integral_of_smooth_functions_matches_closed_forms():
    # int_H cos(theta) dw = pi; int_S z^2 dw = 4 pi / 3; int_disk r^2 dA = pi / 2.
    assert pdf_integral(lambda v: v[:, 2], "hemisphere") == pytest.approx(math.pi, rel=1e-6)
    assert pdf_integral(lambda v: v[:, 2] ** 2, "sphere") == pytest.approx(4 * math.pi / 3, rel=1e-6)
    assert pdf_integral(lambda p: p[:, 0] ** 2 + p[:, 1] ** 2, "disk") == pytest.approx(math.pi / 2, rel=1e-6)


@pytest.mark.parametrize("name", ["square", "disk", "sphere", "hemisphere"])
def test_builtin_domain_parametrisation_round_trips(name):
    from jaxrt.testing import as_domain

    domain = as_domain(name)
    x = jnp.asarray(np.random.default_rng(0).uniform(0.01, 0.99, (1000, 2)), jnp.float32)
    assert float(jnp.max(jnp.abs(domain.from_point(domain.to_point(x)) - x))) < 1e-5


def test_pooled_chi2_pools_low_cells_until_they_reach_the_threshold():
    # Sorted by expectation: (2, 3) and (4, 2) pool into (exp 6, obs 5); the rest stand.
    statistic, dof, pooled_in, pooled_out = pooled_chi2(np.array([3, 2, 10, 20]), np.array([2.0, 4.0, 10.0, 20.0]))
    assert statistic == pytest.approx(1 / 6)
    assert (dof, pooled_in, pooled_out) == (2, 2, 1)


def test_pooled_chi2_folds_a_small_remainder_into_the_smallest_cell():
    # (1, 0) and (1, 3) pool to exp 2 < 5, which joins the smallest regular cell (10, 9).
    statistic, dof, pooled_in, pooled_out = pooled_chi2(np.array([0, 3, 9, 10]), np.array([1.0, 1.0, 10.0, 10.0]))
    assert statistic == pytest.approx(0.0)
    assert (dof, pooled_in, pooled_out) == (1, 2, 0)


def test_pooled_chi2_matches_scipy_without_pooling():
    rng = np.random.default_rng(0)
    expected = rng.uniform(10, 100, 50)
    observed = rng.poisson(expected).astype(np.float64)
    expected *= observed.sum() / expected.sum()  # scipy requires equal totals
    statistic, dof, pooled_in, _ = pooled_chi2(observed, expected)
    reference = scipy.stats.chisquare(observed, expected)
    assert statistic == pytest.approx(reference.statistic)
    assert dof == 49 and pooled_in == 0


def test_pooled_chi2_is_infinite_for_samples_in_empty_cells_and_ignores_empty_pairs():
    assert pooled_chi2(np.array([1, 10, 10]), np.array([0.0, 10.0, 10.0]))[0] == math.inf
    assert pooled_chi2(np.array([0, 10, 10]), np.array([0.0, 10.0, 10.0]))[:2] == (0.0, 1)


def test_sidak_threshold_keeps_the_family_wise_error_rate():
    assert sidak_significance(0.01, 1) == pytest.approx(0.01)
    threshold = sidak_significance(0.01, 10)
    assert threshold < 0.01 / 9.9
    assert 1 - (1 - threshold) ** 10 == pytest.approx(0.01)


def test_pdf_of_the_wrong_shape_is_an_error():
    with pytest.raises(ValueError, match="must return"):
        pdf_integral(lambda p: jnp.ones((p.shape[0], 1), jnp.float32), "square")


def test_unknown_domain_name_is_an_error():
    with pytest.raises(ValueError, match="unknown domain"):
        chi2_test(lambda u: u, lambda p: jnp.ones(p.shape[:-1]), "torus")
