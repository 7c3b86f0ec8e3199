"""The bilinear 2-D density (jaxrt.sampling.bilinear2d): exact chi-square tests
against its own pdf, its normalisation, and the linear inversion it is built on.

Expected counts are exact: the density is bilinear inside every knot patch, so the
2 x 2 Gauss-Legendre rule integrates it exactly over any sub-rectangle of a patch;
bins are the patches split in 2 x 2, which also tests the shape inside a patch.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

from jaxrt.sampling.bilinear2d import build_bilinear_2d, pdf_bilinear_2d, sample_bilinear_2d, sample_linear
from jaxrt.testing.chi2 import pooled_chi2, sidak_significance

CHI2_TEST_COUNT = 4
sample_jit = jax.jit(sample_bilinear_2d)
pdf_jit = jax.jit(pdf_bilinear_2d)
_GAUSS = (0.5 - 0.5 / math.sqrt(3), 0.5 + 0.5 / math.sqrt(3))


def _uniforms(n, seed):
    return jnp.asarray(np.random.default_rng(seed).random((n, 2)), jnp.float32)


def _bins(dist, split=2):
    """Bin edges in x and y: every knot patch split `split` x `split`."""
    rows, cols = dist.shape
    xk = np.linspace(0, 1, cols)
    yk = np.asarray(dist.row_y, np.float64)
    refine = lambda k: np.concatenate([k[:-1, None] + np.diff(k)[:, None] * np.arange(split) / split, [[1.0]]], axis=None)
    return refine(xk), refine(yk)


def _exact_masses(dist, xe, ye):
    """(ny, nx) probability of each bin, by 2 x 2 Gauss-Legendre of pdf_bilinear_2d."""
    x0, y0 = np.meshgrid(xe[:-1], ye[:-1])
    wx, wy = np.meshgrid(np.diff(xe), np.diff(ye))
    mass = np.zeros_like(x0)
    for gx in _GAUSS:
        for gy in _GAUSS:
            pts = np.stack([x0 + gx * wx, y0 + gy * wy], -1).reshape(-1, 2)
            mass += np.asarray(pdf_jit(dist, jnp.asarray(pts, jnp.float32)), np.float64).reshape(x0.shape) / 4
    return mass * wx * wy


def _chi2_p(dist, n, seed):
    xe, ye = _bins(dist)
    p, pdf = sample_jit(dist, _uniforms(n, seed))
    p = np.asarray(p, np.float64)
    ix = np.clip(np.searchsorted(xe, p[:, 0], side="right") - 1, 0, len(xe) - 2)
    iy = np.clip(np.searchsorted(ye, p[:, 1], side="right") - 1, 0, len(ye) - 2)
    observed = np.bincount(iy * (len(xe) - 1) + ix, minlength=(len(xe) - 1) * (len(ye) - 1))
    mass = _exact_masses(dist, xe, ye)
    stat, dof, _, _ = pooled_chi2(observed.reshape(mass.shape), n * mass)
    return float(scipy.stats.chi2.sf(stat, dof)), mass, p, np.asarray(pdf)


def test_random_grid_uneven_rows_chi2():
    rng = np.random.default_rng(1)
    values = rng.random((7, 11)) + 0.05
    row_y = np.array([0.0, 0.05, 0.2, 0.45, 0.5, 0.8, 1.0])
    dist = build_bilinear_2d(values, row_y)
    p_value, mass, p, pdf = _chi2_p(dist, 400_000, 2)
    assert p_value > sidak_significance(0.01, CHI2_TEST_COUNT), p_value
    assert abs(mass.sum() - 1) < 1e-5
    # The density returned with each sample is the pdf at that point.
    np.testing.assert_allclose(pdf, np.asarray(pdf_jit(dist, jnp.asarray(p, jnp.float32))), rtol=2e-4, atol=1e-6)
    assert np.all((p >= 0) & (p < 1))


def test_peaked_grid_chi2_and_zero_regions_never_sampled():
    # A sun-like knot 1e5 times its background, and a band of zero rows and a zero
    # column block that must receive no samples.
    values = np.full((9, 17), 1e-2)
    values[4, 6] = 1e3
    values[6:, :] = 0.0
    values[:, 12:] = 0.0
    dist = build_bilinear_2d(values)
    p_value, mass, p, pdf = _chi2_p(dist, 400_000, 3)
    assert p_value > sidak_significance(0.01, CHI2_TEST_COUNT), p_value
    assert np.all(pdf > 0)
    # No sample where the density is 0: the patches between zero knots, below knot
    # row 6 (y > 6/8) and right of knot column 12 (x > 12/16).
    assert p[:, 1].max() <= 6 / 8 + 1e-6 and p[:, 0].max() <= 12 / 16 + 1e-6
    # The four patches around the peak hold almost all the mass.
    near = (np.abs(p[:, 0] - 6 / 16) < 1 / 16) & (np.abs(p[:, 1] - 4 / 8) < 1 / 8)
    assert near.mean() > 0.99


def test_even_rows_density_equals_the_searched_one():
    values = np.random.default_rng(7).random((9, 6)) + 0.1
    dist = build_bilinear_2d(values)
    assert dist.even_rows and not build_bilinear_2d(values, [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 1.0]).even_rows
    searched = dataclasses.replace(dist, even_rows=False)
    rows = np.linspace(0, 1, 9)
    # Random points, points on every knot row and just either side of it, the edges.
    y = np.concatenate([np.random.default_rng(8).random(2000), rows, np.nextafter(rows, -1), np.nextafter(rows, 2)])
    pts = np.stack([np.random.default_rng(9).random(y.size), np.clip(y, -0.1, 1.1)], -1).astype(np.float32)
    pts = np.concatenate([pts, [[0.5, -1e-3], [0.5, 1.001], [-1e-3, 0.5]]]).astype(np.float32)
    got, want = np.asarray(pdf_jit(dist, jnp.asarray(pts))), np.asarray(pdf_jit(searched, jnp.asarray(pts)))
    np.testing.assert_allclose(got, want, rtol=2e-6, atol=0)


def test_uniform_fallback_and_exact_normalisation():
    dist = build_bilinear_2d(np.zeros((3, 4)))
    np.testing.assert_allclose(np.asarray(dist.values), 1.0, rtol=1e-6)
    dist = build_bilinear_2d(np.random.default_rng(4).random((5, 6)), [0, 0.1, 0.3, 0.9, 1.0])
    xe, ye = _bins(dist, split=1)
    assert abs(_exact_masses(dist, xe, ye).sum() - 1) < 1e-5
    outside = jnp.asarray([[-0.01, 0.5], [0.5, 1.01]], jnp.float32)
    np.testing.assert_array_equal(np.asarray(pdf_jit(dist, outside)), 0.0)


@pytest.mark.parametrize(
    "values, row_y, match",
    [
        (np.ones((1, 4)), None, "R, C >= 2"),
        (-np.ones((2, 2)), None, "non-negative"),
        (np.full((2, 2), np.nan), None, "finite"),
        (np.ones((3, 2)), [0, 0.7, 0.5], "strictly increasing"),
        (np.ones((3, 2)), [0.1, 0.5, 1], "from 0 to 1"),
    ],
)
def test_bad_input_is_rejected(values, row_y, match):
    with pytest.raises(ValueError, match=match):
        build_bilinear_2d(values, row_y)


def test_sample_linear_inverts_the_cdf():
    rng = np.random.default_rng(5)
    a = np.concatenate([rng.random(1000) * 10, [0, 0, 3, 1e-30]])
    b = np.concatenate([rng.random(1000) * 10, [0, 5, 0, 1.0]])
    x = rng.random(a.size)
    s = np.asarray(sample_linear(x, a, b), np.float64)
    cdf = np.where(a + b > 0, (a * s + 0.5 * (b - a) * s * s) / np.maximum(0.5 * (a + b), 1e-300), s)
    np.testing.assert_allclose(cdf, x, atol=2e-6)
    assert np.all((s >= 0) & (s < 1))
