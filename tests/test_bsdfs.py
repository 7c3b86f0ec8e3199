"""BSDFs: Fresnel against independent references, every sampled lobe against its pdf
(chi-square), normalisation and energy, reciprocity, the delta conventions of the
smooth lobes, gradients against float64 finite differences, and finiteness at
grazing angles and vanishing roughness."""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrt.bsdfs import conductor, dielectric, diffuse, microfacet, rough_conductor, smooth_conductor
from jaxrt.bsdfs.fresnel import fresnel_conductor, fresnel_dielectric
from jaxrt.sampling import warp
from jaxrt.scene.material_params import CONDUCTORS
from jaxrt.testing import HEMISPHERE, Domain, chi2_test, pdf_integral
from jaxrt.testing.directions import direction

# (theta_i in degrees, alpha) of the rough-conductor chi-square tests.
CONDUCTOR_CASES = [(30.0, 0.1), (70.0, 0.1), (30.0, 0.5), (70.0, 0.5)]
CHI2_TEST_COUNT = len(CONDUCTOR_CASES) + 1  # + diffuse
METALS = ("Au", "Ag", "Cu", "Al")


pytestmark = pytest.mark.usefixtures("strict_promotion")


# ------------------------------------------------------------------ helpers




def rows(n: int, dtype=jnp.float32, **values) -> dict:
    """A params dict of n identical rows: scalars -> (n,), triples -> (n, 3)."""
    out = {}
    for name, v in values.items():
        v = np.asarray(v, np.float64)
        out[name] = jnp.asarray(np.broadcast_to(v, (n,) + v.shape), dtype)
    return out


def conductor_rows(n: int, alpha: float, metal: str = "Cu", dtype=jnp.float32) -> dict:
    eta, k = CONDUCTORS[metal]
    return rows(n, dtype, eta=eta, k=k, roughness=alpha, specular_reflectance=(1.0, 1.0, 1.0))


def upper_hemisphere(n: int, seed: int, min_z: float = 0.0) -> jax.Array:
    """n unit directions with z uniform in (min_z, 1)."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(min_z, 1, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    r = np.sqrt(1 - z * z)
    return jnp.asarray(np.stack([r * np.cos(phi), r * np.sin(phi), z], -1), jnp.float32)


def uniforms(n: int, d: int, seed: int) -> jax.Array:
    return jnp.asarray(np.random.default_rng(seed).random((n, d), dtype=np.float32))


def focused_sphere(axis: np.ndarray, beta: float) -> Domain:
    """The sphere in polar coordinates about `axis`, stretched like GGX:
    ``tan(theta / 2) = beta tan(pi y / 2)``, so a lobe of width ~beta around `axis`
    (a glossy lobe around the mirror direction, for ``beta = alpha``) covers all rows
    of cells.  Parameters ``(phi / 2 pi, y)``, Jacobian ``2 pi sin(theta) dtheta/dy``,
    finite everywhere."""
    axis = jnp.asarray(axis, jnp.float32)
    s_axis, t_axis = warp.coordinate_system(axis)

    def theta(y):
        h = 0.5 * math.pi * y
        return 2 * jnp.arctan2(beta * jnp.sin(h), jnp.cos(h)), h

    def to_point(x):
        t, _ = theta(x[..., 1])
        phi = 2 * math.pi * x[..., 0]
        sx, sy, sz = jnp.sin(t) * jnp.cos(phi), jnp.sin(t) * jnp.sin(phi), jnp.cos(t)
        return sx[..., None] * s_axis[None] + sy[..., None] * t_axis[None] + sz[..., None] * axis[None]

    def from_point(p):
        p = jnp.asarray(p)
        # |p - a| = 2 sin(theta / 2), |p + a| = 2 cos(theta / 2): accurate at both poles.
        half_sin = jnp.linalg.norm(p - axis[None], axis=-1)
        half_cos = jnp.linalg.norm(p + axis[None], axis=-1)
        x = jnp.stack(
            [
                jnp.mod(jnp.arctan2(p @ t_axis, p @ s_axis) * (0.5 / math.pi), 1.0),
                jnp.arctan2(half_sin, beta * half_cos) * (2 / math.pi),
            ],
            -1,
        )
        unit = jnp.abs(jnp.linalg.norm(p, axis=-1) - 1) < 1e-3
        return jnp.where(unit[..., None], x, jnp.nan)

    def jacobian(x):
        t, h = theta(x[..., 1])
        dtheta = beta * math.pi / (jnp.cos(h) ** 2 + beta**2 * jnp.sin(h) ** 2)
        return 2 * math.pi * jnp.sin(t) * dtheta

    return Domain(f"sphere(axis={np.round(np.asarray(axis), 3)}, beta={beta})", to_point, from_point, jacobian)


def _open_hemisphere_point(x):
    # The one-sided BSDFs vanish on the horizon itself (they require wo.z > 0), so
    # quadrature nodes there would drop the pdf's limit from inside and cost O(h).
    z = jnp.clip(x[..., 1], 1e-7, 1.0)
    r = jnp.sqrt(1 - z * z)
    phi = 2 * math.pi * x[..., 0]
    return jnp.stack([r * jnp.cos(phi), r * jnp.sin(phi), z], -1)


# The built-in hemisphere with its rim nodes lifted just above the horizon.
OPEN_HEMISPHERE = Domain("open hemisphere", _open_hemisphere_point, HEMISPHERE.from_point, HEMISPHERE.jacobian)


def test_focused_sphere_domain_has_the_sphere_area():
    ones = lambda p: jnp.ones(p.shape[:-1], jnp.float32)  # noqa: E731
    for beta in (0.1, 1.0):
        area = pdf_integral(ones, focused_sphere(direction(40.0, 10.0), beta))
        assert area == pytest.approx(4 * math.pi, rel=1e-5)


# ------------------------------------------------------------------ Fresnel


def fresnel_dielectric_reference(cos_i: np.ndarray, eta: float):
    """Float64 s/p amplitude reflection and transmission coefficients (Hecht)."""
    with np.errstate(divide="ignore", invalid="ignore"):  # grazing: 0/0, masked below
        return _fresnel_dielectric_reference(cos_i, eta)


def _fresnel_dielectric_reference(cos_i: np.ndarray, eta: float):
    inside = cos_i < 0
    n1 = np.where(inside, eta, 1.0)  # index on the incident side
    n2 = np.where(inside, 1.0, eta)
    ci = np.abs(cos_i)
    sin_t2 = (n1 / n2) ** 2 * (1 - ci**2)
    tir = sin_t2 >= 1
    ct = np.sqrt(np.maximum(1 - sin_t2, 0))
    r_s = (n1 * ci - n2 * ct) / (n1 * ci + n2 * ct)
    r_p = (n2 * ci - n1 * ct) / (n2 * ci + n1 * ct)
    t_s = 2 * n1 * ci / (n1 * ci + n2 * ct)
    t_p = 2 * n1 * ci / (n2 * ci + n1 * ct)
    # Transmittance = |t|^2 times the ratio of beam cross-sections and indices.
    factor = (n2 * ct) / (n1 * ci)
    reflectance = np.where(tir, 1.0, 0.5 * (r_s**2 + r_p**2))
    transmittance = np.where(tir, 0.0, 0.5 * factor * (t_s**2 + t_p**2))
    return reflectance, transmittance, np.where(tir, 0.0, ct)


@pytest.mark.parametrize("eta", [1.5, 1.333, 2.419, 1 / 1.5])
def test_fresnel_dielectric_at_normal_incidence_is_the_squared_index_ratio(eta):
    f, cos_t, eta_it, eta_ti = fresnel_dielectric(jnp.asarray([1.0, -1.0], jnp.float32), jnp.float32(eta))
    expected = ((eta - 1) / (eta + 1)) ** 2
    np.testing.assert_allclose(np.asarray(f), [expected, expected], rtol=1e-5)
    np.testing.assert_allclose(np.asarray(cos_t), [-1.0, 1.0], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(eta_it), [eta, 1 / eta], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(eta_it * eta_ti), [1.0, 1.0], rtol=1e-6)


@pytest.mark.parametrize("eta", [1.5, 1 / 1.33])
def test_fresnel_dielectric_matches_reference_and_conserves_energy(eta):
    cos_i = np.linspace(-1, 1, 2001)
    f, cos_t, _, eta_ti = (np.asarray(x, np.float64) for x in fresnel_dielectric(
        jnp.asarray(cos_i, jnp.float32), jnp.full(cos_i.shape, eta, jnp.float32)))
    f_ref, t_ref, ct_ref = fresnel_dielectric_reference(cos_i.astype(np.float32).astype(np.float64), eta)
    # Near the critical angle dF/dcos_t is unbounded and float32 rounding of cos_t
    # shows; elsewhere the agreement is at float32 precision.
    np.testing.assert_allclose(f, f_ref, atol=1e-5)
    np.testing.assert_allclose(f[ct_ref > 0.2], f_ref[ct_ref > 0.2], atol=2e-6)
    # F + T = 1 with T from the transmission amplitudes, away from grazing (where both
    # formulas are 0/0-limits).
    away = np.abs(cos_i) > 1e-3
    np.testing.assert_allclose(f[away] + t_ref[away], 1.0, atol=1e-5)
    # Snell: the refracted cosine, on the other side.
    np.testing.assert_allclose(np.abs(cos_t), ct_ref, atol=1e-5)
    transmits = ct_ref > 0
    assert np.all(np.sign(cos_t[transmits]) == -np.sign(np.where(cos_i[transmits] >= 0, 1, -1)))
    sin_i = np.sqrt(1 - cos_i**2)
    np.testing.assert_allclose(np.sqrt(1 - cos_t[transmits] ** 2), (eta_ti * sin_i)[transmits], atol=2e-4)


def test_fresnel_dielectric_totally_reflects_beyond_the_critical_angle():
    eta = 1.5
    critical = math.asin(1 / eta)  # from inside the glass
    angles = np.array([critical + 1e-3, 0.9, 1.2, math.pi / 2 - 1e-4, math.pi / 2])
    f, cos_t, _, _ = fresnel_dielectric(jnp.asarray(-np.cos(angles), jnp.float32), jnp.float32(eta))
    assert np.all(np.asarray(f) == 1.0) and np.all(np.asarray(cos_t) == 0.0)
    f_below, _, _, _ = fresnel_dielectric(jnp.float32(-math.cos(critical - 1e-2)), jnp.float32(eta))
    assert float(f_below) < 1
    # Grazing incidence reflects fully from outside too; a matched interface never reflects.
    f_grazing, _, _, _ = fresnel_dielectric(jnp.asarray([0.0, 0.5], jnp.float32), jnp.asarray([1.5, 1.0], jnp.float32))
    assert np.asarray(f_grazing).tolist() == [1.0, 0.0]


def fresnel_conductor_reference(cos_i: np.ndarray, eta: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Complex-index Fresnel with numpy complex128: n = eta + i k, exterior index 1."""
    n = eta + 1j * k
    ci = np.abs(cos_i)[:, None].astype(np.complex128)
    sin2 = 1 - ci**2
    ct = np.sqrt(n**2 - sin2) / n  # complex cos(theta_t), n cos_t = sqrt(n^2 - sin^2)
    r_s = (ci - n * ct) / (ci + n * ct)
    r_p = (n * ci - ct) / (n * ci + ct)
    return 0.5 * (np.abs(r_s) ** 2 + np.abs(r_p) ** 2)


@pytest.mark.parametrize("metal", METALS + ("none",))
def test_fresnel_conductor_matches_complex_reference(metal):
    eta, k = (np.asarray(v, np.float64) for v in CONDUCTORS[metal])
    cos_i = np.linspace(0, 1, 1001)
    n = cos_i.size
    f = fresnel_conductor(jnp.asarray(cos_i, jnp.float32), *(jnp.asarray(np.broadcast_to(v, (n, 3)), jnp.float32)
                                                           for v in (eta, k)))
    ref = fresnel_conductor_reference(cos_i.astype(np.float32).astype(np.float64), eta, k)
    np.testing.assert_allclose(np.asarray(f), ref, atol=2e-6)
    if metal == "none":
        assert np.all(np.asarray(f) == 1.0)


def test_fresnel_conductor_reduces_to_the_dielectric_without_absorption():
    cos_i = jnp.linspace(0, 1, 257, dtype=jnp.float32)
    eta = jnp.full((257, 3), 1.5, jnp.float32)
    f_c = fresnel_conductor(cos_i, eta, jnp.zeros_like(eta))
    f_d, _, _, _ = fresnel_dielectric(cos_i, jnp.full((257,), 1.5, jnp.float32))
    np.testing.assert_allclose(np.asarray(f_c), np.broadcast_to(np.asarray(f_d)[:, None], (257, 3)), atol=2e-6)


# ------------------------------------------------------------------ chi-square


def test_diffuse_sampler_passes_chi2_against_its_pdf():
    wi = direction(40.0, 15.0)
    params = lambda n: rows(n, reflectance=(0.2, 0.5, 0.8))  # noqa: E731

    @jax.jit
    def sample(u):
        n = u.shape[0]
        return diffuse.sample(params(n), jnp.broadcast_to(wi, (n, 3)), u[:, 0], u[:, 1:]).wo

    @jax.jit
    def pdf(wo):
        n = wo.shape[0]
        return diffuse.pdf(params(n), jnp.broadcast_to(wi, (n, 3)), wo)

    result = chi2_test(sample, pdf, HEMISPHERE, sample_dim=3)
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()


def reflected_density(wi, wo, alpha):
    """Density of ``reflect(wi, m)`` for visible normals m, on the whole sphere: the
    rough conductor's sampler, including the directions below the horizon that it
    reports as failed samples (and its pdf, one-sided, does not cover)."""
    m = wo + wi
    m = m / jnp.maximum(jnp.linalg.norm(m, axis=-1, keepdims=True), 1e-30)
    cos_im = jnp.sum(wi * m, axis=-1)
    density = microfacet.ggx_visible_pdf(wi, m, alpha) / jnp.where(cos_im > 0, 4 * cos_im, 1)
    return jnp.where(cos_im > 0, density, 0)


@pytest.mark.parametrize("theta_i, alpha", CONDUCTOR_CASES)
def test_rough_conductor_sampler_passes_chi2_against_its_pdf(theta_i, alpha):
    # The sampler's directions cover the sphere (some fall below the horizon and fail),
    # so the histogram is compared on the sphere: against the BSDF's own pdf above the
    # horizon and the reflected visible-normal density below it, which continues it
    # smoothly.  The cells are focused on the mirror direction.
    wi = direction(theta_i, 25.0)

    @jax.jit
    def sample(u):
        n = u.shape[0]
        return rough_conductor.sample(conductor_rows(n, alpha), jnp.broadcast_to(wi, (n, 3)), u[:, 0], u[:, 1:]).wo

    @jax.jit
    def pdf(wo):
        n = wo.shape[0]
        w = jnp.broadcast_to(wi, (n, 3))
        below = reflected_density(w, wo, jnp.full((n,), alpha, jnp.float32))
        return jnp.where(wo[:, 2] > 0, rough_conductor.pdf(conductor_rows(n, alpha), w, wo), below)

    mirror = np.array([-wi[0], -wi[1], wi[2]])
    result = chi2_test(sample, pdf, focused_sphere(mirror, alpha), sample_dim=3)
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()


# ------------------------------------------------------------------ normalisation and energy


def hemisphere_integral(fn, wi: np.ndarray, res: int = 128):
    """Integral of fn(wi (m, 3), wo (m, 3)) -> (m,) over wo on the upper hemisphere."""
    f = jax.jit(lambda wo: fn(jnp.broadcast_to(jnp.asarray(wi), wo.shape), wo))
    return pdf_integral(f, OPEN_HEMISPHERE, res=res)


@pytest.mark.parametrize("theta_i", [0.0, 60.0, 89.0])
def test_diffuse_pdf_integrates_to_one_and_albedo_is_the_reflectance(theta_i):
    reflectance = (0.2, 0.5, 0.8)
    wi = direction(theta_i, 15.0)
    integral = hemisphere_integral(lambda w, o: diffuse.pdf(rows(o.shape[0], reflectance=reflectance), w, o), wi, 32)
    assert integral == pytest.approx(1.0, abs=1e-5)
    for c in range(3):
        albedo = hemisphere_integral(
            lambda w, o: diffuse.eval(rows(o.shape[0], reflectance=reflectance), w, o)[:, c], wi, 32)
        assert albedo == pytest.approx(reflectance[c], abs=1e-5)


WHITE_CASES = [(0.0, 0.1), (60.0, 0.1), (85.0, 0.1), (0.0, 0.5), (70.0, 0.5), (85.0, 0.5)]
WHITE_SAMPLES = 1_000_000


@jax.jit
def _white_conductor_integrands(wi, alpha, wo):
    """(m,) pdf and albedo integrand (eval, red channel) of a white ("none") conductor."""
    n = wo.shape[0]
    params = conductor_rows(n, 0.0, "none") | {"roughness": jnp.broadcast_to(alpha, (n,))}
    w = jnp.broadcast_to(wi, (n, 3))
    return jnp.stack([rough_conductor.pdf(params, w, wo), rough_conductor.eval(params, w, wo)[:, 0]])


@jax.jit
def _white_conductor_samples(wi, alpha, u):
    n = u.shape[0]
    params = conductor_rows(n, 0.0, "none") | {"roughness": jnp.broadcast_to(alpha, (n,))}
    s = rough_conductor.sample(params, jnp.broadcast_to(wi, (n, 3)), u[:, 0], u[:, 1:])
    weight = s.weight[:, 0]
    success = (s.pdf > 0).astype(jnp.float32)
    return jnp.mean(success), jnp.mean(weight), jnp.std(weight), jnp.max(weight)


@functools.lru_cache(maxsize=None)
def white_conductor(theta_i: float, alpha: float) -> dict:
    """Quadratures and sample statistics of the white rough conductor, shared by the tests."""
    wi = jnp.asarray(direction(theta_i, 25.0))
    a = jnp.float32(alpha)
    # 128 cells: at 85 deg the lobe is only ~2 alpha cos(theta_i) wide across the plane of incidence.
    integral = lambda row: pdf_integral(  # noqa: E731
        lambda wo: _white_conductor_integrands(wi, a, wo)[row], OPEN_HEMISPHERE, res=128)
    success, mean, std, top = (float(x) for x in _white_conductor_samples(wi, a, uniforms(WHITE_SAMPLES, 3, seed=3)))
    return {"pdf_integral": integral(0), "albedo": integral(1), "success": success, "mean_weight": mean,
            "std_weight": std, "max_weight": top,
            "success_sigma": math.sqrt(max(success * (1 - success), 1e-6) / WHITE_SAMPLES)}


@pytest.mark.parametrize("theta_i, alpha", WHITE_CASES)
def test_rough_conductor_pdf_integral_is_the_probability_of_a_successful_sample(theta_i, alpha):
    # The pdf covers only directions above the horizon, so it integrates to at most 1;
    # the rest is the probability that reflecting about a visible normal goes below.
    c = white_conductor(theta_i, alpha)
    assert c["pdf_integral"] <= 1 + 1e-4
    assert c["pdf_integral"] == pytest.approx(c["success"], abs=5 * c["success_sigma"] + 2e-4)
    if theta_i == 0.0:
        # At normal incidence the reflection goes below the horizon iff theta_m > 45 deg,
        # and GGX's projected CDF gives P(tan^2 theta_m > 1) = alpha^2 / (1 + alpha^2).
        assert c["pdf_integral"] == pytest.approx(1 / (1 + alpha**2), abs=2e-4)


@pytest.mark.parametrize("theta_i, alpha", WHITE_CASES)
def test_white_rough_conductor_albedo_is_at_most_one_and_matches_its_sampler(theta_i, alpha):
    # "none" has F = 1 exactly: what is missing from 1 is the single-scattering loss.
    c = white_conductor(theta_i, alpha)
    assert c["max_weight"] <= 1 + 1e-5  # F G / G1 with F = 1 and G <= G1
    assert c["mean_weight"] == pytest.approx(c["albedo"], abs=5 * c["std_weight"] / math.sqrt(WHITE_SAMPLES) + 2e-4)
    # So the albedo is at most the probability of a successful sample, itself <= 1 (the
    # GGX tail loses alpha^2 / (1 + alpha^2) even at normal incidence: 1 % at alpha 0.1,
    # 20 % at 0.5; an independent float64 quadrature gives 0.988 and 0.688 there).
    assert c["albedo"] <= c["success"] + 5 * c["success_sigma"] + 2e-4
    assert c["albedo"] > {0.1: 0.88, 0.5: 0.68}[alpha]
    if theta_i == 0.0:
        assert c["albedo"] == pytest.approx({0.1: 0.98829, 0.5: 0.68785}[alpha], abs=2e-4)


# ------------------------------------------------------------------ sample, eval, pdf agree


@pytest.mark.parametrize("name", ["diffuse", "rough_0.1", "rough_0.5", "conductor_mixed"])
def test_sample_weight_and_pdf_match_eval_and_pdf_at_the_sampled_direction(name):
    n = 100_000
    wi = upper_hemisphere(n, seed=5, min_z=0.02)
    if name == "diffuse":
        module, params = diffuse, rows(n, reflectance=(0.2, 0.5, 0.8))
    elif name == "conductor_mixed":
        module = conductor
        params = conductor_rows(n, 0.3, "Au")
        params["roughness"] = jnp.asarray(np.random.default_rng(6).choice([0.0, 0.05, 0.3, 0.9], n), jnp.float32)
    else:
        module, params = rough_conductor, conductor_rows(n, float(name.split("_")[1]), "Au")
    u = uniforms(n, 3, seed=7)
    s = jax.jit(module.sample)(params, wi, u[:, 0], u[:, 1:])
    value = jax.jit(module.eval)(params, wi, s.wo)
    density = jax.jit(module.pdf)(params, wi, s.wo)
    ok = np.asarray(s.pdf > 0) & ~np.asarray(s.delta)
    assert ok.mean() > 0.5
    np.testing.assert_allclose(np.asarray(s.pdf)[ok], np.asarray(density)[ok], rtol=1e-3)
    np.testing.assert_allclose(np.asarray(s.weight)[ok], np.asarray(value / density[:, None])[ok], rtol=1e-3, atol=1e-6)
    # Failed samples carry nothing.
    failed = np.asarray(s.pdf == 0)
    assert np.all(np.asarray(s.weight)[failed] == 0)
    assert np.all(np.asarray(jnp.linalg.norm(s.wo, axis=-1) - 1) < 1e-5)
    if name == "conductor_mixed":
        smooth = np.asarray(params["roughness"] == 0)
        assert np.array_equal(np.asarray(s.delta), smooth)
        assert np.all(np.asarray(value)[smooth] == 0) and np.all(np.asarray(density)[smooth] == 0)


@pytest.mark.parametrize("name", ["diffuse", "rough_0.1", "rough_0.5"])
def test_eval_is_reciprocal(name):
    n = 50_000
    wi, wo = upper_hemisphere(n, seed=8, min_z=0.05), upper_hemisphere(n, seed=9, min_z=0.05)
    if name == "diffuse":
        module, params = diffuse, rows(n, reflectance=(0.2, 0.5, 0.8))
    else:
        module, params = rough_conductor, conductor_rows(n, float(name.split("_")[1]), "Cu")
    f = jax.jit(module.eval)
    forward = np.asarray(f(params, wi, wo)) / np.asarray(wo[:, 2:])
    backward = np.asarray(f(params, wo, wi)) / np.asarray(wi[:, 2:])
    np.testing.assert_allclose(forward, backward, rtol=1e-4, atol=1e-7)
    assert np.all(forward >= 0) and forward.max() > 0


@pytest.mark.parametrize("name", ["diffuse", "rough_conductor", "smooth_conductor"])
def test_one_sided_bsdfs_are_black_below_the_surface(name):
    n = 1000
    module = {"diffuse": diffuse, "rough_conductor": rough_conductor, "smooth_conductor": smooth_conductor}[name]
    params = rows(n, reflectance=(0.5, 0.5, 0.5)) | conductor_rows(n, 0.3)
    up = upper_hemisphere(n, seed=10, min_z=0.01)
    down = up * jnp.asarray([[1.0, 1.0, -1.0]], jnp.float32)
    for wi, wo in ((down, up), (up, down), (down, down)):
        assert np.all(np.asarray(module.eval(params, wi, wo)) == 0)
        assert np.all(np.asarray(module.pdf(params, wi, wo)) == 0)
    u = uniforms(n, 3, seed=11)
    s = module.sample(params, down, u[:, 0], u[:, 1:])
    assert np.all(np.asarray(s.pdf) == 0) and np.all(np.asarray(s.weight) == 0)


# ------------------------------------------------------------------ delta lobes


def test_smooth_conductor_samples_the_mirror_direction_weighted_by_fresnel():
    n = 1000
    wi = upper_hemisphere(n, seed=12)
    params = conductor_rows(n, 0.0, "Au")
    params["specular_reflectance"] = jnp.broadcast_to(jnp.asarray([[0.9, 0.8, 0.7]], jnp.float32), (n, 3))
    u = uniforms(n, 3, seed=13)
    s = jax.jit(conductor.sample)(params, wi, u[:, 0], u[:, 1:])
    assert np.all(np.asarray(s.delta)) and np.all(np.asarray(s.pdf) == 1) and np.all(np.asarray(s.eta) == 1)
    np.testing.assert_allclose(np.asarray(s.wo), np.asarray(wi * jnp.asarray([[-1.0, -1.0, 1.0]], jnp.float32)))
    f = fresnel_conductor(wi[:, 2], params["eta"], params["k"]) * params["specular_reflectance"]
    np.testing.assert_allclose(np.asarray(s.weight), np.asarray(f), rtol=1e-5)
    zero = np.asarray(conductor.eval(params, wi, s.wo)), np.asarray(conductor.pdf(params, wi, s.wo))
    assert np.all(zero[0] == 0) and np.all(zero[1] == 0)


def dielectric_rows(n: int, int_ior: float = 1.5, ext_ior: float = 1.0, dtype=jnp.float32) -> dict:
    return rows(n, dtype, int_ior=int_ior, ext_ior=ext_ior, roughness=0.0)


# cos(theta_i); negative = from inside the glass (critical angle 41.8 deg: cos 0.745).
@pytest.mark.parametrize("cos_i", [1.0, 0.7, 0.2, 0.02, -0.95, -0.8])
def test_dielectric_reflects_with_probability_fresnel_and_refracts_by_snell(cos_i):
    n = 200_000
    eta = 1.5
    wi_one = np.array([math.sqrt(1 - cos_i**2) * math.cos(0.4), math.sqrt(1 - cos_i**2) * math.sin(0.4), cos_i])
    wi = jnp.broadcast_to(jnp.asarray(wi_one, jnp.float32), (n, 3))
    u = uniforms(n, 3, seed=14)
    s = jax.jit(dielectric.sample)(dielectric_rows(n, eta), wi, u[:, 0], u[:, 1:])
    f = float(fresnel_dielectric(jnp.float32(cos_i), jnp.float32(eta))[0])
    reflected = np.asarray(s.wo[:, 2] * wi[:, 2] > 0)
    assert reflected.mean() == pytest.approx(f, abs=5 * math.sqrt(f * (1 - f) / n) + 1e-6)
    assert np.all(np.asarray(s.delta))
    wo, weight, pdf, eta_out = (np.asarray(x) for x in (s.wo, s.weight, s.pdf, s.eta))
    np.testing.assert_allclose(np.linalg.norm(wo, axis=-1), 1.0, atol=1e-6)
    # Reflection: mirror, weight 1, pdf F.
    np.testing.assert_allclose(wo[reflected], (wi_one * [-1, -1, 1])[None].repeat(reflected.sum(), 0), atol=1e-6)
    np.testing.assert_allclose(weight[reflected], 1.0, rtol=1e-6)
    np.testing.assert_allclose(pdf[reflected], f, rtol=1e-6)
    assert np.all(eta_out[reflected] == 1)
    # Refraction: Snell's law n_i sin_i = n_t sin_t in the plane of incidence, on the other
    # side; radiance weight (n_i / n_t)^2; pdf 1 - F; eta = n_t / n_i.
    t = ~reflected
    n_i, n_t = (1.0, eta) if cos_i > 0 else (eta, 1.0)
    if t.any():
        sin_i = math.sqrt(1 - cos_i**2)
        np.testing.assert_allclose(n_t * np.linalg.norm(wo[t, :2], axis=-1), n_i * sin_i, atol=1e-5)
        np.testing.assert_allclose(np.cross(wo[t], wi_one) @ np.array([0, 0, 1.0]), 0, atol=1e-6)
        assert np.all(np.sum(wo[t, :2] * wi_one[None, :2], axis=-1) <= 0)  # tangent flips
        assert np.all(np.sign(wo[t, 2]) == -np.sign(cos_i))
        np.testing.assert_allclose(weight[t], (n_i / n_t) ** 2, rtol=1e-5)
        np.testing.assert_allclose(pdf[t], 1 - f, rtol=1e-5)
        np.testing.assert_allclose(eta_out[t], n_t / n_i, rtol=1e-6)


def test_dielectric_always_reflects_under_total_internal_reflection():
    n = 100_000
    theta = np.random.default_rng(15).uniform(math.asin(1 / 1.5) + 1e-3, math.pi / 2, n)
    wi = jnp.asarray(np.stack([np.sin(theta), np.zeros(n), -np.cos(theta)], -1), jnp.float32)
    u = uniforms(n, 3, seed=16)
    s = jax.jit(dielectric.sample)(dielectric_rows(n), wi, u[:, 0], u[:, 1:])
    assert np.all(np.asarray(s.wo[:, 2]) <= 0) and np.all(np.asarray(s.pdf) == 1)
    np.testing.assert_allclose(np.asarray(s.weight), 1.0)
    assert np.all(np.asarray(dielectric.eval(dielectric_rows(n), wi, s.wo)) == 0)
    assert np.all(np.asarray(dielectric.pdf(dielectric_rows(n), wi, s.wo)) == 0)


def test_index_matched_dielectric_passes_light_straight_through():
    n = 1000
    wi = jnp.concatenate([upper_hemisphere(n // 2, seed=17), -upper_hemisphere(n // 2, seed=18)])
    u = uniforms(n, 3, seed=19)
    s = dielectric.sample(dielectric_rows(n, 1.33, 1.33), wi, u[:, 0], u[:, 1:])
    np.testing.assert_allclose(np.asarray(s.wo), -np.asarray(wi), atol=1e-6)
    np.testing.assert_allclose(np.asarray(s.weight), 1.0)


# ------------------------------------------------------------------ gradients


def fixed_pairs(n: int = 64):
    wi, wo = upper_hemisphere(n, seed=20, min_z=0.1), upper_hemisphere(n, seed=21, min_z=0.1)
    # Keep pairs whose half vector is within the lobe, where the alpha-gradient is large.
    wo = jnp.concatenate([wo[: n // 2], (wi * jnp.asarray([[-1.0, -1.0, 1.0]], jnp.float32) + 0.1 * wo)[n // 2:]])
    return wi, wo / jnp.linalg.norm(wo, axis=-1, keepdims=True)


def float64_central_difference(fn, x: np.ndarray, h: float) -> np.ndarray:
    """d fn(x + t) / dt at t = 0, elementwise in float64 (fn is separable per element)."""
    with jax.enable_x64(True):
        x64 = jnp.asarray(x, jnp.float64)
        return np.asarray(jax.jit(lambda x: (fn(x + h) - fn(x - h)) / (2 * h))(x64))


@pytest.mark.parametrize("alpha", [0.1, 0.5])
def test_rough_conductor_eval_gradients_match_float64_finite_differences(alpha):
    wi, wo = fixed_pairs()
    n = wi.shape[0]
    base = conductor_rows(n, alpha, "Cu")

    def eval_with(name, value):
        params = {key: (value if key == name else v.astype(value.dtype)) for key, v in base.items()}
        return rough_conductor.eval(params, wi.astype(value.dtype), wo.astype(value.dtype))

    for name in ("roughness", "eta", "k"):
        x = np.asarray(base[name])
        # Reverse mode, float32, as the renderer differentiates; each output row depends
        # on its own parameter row (and channel), so the gradient of the sum is elementwise.
        grad = np.asarray(jax.jit(jax.grad(lambda v, name=name: jnp.sum(eval_with(name, v))))(base[name]))
        assert np.all(np.isfinite(grad))
        reduce = (lambda y: jnp.sum(y, axis=-1)) if name == "roughness" else (lambda y: y)
        fd = float64_central_difference(lambda v, name=name, reduce=reduce: reduce(eval_with(name, v)), x, 1e-6)
        scale = np.max(np.abs(fd))
        assert scale > 0
        np.testing.assert_allclose(grad, fd, rtol=2e-3, atol=1e-5 * scale, err_msg=name)


def test_diffuse_eval_gradient_matches_float64_finite_differences():
    wi, wo = fixed_pairs()
    n = wi.shape[0]
    reflectance = jnp.asarray(np.random.default_rng(22).uniform(0, 1, (n, 3)), jnp.float32)

    def eval_with(r):
        return diffuse.eval({"reflectance": r}, wi.astype(r.dtype), wo.astype(r.dtype))

    grad = np.asarray(jax.grad(lambda r: jnp.sum(eval_with(r)))(reflectance))
    fd = float64_central_difference(eval_with, np.asarray(reflectance), 1e-6)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("alpha", [0.1, 0.5])
def test_rough_conductor_sample_weight_has_the_gradient_of_eval_over_the_detached_pdf(alpha):
    n = 256
    wi = upper_hemisphere(n, seed=23, min_z=0.1)
    u = uniforms(n, 3, seed=24)
    base = conductor_rows(n, alpha, "Au")

    def with_alpha(a):
        return {**base, "roughness": a}

    s = jax.jit(rough_conductor.sample)(base, wi, u[:, 0], u[:, 1:])
    ok = np.asarray(s.pdf > 0)

    def sampled(a):
        return rough_conductor.sample(with_alpha(a), wi, u[:, 0], u[:, 1:])

    @jax.jit
    def gradients(a):
        return (
            jax.grad(lambda a: jnp.sum(sampled(a).weight))(a),
            jax.grad(lambda a: jnp.sum(rough_conductor.eval(with_alpha(a), wi, s.wo) / s.pdf[:, None]))(a),
            jax.grad(lambda a: jnp.sum(sampled(a).wo) + jnp.sum(sampled(a).pdf))(a),
        )

    g_weight, g_estimator, g_sampling = (np.asarray(g) for g in gradients(base["roughness"]))
    np.testing.assert_allclose(g_weight[ok], g_estimator[ok], rtol=2e-3, atol=1e-4 * np.abs(g_estimator[ok]).max())
    # Sampling decisions carry no gradient.
    assert np.all(g_sampling == 0)


def test_dielectric_sample_weight_gradient_is_the_lobe_value_derivative_over_its_probability():
    n = 64
    cos_i = np.linspace(-1, 1, n)
    cos_i = cos_i[np.abs(cos_i) > 0.05]
    n = cos_i.size
    wi = jnp.asarray(np.stack([np.sqrt(1 - cos_i**2), np.zeros(n), cos_i], -1), jnp.float32)
    u_lobe = jnp.asarray(np.random.default_rng(25).random(n, dtype=np.float32))
    ior = jnp.full((n,), 1.5, jnp.float32)

    def sample_with(int_ior):
        return dielectric.sample(
            {"int_ior": int_ior, "ext_ior": jnp.ones_like(int_ior)}, wi.astype(int_ior.dtype), u_lobe, None)

    s = sample_with(ior)
    reflected = np.asarray(s.wo[:, 2] * wi[:, 2] > 0)
    grad = np.asarray(jax.jit(jax.grad(lambda v: jnp.sum(sample_with(v).weight[:, 0])))(ior))

    def lobe_value(int_ior):
        f, _, _, eta_ti = fresnel_dielectric(wi[:, 2].astype(int_ior.dtype), int_ior)
        return jnp.where(jnp.asarray(reflected), f, (1 - f) * eta_ti**2)

    fd = float64_central_difference(lobe_value, np.asarray(ior), 1e-6) / np.asarray(s.pdf, np.float64)
    np.testing.assert_allclose(grad, fd, rtol=1e-3, atol=1e-5)
    assert np.any(grad != 0)


# ------------------------------------------------------------------ robustness


def hard_cases():
    """Every combination of grazing / normal / below / antipodal directions, roughness
    from 0 (smooth) through float32-vanishing to 1, and extreme uniforms."""
    dirs = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0], [0.6, 0, 0.8], [-0.6, 0, 0.8], [0, 0.6, -0.8], [-1, 0, 0],
                     [0, 0, -1]], np.float32)
    alphas = np.array([0.0, 1e-9, 1e-6, 1e-4, 1e-3, 0.05, 1.0], np.float32)
    us = np.array([[0, 0, 0], [0.5, 0.5, 0.5], [1 - 2**-24] * 3, [0.999, 0.0, 1 - 2**-24]], np.float32)
    grid = np.array(np.meshgrid(*(range(len(a)) for a in (dirs, dirs, alphas, us)))).reshape(4, -1)
    return tuple(jnp.asarray(a[g]) for a, g in zip((dirs, dirs, alphas, us), grid))


@pytest.mark.parametrize("name", ["diffuse", "conductor", "rough_conductor", "dielectric"])
def test_no_nans_in_values_or_gradients_at_grazing_angles_and_tiny_roughness(name):
    wi, wo, alpha, u = hard_cases()
    n = wi.shape[0]
    module = {"diffuse": diffuse, "conductor": conductor, "rough_conductor": rough_conductor,
              "dielectric": dielectric}[name]
    params = (rows(n, reflectance=(0.5, 0.6, 0.7)) | conductor_rows(n, 0.0, "Al")
              | rows(n, int_ior=1.5, ext_ior=1.0))
    params["roughness"] = alpha
    params["int_ior"] = jnp.where(alpha > 0.5, 1.0, 1.5)  # include the matched interface

    def total(params, wi, wo):
        s = module.sample(params, wi, u[:, 0], u[:, 1:])
        return (jnp.sum(module.eval(params, wi, wo)) + jnp.sum(module.pdf(params, wi, wo))
                + jnp.sum(s.weight) + jnp.sum(s.wo) + jnp.sum(s.pdf) + jnp.sum(s.eta))

    value, grads = jax.jit(jax.value_and_grad(total, argnums=(0, 1, 2)))(params, wi, wo)
    assert np.isfinite(float(value))
    for leaf in jax.tree_util.tree_leaves(grads):
        assert np.all(np.isfinite(np.asarray(leaf)))
    s = module.sample(params, wi, u[:, 0], u[:, 1:])
    for leaf in jax.tree_util.tree_leaves(s):
        assert np.all(np.isfinite(np.asarray(leaf)))
    assert np.all(np.asarray(s.pdf) >= 0) and np.all(np.asarray(s.weight) >= 0)
