"""GGX microfacet distribution: D is normalised in projected form, G1 passes the weak
white furnace, the visible-normal sampler passes chi-square against its pdf and has
an inverse, and everything stays finite at grazing angles and tiny roughness."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrt.bsdfs import microfacet
from jaxrt.testing import Domain, chi2_test, pdf_integral
from jaxrt.testing.directions import direction

# (theta_i in degrees, alpha): normal, oblique and near-grazing views, narrow to wide lobes.
VISIBLE_CASES = [(30.0, 0.05), (60.0, 0.2), (80.0, 0.5), (0.0, 1.0), (89.9, 0.1)]
CHI2_TEST_COUNT = len(VISIBLE_CASES)
ALPHAS = (0.05, 0.2, 0.5, 1.0)


pytestmark = pytest.mark.usefixtures("strict_promotion")




def focused_hemisphere(beta: float) -> Domain:
    """The +z hemisphere parametrised by ``(phi / 2 pi, y)`` with
    ``tan(theta) = beta tan(pi y / 2)``: GGX's own stretch, so for ``beta = alpha`` a
    narrow lobe spreads over all rows of cells instead of the top one, and the cell
    edges still end exactly on the horizon.  Jacobian ``2 pi sin(theta) dtheta/dy``,
    finite everywhere (``pi / (2 beta)`` at the rim)."""

    def theta(y):
        h = 0.5 * math.pi * y
        return jnp.arctan2(beta * jnp.sin(h), jnp.cos(h)), h

    def to_point(x):
        t, _ = theta(x[..., 1])
        phi = 2 * math.pi * x[..., 0]
        # cos(pi / 2) is -4e-8 in float32; the rim nodes must stay on the hemisphere.
        return jnp.stack([jnp.sin(t) * jnp.cos(phi), jnp.sin(t) * jnp.sin(phi), jnp.maximum(jnp.cos(t), 0)], -1)

    def from_point(p):
        p = jnp.asarray(p)
        s = jnp.sqrt(p[..., 0] ** 2 + p[..., 1] ** 2)
        x = jnp.stack(
            [
                jnp.mod(jnp.arctan2(p[..., 1], p[..., 0]) * (0.5 / math.pi), 1.0),
                jnp.arctan2(s, beta * p[..., 2]) * (2 / math.pi),
            ],
            -1,
        )
        unit = jnp.abs(jnp.linalg.norm(p, axis=-1) - 1) < 1e-3
        return jnp.where(unit[..., None], x, jnp.nan)

    def jacobian(x):
        t, h = theta(x[..., 1])
        dtheta = beta * (0.5 * math.pi) / (jnp.cos(h) ** 2 + beta**2 * jnp.sin(h) ** 2)
        return 2 * math.pi * jnp.sin(t) * dtheta

    return Domain(f"hemisphere(beta={beta})", to_point, from_point, jacobian)


def broadcast(wi: np.ndarray, alpha: float, n: int):
    return jnp.broadcast_to(jnp.asarray(wi), (n, 3)), jnp.full((n,), alpha, jnp.float32)


@pytest.fixture(scope="module")
def jitted():
    return {
        name: jax.jit(getattr(microfacet, name))
        for name in ("ggx_d", "ggx_g1", "ggx_g", "ggx_g_separable", "sample_ggx_visible", "ggx_visible_pdf",
                     "ggx_visible_to_square")
    }


# ------------------------------------------------------------------ normalisation


def test_focused_hemisphere_domain_has_the_hemisphere_area():
    ones = lambda p: jnp.ones(p.shape[:-1], jnp.float32)  # noqa: E731
    for beta in (0.05, 1.0):
        assert pdf_integral(ones, focused_hemisphere(beta)) == pytest.approx(2 * math.pi, rel=1e-5)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_ggx_d_integrates_to_one_in_projected_form(jitted, alpha):
    def projected(m):
        return jitted["ggx_d"](m, jnp.full(m.shape[:-1], alpha, jnp.float32)) * m[:, 2]

    assert pdf_integral(projected, focused_hemisphere(alpha)) == pytest.approx(1.0, abs=1e-5)


@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("theta_i", [0.0, 45.0, 85.0])
def test_ggx_g1_passes_the_weak_white_furnace(jitted, alpha, theta_i):
    # int G1(wi, m) max(0, wi . m) D(m) dm = cos(theta_i): the projected area of the
    # visible microfacets equals that of the macro-surface (Heitz 2014, eq. 20).
    wi = direction(theta_i, 20.0)

    def integrand(m):
        w, a = broadcast(wi, alpha, m.shape[0])
        return jitted["ggx_g1"](w, m, a) * jnp.maximum(jnp.sum(w * m, axis=-1), 0) * jitted["ggx_d"](m, a)

    integral = pdf_integral(integrand, focused_hemisphere(alpha), res=64)
    assert integral == pytest.approx(math.cos(math.radians(theta_i)), abs=2e-5)


@pytest.mark.parametrize("alpha", [0.05, 0.5])
@pytest.mark.parametrize("theta_i", [45.0, 90.0])
def test_visible_normal_pdf_integrates_to_one_up_to_grazing(jitted, alpha, theta_i):
    # At theta_i = 90 deg the pdf is the limit of the visible distribution, still normalised.
    wi = direction(theta_i, 20.0)

    def pdf(m):
        w, a = broadcast(wi, alpha, m.shape[0])
        return jitted["ggx_visible_pdf"](w, m, a)

    assert pdf_integral(pdf, focused_hemisphere(alpha), res=64) == pytest.approx(1.0, abs=1e-4)


# ------------------------------------------------------------------ sampling


@pytest.mark.parametrize("theta_i, alpha", VISIBLE_CASES)
def test_visible_normal_sampler_passes_chi2_against_its_pdf(jitted, theta_i, alpha):
    wi = direction(theta_i, 30.0)

    def sample(u):
        w, a = broadcast(wi, alpha, u.shape[0])
        return jitted["sample_ggx_visible"](w, a, u)

    def pdf(m):
        w, a = broadcast(wi, alpha, m.shape[0])
        return jitted["ggx_visible_pdf"](w, m, a)

    result = chi2_test(sample, pdf, focused_hemisphere(alpha))
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()


@pytest.mark.parametrize("theta_i, alpha", [(0.0, 0.3), (50.0, 0.05), (75.0, 0.8), (90.0, 0.2)])
def test_visible_normal_inverse_round_trips(jitted, theta_i, alpha):
    n = 50_000
    u = jnp.asarray(np.random.default_rng(1).random((n, 2), dtype=np.float32))
    w, a = broadcast(direction(theta_i, 10.0), alpha, n)
    m = jitted["sample_ggx_visible"](w, a, u)
    assert float(jnp.max(jnp.abs(jnp.linalg.norm(m, axis=-1) - 1))) < 1e-5
    assert float(jnp.min(m[:, 2])) >= 0
    back = jitted["ggx_visible_to_square"](w, m, a)
    assert float(jnp.max(jnp.abs(back - u))) < 1e-5


# ------------------------------------------------------------------ masking-shadowing


def test_height_correlated_g_is_symmetric_and_between_separable_and_min_g1(jitted):
    rng = np.random.default_rng(2)
    n = 20_000
    z = rng.uniform(0.01, 1, (2, n))
    phi = rng.uniform(0, 2 * math.pi, (2, n))
    r = np.sqrt(1 - z**2)
    wi, wo = (jnp.asarray(np.stack([r[i] * np.cos(phi[i]), r[i] * np.sin(phi[i]), z[i]], -1), jnp.float32)
              for i in range(2))
    m = wi + wo
    m = m / jnp.linalg.norm(m, axis=-1, keepdims=True)
    a = jnp.asarray(rng.uniform(0.01, 1, n), jnp.float32)
    g = jitted["ggx_g"](wi, wo, m, a)
    np.testing.assert_allclose(np.asarray(g), np.asarray(jitted["ggx_g"](wo, wi, m, a)), rtol=1e-6)
    # 1 / (1 + Li + Lo) lies between 1 / ((1 + Li)(1 + Lo)) and 1 / (1 + max(Li, Lo)).
    separable = jitted["ggx_g_separable"](wi, wo, m, a)
    lowest_g1 = jnp.minimum(jitted["ggx_g1"](wi, m, a), jitted["ggx_g1"](wo, m, a))
    assert bool(jnp.all(g >= separable * (1 - 1e-6)))
    assert bool(jnp.all(g <= lowest_g1 * (1 + 1e-6)))


def test_g1_is_one_at_normal_incidence_and_zero_at_grazing_or_backfacing(jitted):
    a = jnp.full((4,), 0.5, jnp.float32)
    w = jnp.asarray([[0, 0, 1], [1, 0, 0], [0.6, 0, 0.8], [0.6, 0, 0.8]], jnp.float32)
    m = jnp.asarray([[0, 0, 1], [0, 0, 1], [0, 0, 1], [-0.9, 0, math.sqrt(0.19)]], jnp.float32)  # w . m < 0
    g1 = np.asarray(jitted["ggx_g1"](w, m, a))
    assert g1[0] == pytest.approx(1.0) and g1[1] == 0 and 0 < g1[2] < 1 and g1[3] == 0


# ------------------------------------------------------------------ robustness


def test_microfacet_functions_and_gradients_are_finite_at_grazing_and_tiny_alpha():
    dirs = np.array([[0, 0, 1], [1, 0, 0], [0.6, 0, 0.8], [0, 0.6, -0.8], [-1, 0, 0]], np.float32)
    alphas = np.array([0.0, 1e-8, 1e-4, 1e-3, 0.5, 1.0], np.float32)
    us = np.array([[0, 0], [0.5, 0.5], [1 - 2**-24, 1 - 2**-24], [0.999, 0.0]], np.float32)
    grid = np.array(np.meshgrid(range(len(dirs)), range(len(dirs)), range(len(alphas)), range(len(us)))).reshape(4, -1)
    wi, m, alpha, u = (jnp.asarray(x) for x in (dirs[grid[0]], dirs[grid[1]], alphas[grid[2]], us[grid[3]]))

    def total(wi, m, alpha):
        s = microfacet.sample_ggx_visible(wi, alpha, u)
        return jnp.sum(
            microfacet.ggx_d(m, alpha)
            + microfacet.ggx_g1(wi, m, alpha)
            + microfacet.ggx_g(wi, m, m, alpha)
            + microfacet.ggx_visible_pdf(wi, m, alpha)
            + jnp.sum(s, axis=-1)
            + jnp.sum(microfacet.ggx_visible_to_square(wi, s, alpha), axis=-1)
        )

    value, grads = jax.jit(jax.value_and_grad(total, argnums=(0, 1, 2)))(wi, m, alpha)
    assert np.isfinite(float(value))
    for g in grads:
        assert np.all(np.isfinite(np.asarray(g)))
