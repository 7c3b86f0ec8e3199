"""The plastic BSDF (:mod:`jaxrt.bsdfs.plastic`): its diffuse Fresnel transmittance
against float64 quadrature, the coated-diffuse formula against an independent
reference, the sampler against its pdf (chi-square: the mixture on rough rows, the
non-delta part on smooth rows), the delta lobe's probability and direction,
normalisation and energy, reciprocity, gradients against float64 finite differences,
finiteness at grazing angles and IOR 1, and the path tracer on a white plastic object
under a constant sky (which must render 1)."""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate

# Shared BSDF test helpers (pytest puts tests/ on sys.path: the directory has no __init__).
from test_bsdfs import (
    OPEN_HEMISPHERE,
    direction,
    fixed_pairs,
    float64_central_difference,
    focused_sphere,
    fresnel_dielectric_reference,
    hard_cases,
    reflected_density,
    rows,
    uniforms,
    upper_hemisphere,
)

import jaxrt
from jaxrt.bsdfs import BY_KIND, plastic
from jaxrt.bsdfs.fresnel import fresnel_dielectric
from jaxrt.testing import HEMISPHERE, chi2_test

# (theta_i in degrees, alpha) of the rough chi-square tests.
ROUGH_CASES = [(30.0, 0.1), (70.0, 0.1), (30.0, 0.4), (70.0, 0.4)]
CHI2_TEST_COUNT = len(ROUGH_CASES) + 1  # + the smooth diffuse lobe
COLOURED = (0.2, 0.5, 0.8)
# A dark base makes the specular lobe a large part of the samples (p_spec 0.3 at 30 deg).
DARK = (0.05, 0.1, 0.15)


# Jitted once, shared by every test of the same shapes (eager dispatch of these
# many-op functions costs more than compiling them).
eval_jit, pdf_jit, sample_jit, p_spec_jit, transmittance_jit = (
    jax.jit(f) for f in (plastic.eval, plastic.pdf, plastic.sample, plastic.specular_probability,
                         plastic.diffuse_transmittance))


pytestmark = pytest.mark.usefixtures("strict_promotion")


def plastic_rows(n: int, alpha: float, reflectance=COLOURED, int_ior: float = 1.5, ext_ior: float = 1.0,
                 dtype=jnp.float32) -> dict:
    return rows(n, dtype, reflectance=reflectance, int_ior=int_ior, ext_ior=ext_ior, roughness=alpha)


def broadcast(wi, n: int) -> jax.Array:
    return jnp.broadcast_to(jnp.asarray(wi), (n, 3))


def fresnel64(cos_i, eta: float) -> np.ndarray:
    return fresnel_dielectric_reference(np.asarray(cos_i, np.float64), eta)[0]


@functools.lru_cache(maxsize=None)
def _hemisphere_nodes(intervals: int):
    x = np.linspace(0.0, 1.0, intervals + 1)
    gx, gy = np.meshgrid(x, x)
    params = jnp.asarray(np.stack([gx.ravel(), gy.ravel()], -1), jnp.float32)
    simpson = np.ones(intervals + 1)
    simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
    jacobian = np.asarray(OPEN_HEMISPHERE.jacobian(params), np.float64)
    return OPEN_HEMISPHERE.to_point(params), jacobian, simpson / (3 * intervals)


def hemisphere_integrals(values, intervals: int) -> np.ndarray:
    """(k,) integrals over wo on the upper hemisphere of ``values(wo (m, 3)) -> (k, m)``,
    by composite Simpson in (phi / 2 pi, cos theta) with `intervals` per axis, all k
    from one evaluation (the rim lifted just above the horizon, as OPEN_HEMISPHERE)."""
    points, jacobian, w = _hemisphere_nodes(intervals)
    f = np.asarray(values(points), np.float64) * jacobian
    return np.einsum("kyx,y,x->k", f.reshape(-1, intervals + 1, intervals + 1), w, w)


@functools.lru_cache(maxsize=None)
def transmittance64(eta: float) -> float:
    """1 - int F(mu) 2 mu dmu by adaptive float64 quadrature (split at the critical angle)."""
    points = [math.sqrt(1 - eta * eta)] if eta < 1 else None
    fdr, _ = scipy.integrate.quad(lambda mu: 2 * mu * float(fresnel64(np.array([mu]), eta)[0]), 0, 1,
                                  points=points, epsabs=1e-13, epsrel=1e-12, limit=200)
    return 1 - fdr


def test_plastic_is_the_plastic_kind():
    assert BY_KIND["plastic"] is plastic


# ------------------------------------------------------------------ the model


def test_diffuse_transmittance_matches_float64_quadrature_on_both_sides_of_eta_one():
    # eta < 1 is computed through eta^2 T(1 / eta), so agreement there also checks that identity.
    etas = [1.0, 1.001, 1.05, 1.33, 1.5, 2.4, 4.0, 0.95, 1 / 1.5, 0.4]
    t = np.asarray(transmittance_jit(jnp.asarray(etas, jnp.float32)))
    np.testing.assert_allclose(t, [transmittance64(e) for e in etas], atol=2e-6)
    assert t[0] == 1.0


def test_coated_diffuse_eval_matches_an_independent_float64_formula():
    n = 512
    wi, wo = upper_hemisphere(n, seed=30, min_z=0.01), upper_hemisphere(n, seed=31, min_z=0.01)
    rng = np.random.default_rng(32)
    reflectance = rng.uniform(0, 1, (n, 3))
    eta = rng.choice([1.0, 1.2, 1.5, 2.4, 0.8], n)
    params = {"reflectance": jnp.asarray(reflectance, jnp.float32), "int_ior": jnp.asarray(eta, jnp.float32),
              "ext_ior": jnp.ones(n, jnp.float32), "roughness": jnp.zeros(n, jnp.float32)}
    value = np.asarray(eval_jit(params, wi, wo), np.float64)
    ci, co = (np.asarray(w[:, 2], np.float64) for w in (wi, wo))
    expected = np.empty((n, 3))
    for e in np.unique(eta):
        r = eta == e
        scale = (1 - fresnel64(ci[r], e)) * (1 - fresnel64(co[r], e)) * co[r] / (math.pi * transmittance64(e))
        expected[r] = reflectance[r] * scale[:, None]
    np.testing.assert_allclose(value, expected, rtol=1e-4, atol=1e-7)


def test_specular_probability_is_mitsubas_fresnel_times_specular_sampling_weight():
    n = 256
    wi = upper_hemisphere(n, seed=33)
    reflectance = jnp.asarray(np.random.default_rng(34).uniform(0, 1, (n, 3)), jnp.float32)
    params = {"reflectance": reflectance, "int_ior": jnp.full(n, 1.5, jnp.float32),
              "ext_ior": jnp.ones(n, jnp.float32), "roughness": jnp.zeros(n, jnp.float32)}
    f = np.asarray(fresnel_dielectric(wi[:, 2], jnp.float32(1.5))[0], np.float64)
    w = 1 / (1 + np.asarray(reflectance, np.float64).mean(-1))
    expected = f * w / (f * w + (1 - f) * (1 - w))
    np.testing.assert_allclose(np.asarray(p_spec_jit(params, wi)), expected, rtol=1e-5)


# ------------------------------------------------------------------ chi-square


@pytest.mark.parametrize("theta_i, alpha", ROUGH_CASES)
def test_rough_plastic_sampler_passes_chi2_against_its_mixture_pdf(theta_i, alpha):
    # As for the rough conductor: GGX reflections below the horizon are failed samples
    # whose directions still count, so the histogram is over the sphere, against the
    # mixture pdf above the horizon and p_spec times the reflected visible-normal
    # density below it.  Cells are focused on the mirror direction.
    wi = direction(theta_i, 25.0)

    @jax.jit
    def sample(u):
        n = u.shape[0]
        return plastic.sample(plastic_rows(n, alpha, DARK), broadcast(wi, n), u[:, 0], u[:, 1:]).wo

    @jax.jit
    def pdf(wo):
        n = wo.shape[0]
        params, w = plastic_rows(n, alpha, DARK), broadcast(wi, n)
        below = plastic.specular_probability(params, w) * reflected_density(w, wo, params["roughness"])
        return jnp.where(wo[:, 2] > 0, plastic.pdf(params, w, wo), below)

    mirror = np.array([-wi[0], -wi[1], wi[2]])
    result = chi2_test(sample, pdf, focused_sphere(mirror, alpha), sample_dim=3)
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()


def test_smooth_plastic_diffuse_samples_pass_chi2_against_the_non_delta_pdf():
    # The sampler takes the mirror iff u_lobe < p_spec; drawing u_lobe from [p_spec, 1)
    # gives the diffuse lobe's conditional distribution, whose density is pdf / (1 - p_spec).
    # Any delta sample left over becomes NaN, off the domain, and fails the test.
    wi = direction(60.0, 15.0)
    p_spec = float(p_spec_jit(plastic_rows(1, 0.0, DARK), jnp.asarray(wi)[None])[0])
    assert 0.3 < p_spec < 0.7

    @jax.jit
    def sample(u):
        n = u.shape[0]
        u_lobe = p_spec + (1 - p_spec) * u[:, 0]
        s = plastic.sample(plastic_rows(n, 0.0, DARK), broadcast(wi, n), u_lobe, u[:, 1:])
        return jnp.where(s.delta[:, None], jnp.nan, s.wo)

    @jax.jit
    def pdf(wo):
        n = wo.shape[0]
        return plastic.pdf(plastic_rows(n, 0.0, DARK), broadcast(wi, n), wo) / (1 - p_spec)

    result = chi2_test(sample, pdf, HEMISPHERE, sample_dim=3)
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()


# ------------------------------------------------------------------ the delta lobe


@pytest.mark.parametrize("theta_i", [0.0, 45.0, 80.0, 89.5])
def test_smooth_plastic_takes_the_mirror_with_the_specular_probability(theta_i):
    n = 100_000  # the shapes of the mixed-rows test below: the jitted functions are reused
    wi = broadcast(direction(theta_i, 30.0), n)
    params = plastic_rows(n, 0.0)
    u = uniforms(n, 3, seed=35)
    s = sample_jit(params, wi, u[:, 0], u[:, 1:])
    p = float(p_spec_jit(params, wi)[0])
    f_i = float(fresnel_dielectric(wi[0, 2], jnp.float32(1.5))[0])
    delta, wo, pdf, weight = (np.asarray(x) for x in (s.delta, s.wo, s.pdf, s.weight))
    assert delta.mean() == pytest.approx(p, abs=5 * math.sqrt(p * (1 - p) / n) + 1e-6)
    assert np.all(np.asarray(s.eta) == 1)
    # The mirror: exact direction, probability p_spec, weight F_i / p_spec.
    np.testing.assert_array_equal(wo[delta], np.asarray(wi[delta] * jnp.asarray([[-1.0, -1.0, 1.0]], jnp.float32)))
    np.testing.assert_allclose(pdf[delta], p, rtol=1e-6)
    np.testing.assert_allclose(weight[delta], f_i / p, rtol=1e-5)
    # The rest: cosine-weighted, density (1 - p_spec) cos / pi.
    ok = ~delta & (pdf > 0)
    assert ok.sum() > 0.99 * (~delta).sum()
    np.testing.assert_allclose(pdf[ok], (1 - p) * wo[ok, 2] / math.pi, rtol=1e-5)
    # eval and pdf know nothing of the delta: at the mirror direction they are the diffuse lobe's.
    mirror, few = jnp.asarray(wo[delta][:100]), plastic_rows(100, 0.0)
    value = np.asarray(eval_jit(few, wi[:100], mirror))
    t = float(transmittance_jit(jnp.float32(1.5)))
    diffuse_only = (1 - f_i) ** 2 * np.asarray(COLOURED) * wi[0, 2] / (math.pi * t)  # F_o = F_i at the mirror
    np.testing.assert_allclose(value, np.broadcast_to(diffuse_only, value.shape), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(pdf_jit(few, wi[:100], mirror)), (1 - p) * wi[0, 2] / math.pi,
                               rtol=1e-5)


# ------------------------------------------------------------------ normalisation and energy


@jax.jit
def _smooth_integrands(wi, wo):
    """(7, m): pdf, eval of a white base (3 channels), eval of a coloured base (3)."""
    n = wo.shape[0]
    w = broadcast(wi, n)
    white, coloured = plastic_rows(n, 0.0, (1.0, 1.0, 1.0)), plastic_rows(n, 0.0, COLOURED)
    return jnp.concatenate([plastic.pdf(white, w, wo)[None], plastic.eval(white, w, wo).T,
                            plastic.eval(coloured, w, wo).T])


@pytest.mark.parametrize("theta_i", [0.0, 60.0, 85.0])
def test_smooth_plastic_pdf_integrates_to_the_diffuse_probability_and_white_albedo_is_one(theta_i):
    wi = jnp.asarray(direction(theta_i, 15.0))
    integrals = hemisphere_integrals(lambda wo: _smooth_integrands(wi, wo), 256)
    # The pdf of a white base (for which p_spec = F_i): the non-delta probability 1 - p_spec.
    p = float(p_spec_jit(plastic_rows(1, 0.0, (1.0, 1.0, 1.0)), wi[None])[0])
    f_i = float(fresnel_dielectric(wi[2], jnp.float32(1.5))[0])
    assert p == pytest.approx(f_i, rel=1e-6)
    assert integrals[0] == pytest.approx(1 - p, abs=2e-5)  # + p for the delta lobe = 1
    # Non-delta albedo (1 - F_i) R, so with the mirror's F_i a white base reflects everything.
    np.testing.assert_allclose(integrals[1:4], 1 - f_i, atol=2e-5)
    np.testing.assert_allclose(integrals[4:], (1 - f_i) * np.asarray(COLOURED), atol=2e-5)


# 45 deg at alpha 0.1 is where the coat's albedo exceeds F_i the most.
ENERGY_CASES = [(0.0, 0.1), (45.0, 0.1), (85.0, 0.1), (0.0, 0.4), (70.0, 0.4)]
ENERGY_SAMPLES = 500_000


@jax.jit
def _rough_integrands(wi, alpha, wo):
    """(3, m): pdf, eval of a white base, eval of a black base (red channel)."""
    n = wo.shape[0]
    white = plastic_rows(n, 0.0, (1.0, 1.0, 1.0)) | {"roughness": jnp.broadcast_to(alpha, (n,))}
    black = white | {"reflectance": jnp.zeros((n, 3), jnp.float32)}
    w = broadcast(wi, n)
    return jnp.stack([plastic.pdf(white, w, wo), plastic.eval(white, w, wo)[:, 0], plastic.eval(black, w, wo)[:, 0]])


@jax.jit
def _rough_samples(wi, alpha, u):
    n = u.shape[0]
    white = plastic_rows(n, 0.0, (1.0, 1.0, 1.0)) | {"roughness": jnp.broadcast_to(alpha, (n,))}
    s = plastic.sample(white, broadcast(wi, n), u[:, 0], u[:, 1:])
    weight = s.weight[:, 0]
    return jnp.mean((s.pdf > 0).astype(jnp.float32)), jnp.mean(weight), jnp.std(weight)


@functools.lru_cache(maxsize=None)
def white_rough_plastic(theta_i: float, alpha: float) -> dict:
    wi = jnp.asarray(direction(theta_i, 25.0))
    a = jnp.float32(alpha)
    # 1024 intervals: at 85 deg the lobe is only ~2 alpha cos(theta_i) wide across the plane of incidence.
    pdf_integral, albedo, specular_albedo = hemisphere_integrals(lambda wo: _rough_integrands(wi, a, wo), 1024)
    success, mean, std = (float(x) for x in _rough_samples(wi, a, uniforms(ENERGY_SAMPLES, 3, seed=36)))
    p = float(p_spec_jit(plastic_rows(1, alpha, (1.0, 1.0, 1.0)), wi[None])[0])
    return {"pdf_integral": pdf_integral, "albedo": albedo, "specular_albedo": specular_albedo,
            "success": success, "mean_weight": mean, "std_weight": std, "p_spec": p,
            "f_i": float(fresnel_dielectric(wi[2], jnp.float32(1.5))[0]),
            "sigma": math.sqrt(max(success * (1 - success), 1e-6) / ENERGY_SAMPLES)}


@pytest.mark.parametrize("theta_i, alpha", ENERGY_CASES)
def test_rough_plastic_pdf_integral_is_the_probability_of_a_successful_sample(theta_i, alpha):
    # Only a GGX reflection below the horizon fails, so the mixture integrates to
    # 1 - p_spec P(below): between 1 - p_spec and 1.
    c = white_rough_plastic(theta_i, alpha)
    assert 1 - c["p_spec"] - 1e-4 <= c["pdf_integral"] <= 1 + 1e-4
    assert c["pdf_integral"] == pytest.approx(c["success"], abs=5 * c["sigma"] + 2e-4)


@pytest.mark.parametrize("theta_i, alpha", ENERGY_CASES)
def test_white_rough_plastic_conserves_energy_and_matches_its_sampler(theta_i, alpha):
    c = white_rough_plastic(theta_i, alpha)
    # The diffuse base alone (white minus black base) transmits exactly 1 - F_i.
    assert c["albedo"] - c["specular_albedo"] == pytest.approx(1 - c["f_i"], abs=2e-4)
    # The GGX coat reflects at most F_i + 5e-4 (see the module docstring), so the total
    # stays below 1 up to that; at grazing angles the single-scattering loss shows.
    assert c["specular_albedo"] <= c["f_i"] + 1e-3
    assert c["albedo"] <= 1 + 1e-3
    assert c["albedo"] > {0.1: 0.7, 0.4: 0.5}[alpha]
    assert c["mean_weight"] == pytest.approx(c["albedo"], abs=5 * c["std_weight"] / math.sqrt(ENERGY_SAMPLES) + 2e-4)


# ------------------------------------------------------------------ sample, eval, pdf agree


def mixed_rows(n: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return {
        "reflectance": jnp.asarray(rng.uniform(0, 1, (n, 3)), jnp.float32),
        "int_ior": jnp.asarray(rng.choice([1.0, 1.33, 1.5, 2.4], n), jnp.float32),
        "ext_ior": jnp.asarray(rng.choice([1.0, 1.2], n), jnp.float32),
        "roughness": jnp.asarray(rng.choice([0.0, 0.05, 0.1, 0.4, 1.0], n), jnp.float32),
    }


def test_sample_weight_and_pdf_match_eval_and_pdf_at_the_sampled_direction():
    n = 100_000
    wi = upper_hemisphere(n, seed=37, min_z=0.02)
    params = mixed_rows(n, seed=38)
    u = uniforms(n, 3, seed=39)
    s = sample_jit(params, wi, u[:, 0], u[:, 1:])
    value = eval_jit(params, wi, s.wo)
    density = pdf_jit(params, wi, s.wo)
    delta, smooth = np.asarray(s.delta), np.asarray(params["roughness"] == 0)
    ok = np.asarray(s.pdf > 0) & ~delta
    assert ok.mean() > 0.5 and delta.any()
    np.testing.assert_allclose(np.asarray(s.pdf)[ok], np.asarray(density)[ok], rtol=1e-4)
    np.testing.assert_allclose(np.asarray(s.weight)[ok], np.asarray(value / density[:, None])[ok],
                               rtol=1e-4, atol=1e-6)
    # Delta samples come only from smooth rows, and only failed samples carry nothing.
    assert not np.any(delta & ~smooth)
    failed = np.asarray(s.pdf == 0)
    assert np.all(np.asarray(s.weight)[failed] == 0)
    assert not np.any(failed & smooth)  # neither the mirror nor a cosine sample can fail with wi above
    np.testing.assert_allclose(np.linalg.norm(np.asarray(s.wo), axis=-1), 1, atol=1e-5)


@pytest.mark.parametrize("alpha", [0.0, 0.1, 0.4])
def test_eval_is_reciprocal(alpha):
    n = 50_000
    wi, wo = upper_hemisphere(n, seed=40, min_z=0.05), upper_hemisphere(n, seed=41, min_z=0.05)
    params = plastic_rows(n, alpha)
    f = eval_jit
    forward = np.asarray(f(params, wi, wo)) / np.asarray(wo[:, 2:])
    backward = np.asarray(f(params, wo, wi)) / np.asarray(wi[:, 2:])
    np.testing.assert_allclose(forward, backward, rtol=1e-4, atol=1e-7)
    assert np.all(forward >= 0) and forward.max() > 0


def test_plastic_is_black_below_the_surface():
    n = 1000
    params = mixed_rows(n, seed=42)
    up = upper_hemisphere(n, seed=43, min_z=0.01)
    down = up * jnp.asarray([[1.0, 1.0, -1.0]], jnp.float32)
    for wi, wo in ((down, up), (up, down), (down, down)):
        assert np.all(np.asarray(eval_jit(params, wi, wo)) == 0)
        assert np.all(np.asarray(pdf_jit(params, wi, wo)) == 0)
    u = uniforms(n, 3, seed=44)
    s = sample_jit(params, down, u[:, 0], u[:, 1:])
    assert np.all(np.asarray(s.pdf) == 0) and np.all(np.asarray(s.weight) == 0)


# ------------------------------------------------------------------ gradients


@pytest.mark.parametrize("alpha", [0.0, 0.1, 0.4])
def test_eval_gradients_match_float64_finite_differences(alpha):
    wi, wo = fixed_pairs()
    n = wi.shape[0]
    base = plastic_rows(n, alpha)
    base["reflectance"] = jnp.asarray(np.random.default_rng(45).uniform(0, 1, (n, 3)), jnp.float32)

    def eval_with(name, value):
        params = {key: (value if key == name else v.astype(value.dtype)) for key, v in base.items()}
        return plastic.eval(params, wi.astype(value.dtype), wo.astype(value.dtype))

    names = ("reflectance", "int_ior") + (("roughness",) if alpha > 0 else ())
    for name in names:
        x = np.asarray(base[name])
        grad = np.asarray(jax.jit(jax.grad(lambda v, name=name: jnp.sum(eval_with(name, v))))(base[name]))
        assert np.all(np.isfinite(grad))
        reduce = (lambda y: y) if name == "reflectance" else (lambda y: jnp.sum(y, axis=-1))
        fd = float64_central_difference(lambda v, name=name, reduce=reduce: reduce(eval_with(name, v)), x, 1e-6)
        scale = np.max(np.abs(fd))
        assert scale > 0
        rtol = 1e-5 if name == "reflectance" else 2e-3  # eval is linear in the reflectance
        np.testing.assert_allclose(grad, fd, rtol=rtol, atol=1e-5 * scale, err_msg=name)


def test_sample_weight_has_the_gradient_of_eval_over_the_detached_pdf():
    n = 512
    wi = upper_hemisphere(n, seed=46, min_z=0.1)
    u = uniforms(n, 3, seed=47)
    base = mixed_rows(n, seed=48)
    s = sample_jit(base, wi, u[:, 0], u[:, 1:])
    delta = np.asarray(s.delta)
    ok = np.asarray(s.pdf > 0) & ~delta

    def sampled(params):
        return plastic.sample(params, wi, u[:, 0], u[:, 1:])

    @jax.jit
    def gradients(params):
        return (
            jax.grad(lambda p: jnp.sum(sampled(p).weight))(params),
            jax.grad(lambda p: jnp.sum(plastic.eval(p, wi, s.wo) / s.pdf[:, None]))(params),
            jax.grad(lambda p: jnp.sum(jnp.where(s.delta[:, None], 0, sampled(p).wo))
                     + jnp.sum(sampled(p).pdf))(params),
        )

    g_weight, g_estimator, g_sampling = gradients(base)
    for name in ("reflectance", "int_ior", "roughness"):
        a, b = np.asarray(g_weight[name])[ok], np.asarray(g_estimator[name])[ok]
        np.testing.assert_allclose(a, b, rtol=2e-3, atol=1e-4 * np.abs(b).max(), err_msg=name)
        # Sampling decisions (non-delta directions, every pdf) carry no gradient.
        assert np.all(np.asarray(g_sampling[name]) == 0), name

    # The mirror's weight is F_i / p_spec with p_spec detached: d/dior = F_i' / p_spec.
    def lobe_value(int_ior):
        return fresnel_dielectric(wi[:, 2].astype(int_ior.dtype), int_ior / base["ext_ior"].astype(int_ior.dtype))[0]

    fd = float64_central_difference(lobe_value, np.asarray(base["int_ior"]), 1e-6)[delta]
    fd = fd / np.asarray(s.pdf, np.float64)[delta]
    g_ior = np.asarray(g_weight["int_ior"])[delta] / 3  # the same weight in all three channels
    np.testing.assert_allclose(g_ior, fd, rtol=1e-3, atol=1e-5)
    assert np.any(g_ior != 0)


# ------------------------------------------------------------------ robustness


def test_no_nans_in_values_or_gradients_at_grazing_angles_ior_one_and_black_bases():
    wi, wo, alpha, u = hard_cases()
    n = wi.shape[0]
    params = plastic_rows(n, 0.0, (0.5, 0.6, 0.7))
    params["roughness"] = alpha
    # IOR 1 on smooth and rough rows; a black base (with IOR 1 too: both lobes black).
    params["int_ior"] = jnp.where((alpha > 0.5) | (alpha == 0) | (u[:, 1] == 0.5), 1.0, 1.5)
    params["reflectance"] = jnp.where((u[:, 1:2] == 0.5) | (u[:, 1:2] == 0), 0.0, params["reflectance"])

    def total(params, wi, wo):
        s = plastic.sample(params, wi, u[:, 0], u[:, 1:])
        return (jnp.sum(plastic.eval(params, wi, wo)) + jnp.sum(plastic.pdf(params, wi, wo))
                + jnp.sum(s.weight) + jnp.sum(s.wo) + jnp.sum(s.pdf) + jnp.sum(s.eta))

    value, grads = jax.jit(jax.value_and_grad(total, argnums=(0, 1, 2)))(params, wi, wo)
    assert np.isfinite(float(value))
    for leaf in jax.tree_util.tree_leaves(grads):
        assert np.all(np.isfinite(np.asarray(leaf)))
    s = sample_jit(params, wi, u[:, 0], u[:, 1:])
    for leaf in jax.tree_util.tree_leaves(s):
        assert np.all(np.isfinite(np.asarray(leaf)))
    assert np.all(np.asarray(s.pdf) >= 0) and np.all(np.asarray(s.weight) >= 0)
    p = np.asarray(p_spec_jit(params, wi))
    assert np.all((p >= 0) & (p <= 1))


# ------------------------------------------------------------------ in the path tracer


def _white_plastic_cube(roughness: float, mis: str) -> dict:
    return {
        "camera": {"fov": 20, "look_at": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": 12, "height": 12, "spp": 16},
        "integrator": {"type": "path", "mis": mis, "rr": "off", "max_depth": 6},
        "materials": {"m": {"type": "plastic", "reflectance": 1.0, "roughness": roughness}},
        "shapes": [{"type": "cube", "material": "m", "transform": [{"rotate": {"axis": [0, 1, 0], "angle": 30}}]}],
        "emitters": [{"type": "constant", "radiance": 1}],
    }


def test_white_smooth_plastic_convex_object_under_constant_sky_renders_one():
    # A convex object never sees itself, so each pixel is the albedo F_i + (1 - F_i) = 1,
    # estimated by a delta sample or a diffuse one (weight (1 - F_o) / (1 - Fdr), not
    # constant) combined with NEE of the sky: an unbiasedness test of the mixed lobe.
    for mis in ("bsdf", "nee", "balance", "power"):
        r = jaxrt.render(jaxrt.load_scene(_white_plastic_cube(0.0, mis)), seed=5, progress=False)
        n = r.image.shape[0] * r.image.shape[1]
        mean, se = r.image.mean(axis=(0, 1)), np.sqrt(r.variance.sum(axis=(0, 1))) / n
        assert np.all(np.isfinite(r.image))
        assert np.all(se > 0)
        assert np.all(np.abs(mean - 1) <= 4.5 * se + 1e-5), (mis, mean, se)
