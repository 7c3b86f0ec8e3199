"""Discrete sampling by CDF inversion: choices follow the pmf (chi-square), zero weights
are never chosen, the reused remainder of u is uniform (KS), and the build rejects
weights it cannot normalise."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

from jaxrt.sampling.discrete import build_discrete, discrete_pmf, sample_discrete
from jaxrt.testing import sidak_significance

WEIGHTS = {
    "ramp": [1.0, 2.0, 3.0, 4.0],
    "geometric_2^-k": [2.0**-k for k in range(16)],  # spans 4.5 decades
    "very_skewed": [1e-6, 1.0, 1e4, 3e-3, 50.0],
    "zeros_inside_and_at_both_ends": [0.0, 3.0, 0.0, 0.0, 1.0, 0.5, 0.0, 0.0],
    "single": [7.0],
}
CHI2_TEST_COUNT = len(WEIGHTS)
KS_TEST_COUNT = len(WEIGHTS)
SAMPLE_COUNT = 1_000_000

sample = jax.jit(sample_discrete)
pmf_of = jax.jit(discrete_pmf)


pytestmark = pytest.mark.usefixtures("strict_promotion")


@pytest.fixture(scope="module")
def draws():
    """Every distribution sampled once with the same 10^6 uniforms."""
    u = jnp.asarray(np.random.default_rng(0).random(SAMPLE_COUNT, dtype=np.float32))
    out = {}
    for name, w in WEIGHTS.items():
        dist = build_discrete(np.asarray(w))
        index, pmf, u_reused = (np.asarray(x) for x in sample(dist, u))
        out[name] = (np.asarray(w, np.float64), dist, index, pmf, u_reused)
    return out


def pooled_chisquare(observed: np.ndarray, expected: np.ndarray) -> float:
    """p-value of scipy's chisquare after merging categories expecting fewer than 5."""
    small = expected < 5
    obs = np.append(observed[~small], observed[small].sum())
    exp = np.append(expected[~small], expected[small].sum())
    if exp[-1] < 5 and exp.size > 2:  # too small to stand alone: join the next smallest
        obs, exp = np.append(obs[:-2], obs[-2:].sum()), np.append(exp[:-2], exp[-2:].sum())
    keep = exp > 0
    if keep.sum() < 2:
        return 1.0
    # Recompute expected from the float64 pmf so the totals agree exactly.
    return float(scipy.stats.chisquare(obs[keep], exp[keep] * obs.sum() / exp[keep].sum()).pvalue)


@pytest.mark.parametrize("name", sorted(WEIGHTS))
def test_choice_frequencies_match_the_pmf(draws, name):
    w, _, index, _, _ = draws[name]
    observed = np.bincount(index, minlength=w.size).astype(np.float64)
    expected = SAMPLE_COUNT * w / w.sum()
    p = pooled_chisquare(observed[w > 0], expected[w > 0])
    assert p > sidak_significance(0.01, CHI2_TEST_COUNT), (name, p, observed, expected)


def test_chi2_rejects_a_wrong_pmf(draws):
    # Power check: the ramp's samples against a uniform pmf must fail.
    _, _, index, _, _ = draws["ramp"]
    observed = np.bincount(index, minlength=4).astype(np.float64)
    assert pooled_chisquare(observed, np.full(4, SAMPLE_COUNT / 4)) < 1e-6


@pytest.mark.parametrize("name", sorted(WEIGHTS))
def test_pmf_is_normalised_and_matches_the_weights(draws, name):
    w, dist, index, pmf, _ = draws[name]
    np.testing.assert_allclose(float(jnp.sum(dist.pmf)), 1.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(dist.pmf), w / w.sum(), rtol=1e-6, atol=1e-12)
    cdf = np.asarray(dist.cdf)
    assert cdf[-1] == 1.0 and np.all(np.diff(cdf) >= 0)
    # The returned pmf is the chosen entry's, and discrete_pmf agrees with it.
    np.testing.assert_array_equal(pmf, np.asarray(dist.pmf)[index])
    np.testing.assert_array_equal(np.asarray(pmf_of(dist, jnp.asarray(index))), pmf)


def test_zero_weight_entries_are_never_sampled_even_at_the_ends_of_u():
    w = np.asarray(WEIGHTS["zeros_inside_and_at_both_ends"])
    dist = build_discrete(w)
    edges = np.asarray([0.0, 1e-30, np.nextafter(np.float32(1), np.float32(0)), 1.0], np.float32)
    # Every float32 CDF boundary and its neighbours on both sides.
    cdf = np.asarray(dist.cdf)
    around = np.concatenate([np.nextafter(cdf, 0), cdf, np.nextafter(cdf, 1)]).astype(np.float32)
    u = jnp.asarray(np.clip(np.concatenate([edges, around]), 0, 1))
    index, pmf, u_reused = (np.asarray(x) for x in sample(dist, u))
    assert np.all(w[index] > 0), index[w[index] == 0]
    assert np.all(pmf > 0)
    assert np.all((u_reused >= 0) & (u_reused < 1))
    assert index[0] == 1 and index[3] == 5  # u = 0 -> first positive, u = 1 -> last positive


def test_zero_weight_entries_are_never_sampled_in_bulk(draws):
    w, _, index, _, _ = draws["zeros_inside_and_at_both_ends"]
    assert np.all(np.bincount(index, minlength=w.size)[w == 0] == 0)


def test_discrete_pmf_is_zero_outside_the_table():
    dist = build_discrete(np.asarray([1.0, 0.0, 3.0]))
    pmf = np.asarray(pmf_of(dist, jnp.asarray([-1, 0, 1, 2, 3], jnp.int32)))
    np.testing.assert_allclose(pmf, [0, 0.25, 0, 0.75, 0])


@pytest.mark.parametrize("name", sorted(WEIGHTS))
def test_reused_u_is_uniform_given_the_choice(draws, name):
    # KS on the most probable entry (conditional uniformity) and on all samples.
    w, _, index, _, u_reused = draws[name]
    assert np.all((u_reused >= 0) & (u_reused < 1))
    top = u_reused[index == np.argmax(w)]
    threshold = sidak_significance(0.01, 2 * KS_TEST_COUNT)
    assert scipy.stats.kstest(top, "uniform").pvalue > threshold
    assert scipy.stats.kstest(u_reused[:200_000], "uniform").pvalue > threshold


def test_reused_u_is_independent_of_the_choice(draws):
    # Contingency of (entry, quartile of u_reused) for the ramp: no association.
    _, _, index, _, u_reused = draws["ramp"]
    table = np.zeros((4, 4))
    np.add.at(table, (index, np.minimum((u_reused * 4).astype(int), 3)), 1)
    assert scipy.stats.chi2_contingency(table).pvalue > 0.001


@pytest.mark.parametrize(
    "weights, message",
    [
        ([0.0, 0.0, 0.0], "all 3 weights are zero"),
        ([], "non-empty"),
        ([[1.0, 2.0]], "1D"),
        ([1.0, -0.5], "non-negative"),
        ([1.0, np.nan], "finite"),
        ([1.0, np.inf], "finite"),
    ],
)
def test_build_rejects_weights_it_cannot_normalise(weights, message):
    with pytest.raises(ValueError, match=message):
        build_discrete(np.asarray(weights, np.float64))


def test_sampling_is_jittable_and_gradients_of_u_reused_are_finite():
    dist = build_discrete(np.asarray([0.0, 1.0, 0.0, 2.0]))
    u = jnp.asarray([0.0, 0.2, 0.5, 0.9, 1.0], jnp.float32)
    grad = jax.jit(jax.grad(lambda u: jnp.sum(sample_discrete(dist, u)[2])))(u)
    assert np.all(np.isfinite(np.asarray(grad)))
    # Away from the clamp at 1, d u_reused / du = 1 / pmf of the chosen entry.
    np.testing.assert_allclose(np.asarray(grad)[1:4], [3.0, 1.5, 1.5], rtol=1e-5)
