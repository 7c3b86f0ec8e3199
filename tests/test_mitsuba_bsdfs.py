"""Mitsuba-compatible material options: the Beckmann distribution (its visible-normal
sampler against its pdf, normalisation, inverse, energy), separable vs correlated
shadowing, rough conductor and ``model: mitsuba`` rough plastic values against numbers
verified with Mitsuba 3, sample weights against eval / pdf, finiteness at grazing
angles and tiny alpha, and the scene loader's new keys."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrt.bsdfs import beckmann, distribution, plastic, rough_conductor
from jaxrt.bsdfs.specular_albedo import mitsuba_plastic_tables, specular_albedo
from jaxrt.errors import SceneError
from jaxrt.materials import pack_materials
from jaxrt.scene import load_description
from jaxrt.testing import Domain, chi2_test, pdf_integral
from jaxrt.testing.directions import direction

# (theta_i in degrees, alpha): narrow to wide lobes, normal to grazing views.
VISIBLE_CASES = [(30.0, 0.05), (70.0, 0.3), (0.0, 1.0), (89.9, 0.1), (85.0, 1.0)]

# The (wi, wo) pairs, as (theta, phi) in degrees, of the Mitsuba reference values.
PAIRS = [((30, 0), (40, 180)), ((60, 10), (20, 200)), ((75, 0), (75, 170)), ((10, 0), (50, 90))]

# Mitsuba 3 (llvm_ad_rgb), `roughconductor` with material `none` (F = 1), isotropic
# alpha, sample_visible: bsdf.eval(ctx, si, wo) (grey, so one channel) and bsdf.pdf at
# the PAIRS, si.wi = wi, si.sh_frame = +z.  Mitsuba's G is separable, and its Beckmann
# G1 is Walter's rational fit (up to 0.34 % off the exact G1 used here).
MITSUBA_CONDUCTOR = {
    ("ggx", 0.1): ([2.98579, 0.0946862, 0.262392, 0.0207425], [2.99104, 0.0947176, 0.271231, 0.0208159]),
    ("ggx", 0.3): ([0.860596, 0.337349, 0.56433, 0.102762], [0.87402, 0.338352, 0.705746, 0.105947]),
    ("beckmann", 0.1): ([4.33972, 2.35148e-05, 0.000955645, 9.42786e-10], [4.33972, 2.35148e-05, 0.000955645,
                                                                            9.42786e-10]),
    ("beckmann", 0.3): ([0.952148, 0.499749, 1.19416, 0.102607], [0.952148, 0.499749, 1.24084, 0.102607]),
}
# Mitsuba 3 `roughplastic`, int_ior 1.49, ext_ior 1, diffuse_reflectance (0.2, 0.5, 0.8),
# nonlinear false: eval (RGB) and pdf at the PAIRS.
MITSUBA_ROUGH_PLASTIC = {
    ("ggx", 0.1): (
        [[0.168781, 0.235004, 0.301227], [0.0559154, 0.133497, 0.211078], [0.0715177, 0.0861776, 0.100837],
         [0.0374489, 0.092395, 0.147341]], [0.464767, 0.264711, 0.15216, 0.190707]),
    ("ggx", 0.3): (
        [[0.0688859, 0.11833, 0.167775], [0.0534671, 0.111252, 0.169037], [0.140846, 0.152923, 0.165001],
         [0.0313966, 0.0724114, 0.113426]], [0.307712, 0.30703, 0.289552, 0.195914]),
    ("beckmann", 0.1): (
        [[0.228504, 0.299537, 0.37057], [0.0554733, 0.138682, 0.22189], [0.0101627, 0.0250695, 0.0399764],
         [0.0392919, 0.0982298, 0.157168]], [0.562545, 0.250074, 0.0502791, 0.189335]),
    ("beckmann", 0.3): (
        [[0.0817127, 0.144665, 0.207617], [0.0711726, 0.144725, 0.218278], [0.291278, 0.306691, 0.322104],
         [0.0388146, 0.0909656, 0.143117]], [0.301854, 0.33461, 0.448926, 0.196918]),
}
# Mitsuba 3 smooth `plastic`, same parameters: the diffuse eval and pdf at the PAIRS.
MITSUBA_SMOOTH_PLASTIC = (
    [[0.0492273, 0.123068, 0.196909], [0.0577348, 0.144337, 0.230939], [0.010169, 0.0254225, 0.0406761],
     [0.0408591, 0.102148, 0.163436]], [0.224981, 0.250969, 0.049309, 0.189344])


pytestmark = pytest.mark.usefixtures("strict_promotion")




def pair_directions() -> tuple[jax.Array, jax.Array]:
    wi = np.stack([direction(*a) for a, _ in PAIRS])
    wo = np.stack([direction(*b) for _, b in PAIRS])
    return jnp.asarray(wi), jnp.asarray(wo)


def rows(n: int, **values) -> dict:
    """n identical rows; ints become int32 codes, everything else float32."""
    out = {}
    for name, v in values.items():
        dtype = jnp.int32 if isinstance(v, int) and not isinstance(v, bool) else jnp.float32
        v = np.asarray(v)
        out[name] = jnp.asarray(np.broadcast_to(v, (n,) + v.shape), dtype)
    return out


def lobe_rows(n: int, alpha: float, dist: str, shadowing: str) -> dict:
    return rows(n, roughness=alpha, distribution=distribution.DISTRIBUTIONS.index(dist),
                shadowing=distribution.SHADOWINGS.index(shadowing))


def white_conductor(n: int, alpha: float, dist: str, shadowing: str) -> dict:
    return rows(n, eta=(0.0, 0.0, 0.0), k=(1.0, 1.0, 1.0), specular_reflectance=(1.0, 1.0, 1.0)) | lobe_rows(
        n, alpha, dist, shadowing)


def mitsuba_plastic(n: int, alpha: float, dist: str, shadowing: str = "separable") -> dict:
    table, internal = mitsuba_plastic_tables(1.49, alpha, distribution.DISTRIBUTIONS.index(dist),
                                             distribution.SHADOWINGS.index(shadowing))
    return rows(n, reflectance=(0.2, 0.5, 0.8), int_ior=1.49, ext_ior=1.0, model=plastic.MITSUBA,
                transmittance=table, internal_reflectance=internal) | lobe_rows(n, alpha, dist, shadowing)


def focused_hemisphere(beta: float) -> Domain:
    """The +z hemisphere in ``(phi / 2 pi, y)`` with ``tan(theta) = beta tan(pi y / 2)``,
    so a lobe of width ~beta spreads over all rows of cells."""

    def to_point(x):
        t = jnp.arctan2(beta * jnp.sin(0.5 * math.pi * x[..., 1]), jnp.cos(0.5 * math.pi * x[..., 1]))
        phi = 2 * math.pi * x[..., 0]
        return jnp.stack([jnp.sin(t) * jnp.cos(phi), jnp.sin(t) * jnp.sin(phi), jnp.maximum(jnp.cos(t), 0)], -1)

    def from_point(p):
        p = jnp.asarray(p)
        s = jnp.sqrt(p[..., 0] ** 2 + p[..., 1] ** 2)
        return jnp.stack([jnp.mod(jnp.arctan2(p[..., 1], p[..., 0]) * (0.5 / math.pi), 1.0),
                          jnp.arctan2(s, beta * p[..., 2]) * (2 / math.pi)], -1)

    def jacobian(x):
        h = 0.5 * math.pi * x[..., 1]
        t = jnp.arctan2(beta * jnp.sin(h), jnp.cos(h))
        dtheta = 0.5 * math.pi * beta / (jnp.cos(h) ** 2 + beta**2 * jnp.sin(h) ** 2)
        return 2 * math.pi * jnp.sin(t) * dtheta

    return Domain("focused hemisphere", to_point, from_point, jacobian)


# ------------------------------------------------------------------ Beckmann sampling


@pytest.mark.parametrize("theta_i, alpha", VISIBLE_CASES)
def test_beckmann_visible_normal_sampler_passes_chi2_against_its_pdf(theta_i, alpha):
    wi = direction(theta_i, 25.0)

    @jax.jit
    def sample(u):
        return beckmann.sample_beckmann_visible(jnp.broadcast_to(wi, (u.shape[0], 3)), alpha, u)

    @jax.jit
    def pdf(m):
        return beckmann.beckmann_visible_pdf(jnp.broadcast_to(wi, m.shape), m, alpha)

    result = chi2_test(sample, pdf, focused_hemisphere(alpha), sample_count=500_000)
    assert result.passed(test_count=len(VISIBLE_CASES)), result.summary()
    assert abs(result.pdf_integral - 1) < 2e-3


@pytest.mark.parametrize("theta_i, alpha", VISIBLE_CASES + [(89.99, 0.5)])
def test_beckmann_visible_pdf_integrates_to_one_and_d_is_normalised(theta_i, alpha):
    wi = direction(theta_i, 40.0)
    domain = focused_hemisphere(alpha)
    visible = pdf_integral(jax.jit(lambda m: beckmann.beckmann_visible_pdf(jnp.broadcast_to(wi, m.shape), m, alpha)),
                           domain, res=64)
    projected = pdf_integral(jax.jit(lambda m: beckmann.beckmann_d(m, alpha) * m[..., 2]), domain, res=64)
    assert abs(visible - 1) < 2e-3 and abs(projected - 1) < 2e-3


@pytest.mark.parametrize("theta_i, alpha", VISIBLE_CASES)
def test_beckmann_visible_normal_inverse_round_trips(theta_i, alpha):
    wi = jnp.broadcast_to(direction(theta_i, 70.0), (20_000, 3))
    u = jnp.asarray(np.random.default_rng(3).uniform(0.001, 0.999, (20_000, 2)), jnp.float32)
    m = beckmann.sample_beckmann_visible(wi, alpha, u)
    back = beckmann.beckmann_visible_to_square(wi, m, alpha)
    np.testing.assert_allclose(np.asarray(back), np.asarray(u), atol=2e-4)


def exact_beckmann_g1(tan_theta: np.ndarray, alpha: float) -> np.ndarray:
    a = 1 / (alpha * tan_theta)
    lam = np.array([(math.erf(x) - 1) / 2 + math.exp(-x * x) / (2 * x * math.sqrt(math.pi)) for x in a])
    return 1 / (1 + lam)


def test_beckmann_g1_is_the_exact_smith_term_and_close_to_mitsubas_fit():
    theta = np.radians(np.linspace(1, 89.5, 200))
    for alpha in (0.1, 0.5, 1.0):
        w = jnp.asarray(np.stack([np.sin(theta), 0 * theta, np.cos(theta)], -1), jnp.float32)
        g1 = np.asarray(beckmann.beckmann_g1(w, jnp.asarray([[0.0, 0.0, 1.0]], jnp.float32), alpha))
        exact = exact_beckmann_g1(np.tan(theta), alpha)
        np.testing.assert_allclose(g1, exact, rtol=2e-5, atol=1e-6)
        a = 1 / (alpha * np.tan(theta))
        walter = np.where(a >= 1.6, 1, (3.535 * a + 2.181 * a * a) / (1 + 2.276 * a + 2.577 * a * a))
        assert np.max(np.abs(walter / exact - 1)) < 3.5e-3  # the module docstring's 0.34 %


# ------------------------------------------------------------------ rough conductor


@pytest.mark.parametrize("dist, alpha", list(MITSUBA_CONDUCTOR))
def test_separable_rough_conductor_matches_mitsuba(dist, alpha):
    wi, wo = pair_directions()
    params = white_conductor(len(PAIRS), alpha, dist, "separable")
    value, density = rough_conductor.eval(params, wi, wo), rough_conductor.pdf(params, wi, wo)
    ref_value, ref_pdf = (np.asarray(a) for a in MITSUBA_CONDUCTOR[(dist, alpha)])
    rtol = 2e-4 if dist == "ggx" else 7e-3  # Mitsuba's Beckmann G1 is a fit (per G1 factor 0.34 %)
    np.testing.assert_allclose(np.asarray(value), np.broadcast_to(ref_value[:, None], (4, 3)), rtol=rtol)
    np.testing.assert_allclose(np.asarray(density), ref_pdf, rtol=rtol / 2 + 1e-4)


@pytest.mark.parametrize("dist", distribution.DISTRIBUTIONS)
def test_correlated_shadowing_is_one_over_one_plus_both_lambdas(dist):
    wi, wo = pair_directions()
    corr = white_conductor(len(PAIRS), 0.3, dist, "correlated")
    sep = white_conductor(len(PAIRS), 0.3, dist, "separable")
    m = (wi + wo) / jnp.linalg.norm(wi + wo, axis=-1, keepdims=True)
    g1_i, g1_o = (np.asarray(distribution.g1(sep, w, m), np.float64) for w in (wi, wo))
    # 1 / (1 + L_i + L_o) with 1 + L = 1 / G1.
    expected = 1 / (1 / g1_i + 1 / g1_o - 1)
    np.testing.assert_allclose(np.asarray(distribution.g(corr, wi, wo, m)), expected, rtol=1e-5)
    ratio = np.asarray(rough_conductor.eval(corr, wi, wo))[:, 0] / np.asarray(rough_conductor.eval(sep, wi, wo))[:, 0]
    np.testing.assert_allclose(ratio, expected / (g1_i * g1_o), rtol=1e-5)
    assert np.all(ratio >= 1)


@pytest.mark.parametrize("dist, shadowing", [("beckmann", "correlated"), ("beckmann", "separable"),
                                             ("ggx", "separable")])
def test_rough_conductor_sample_weight_is_eval_over_pdf_and_white_albedo_is_at_most_one(dist, shadowing):
    n = 100_000
    rng = np.random.default_rng(5)
    z = rng.uniform(0.02, 1, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    wi = jnp.asarray(np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], -1), jnp.float32)
    params = white_conductor(n, 0.5, dist, shadowing)
    params["roughness"] = jnp.asarray(rng.choice([0.05, 0.3, 1.0], n), jnp.float32)
    u = jnp.asarray(rng.random((n, 3), dtype=np.float32))
    s = jax.jit(rough_conductor.sample)(params, wi, u[:, 0], u[:, 1:])
    value = jax.jit(rough_conductor.eval)(params, wi, s.wo)
    density = jax.jit(rough_conductor.pdf)(params, wi, s.wo)
    ok = np.asarray(s.pdf > 0)
    assert ok.mean() > 0.7
    np.testing.assert_allclose(np.asarray(s.pdf)[ok], np.asarray(density)[ok], rtol=1e-3)
    np.testing.assert_allclose(np.asarray(s.weight)[ok], np.asarray(value / density[:, None])[ok], rtol=2e-3, atol=1e-6)
    # White furnace: a weight is F G / G1(wi) <= 1 for a white conductor.
    assert np.all(np.asarray(s.weight) <= 1 + 1e-5)


def test_beckmann_rough_conductor_albedo_matches_its_sampler_and_is_at_most_one():
    # E = int f cos dwo (Gauss-Legendre quadrature over the sampler) = mean weight (MC).
    for theta_i in (0.0, 60.0, 85.0):
        n = 200_000
        wi = jnp.broadcast_to(direction(theta_i), (n, 3))
        params = white_conductor(n, 0.4, "beckmann", "correlated")
        u = jnp.asarray(np.random.default_rng(9).random((n, 3), dtype=np.float32))
        mc = float(jnp.mean(rough_conductor.sample(params, wi, u[:, 0], u[:, 1:]).weight[:, 0]))
        # F = 1 (eta -> infinity dielectric is not F = 1; use the tabulator's reflection at huge eta).
        quad = specular_albedo(np.array([math.cos(math.radians(theta_i))]), 1e6, 0.4, 1, 0)[0]
        assert mc <= 1 and quad <= 1
        assert abs(mc - quad) < 5e-3, (theta_i, mc, quad)


# ------------------------------------------------------------------ rough plastic, model: mitsuba


@pytest.mark.parametrize("dist, alpha", list(MITSUBA_ROUGH_PLASTIC))
def test_mitsuba_rough_plastic_eval_and_pdf_match_mitsuba(dist, alpha):
    wi, wo = pair_directions()
    params = mitsuba_plastic(len(PAIRS), alpha, dist)
    ref_value, ref_pdf = (np.asarray(a) for a in MITSUBA_ROUGH_PLASTIC[(dist, alpha)])
    np.testing.assert_allclose(np.asarray(plastic.eval(params, wi, wo)), ref_value, rtol=2e-3)
    np.testing.assert_allclose(np.asarray(plastic.pdf(params, wi, wo)), ref_pdf, rtol=3e-3)


def test_smooth_plastic_already_matches_mitsuba_with_either_model():
    wi, wo = pair_directions()
    ref_value, ref_pdf = (np.asarray(a) for a in MITSUBA_SMOOTH_PLASTIC)
    for model in (plastic.JAXRT, plastic.MITSUBA):
        params = rows(4, reflectance=(0.2, 0.5, 0.8), int_ior=1.49, ext_ior=1.0, model=model,
                      transmittance=np.ones(64), internal_reflectance=0.0) | lobe_rows(4, 0.0, "ggx", "separable")
        # Mitsuba's Fdr is a polynomial fit; this one is exact quadrature (0.12 % apart at eta 1.49).
        np.testing.assert_allclose(np.asarray(plastic.eval(params, wi, wo)), ref_value, rtol=1.5e-3)
        np.testing.assert_allclose(np.asarray(plastic.pdf(params, wi, wo)), ref_pdf, rtol=1e-5)


def test_mitsuba_rough_plastic_sample_weight_is_eval_over_pdf():
    n = 50_000
    rng = np.random.default_rng(11)
    z = rng.uniform(0.02, 1, n)
    wi = jnp.asarray(np.stack([np.sqrt(1 - z * z), 0 * z, z], -1), jnp.float32)
    params = mitsuba_plastic(n, 0.3, "beckmann")
    u = jnp.asarray(rng.random((n, 3), dtype=np.float32))
    s = jax.jit(plastic.sample)(params, wi, u[:, 0], u[:, 1:])
    value = jax.jit(plastic.eval)(params, wi, s.wo)
    density = jax.jit(plastic.pdf)(params, wi, s.wo)
    ok = np.asarray(s.pdf > 0)
    assert ok.mean() > 0.9 and not np.any(np.asarray(s.delta))
    np.testing.assert_allclose(np.asarray(s.pdf)[ok], np.asarray(density)[ok], rtol=1e-3)
    np.testing.assert_allclose(np.asarray(s.weight)[ok], np.asarray(value / density[:, None])[ok], rtol=2e-3, atol=1e-6)
    # Energy: the mean weight of a (0.2, 0.5, 0.8) base under the coat stays below 1.
    assert np.all(np.asarray(jnp.mean(s.weight, axis=0)) < 1)


def test_mitsuba_tables_are_rough_transmittance_and_internal_reflectance():
    table, internal = mitsuba_plastic_tables(1.5, 0.2, 0, 1)
    assert table.shape == (64,) and np.all((table > 0) & (table < 1))
    # Near normal incidence the rough transmittance approaches the smooth 1 - F(0) = 0.96.
    assert abs(table[-1] - 0.96) < 5e-3
    assert 0.4 < internal < 0.7


# ------------------------------------------------------------------ finiteness


def test_no_nans_at_grazing_angles_and_tiny_alpha_for_every_option():
    dirs = np.array([[0, 0, 1], [1, 0, 0], [0.6, 0, 0.8], [-0.6, 0, 0.8], [0, 0.6, -0.8],
                     [0.9999, 0, 0.0141]], np.float32)
    alphas = np.array([0.0, 1e-6, 1e-4, 0.05, 1.0, 2.0], np.float32)
    us = np.array([[0, 0, 0], [0.5, 0.5, 0.5], [1 - 2**-24] * 3, [0.999, 1e-7, 1 - 2**-24]], np.float32)
    grid = np.array(np.meshgrid(*(range(len(a)) for a in (dirs, dirs, alphas, us)))).reshape(4, -1)
    wi, wo, alpha, u = (jnp.asarray(a[g]) for a, g in zip((dirs, dirs, alphas, us), grid))
    # Every (distribution, shadowing) pair meets every case of the other three axes.
    code = (grid[0] + grid[1] + grid[3]) % 4
    dist, shadowing = jnp.asarray(code % 2, jnp.int32), jnp.asarray(code // 2, jnp.int32)
    n = wi.shape[0]
    table, internal = mitsuba_plastic_tables(1.5, 0.2, 1, 1)
    params = rows(n, eta=(0.2, 0.9, 1.1), k=(3.9, 2.4, 2.1), specular_reflectance=(1.0, 1.0, 1.0),
                  reflectance=(0.5, 0.6, 0.7), int_ior=1.5, ext_ior=1.0, model=plastic.MITSUBA,
                  transmittance=table, internal_reflectance=internal)
    params |= {"roughness": alpha, "distribution": dist, "shadowing": shadowing}
    for module in (rough_conductor, plastic):
        def total(params, wi, wo, module=module):
            s = module.sample(params, wi, u[:, 0], u[:, 1:])
            value = (jnp.sum(module.eval(params, wi, wo)) + jnp.sum(module.pdf(params, wi, wo))
                     + jnp.sum(s.weight) + jnp.sum(s.wo) + jnp.sum(s.pdf))
            return value, s

        # The samples come out of the same program as the gradients: one compile a
        # module instead of a second one for sample alone.
        (value, s), grads = jax.jit(jax.value_and_grad(total, argnums=(0, 1, 2), has_aux=True, allow_int=True))(
            params, wi, wo)
        assert np.isfinite(float(value)), module.__name__
        for leaf in jax.tree_util.tree_leaves(grads):
            if jnp.issubdtype(leaf.dtype, jnp.floating):
                assert np.all(np.isfinite(np.asarray(leaf))), module.__name__
        assert all(np.all(np.isfinite(np.asarray(leaf))) for leaf in jax.tree_util.tree_leaves(s))
        assert np.all(np.asarray(s.pdf) >= 0) and np.all(np.asarray(s.weight) >= 0)


# ------------------------------------------------------------------ scene loader


def scene_with(**material) -> dict:
    return {
        "camera": {"look_at": {"origin": [0, 0, 5], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "materials": {"m": material},
        "shapes": [{"type": "rectangle", "material": "m"}],
    }


def test_loader_accepts_the_new_keys_and_packs_them_as_arrays():
    desc = load_description(scene_with(type="plastic", roughness=0.2, distribution="beckmann",
                                       shadowing="separable", model="mitsuba"))
    mat = desc.materials["m"] if isinstance(desc.materials, dict) else desc.materials[0]
    assert mat.params["distribution"] == "beckmann" and mat.params["model"] == "mitsuba"
    table, kinds, _ = pack_materials([mat])
    p = table.params["plastic"]
    assert int(p["distribution"][0]) == distribution.BECKMANN and int(p["shadowing"][0]) == distribution.SEPARABLE
    assert int(p["model"][0]) == plastic.MITSUBA and p["transmittance"].shape == (1, 64)
    np.testing.assert_allclose(np.asarray(p["transmittance"][0]), mitsuba_plastic_tables(1.49 / 1.000277, 0.2, 1, 1)[0],
                               rtol=1e-6)
    default = load_description(scene_with(type="conductor", roughness=0.1))
    mat = default.materials["m"] if isinstance(default.materials, dict) else default.materials[0]
    assert mat.params["distribution"] == "ggx" and mat.params["shadowing"] == "correlated"


@pytest.mark.parametrize("kind, key, value", [("conductor", "distribution", "phong"),
                                              ("plastic", "shadowing", "correlatd"),
                                              ("plastic", "model", "pbrt"),
                                              ("conductor", "model", "mitsuba"),
                                              ("dielectric", "distribution", "ggx")])
def test_loader_rejects_bad_values_naming_the_key(kind, key, value):
    with pytest.raises(SceneError) as e:
        load_description(scene_with(type=kind, roughness=0.1, **{key: value}))
    assert f"materials.m.{key}" in str(e.value)
