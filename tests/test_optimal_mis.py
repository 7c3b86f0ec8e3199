"""Optimal MIS weights (``mis: optimal``, jaxrt/integrators/optimal_mis.py).

- The direct estimator is unbiased for *any* alpha: a scene with every kind of
  sample it treats apart (area triangles, a sphere light, a delta point light, a
  constant sky, a rough conductor, a smooth plastic with its delta coat), rendered
  with random alpha and with the alpha the render learns, agrees with the power
  heuristic within the renders' own standard errors, region by region.
- Where f is a combination of the techniques' densities the estimator has no
  variance: a diffuse cube under a constant sky sampled uniformly has
  ``f = rho L p_bsdf``, so alpha = (0, rho L) makes every sample exact, and the
  statistics a render gathers solve to that alpha.
- NEE's density of a direction (every light it meets) integrates to the
  probability of choosing a continuous light, and the solver recovers the
  coefficients of an exactly linear integrand.
- Scenes it cannot weight are refused with the reason.
"""

from __future__ import annotations

import dataclasses
import math
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.errors import JaxrtInputError
from jaxrt.integrators import optimal_mis
from jaxrt.integrators.path_refill import path_film
from jaxrt.sampling.rng import base_key

Z = 4.5
W = H = 16
# One program per scene structure, whatever the sample count and alpha.
_path_film = jax.jit(path_film, static_argnums=1)


def _mixed(mis):
    return {
        "camera": {"fov": 50, "look_at": {"origin": [0.2, 0.1, 3], "target": [0.2, 0.1, 0], "up": [0, 1, 0]}},
        "film": {"width": W, "height": H, "spp": 16},
        "integrator": {"type": "path", "mis": mis, "rr": "off", "max_depth": 3},
        "materials": {
            "gold": {"type": "conductor", "material": "Au", "roughness": 0.2},
            "coat": {"type": "plastic", "reflectance": [0.5, 0.3, 0.2], "roughness": 0.0},
            "black": {"type": "diffuse", "reflectance": 0.0},
        },
        "shapes": [
            {"type": "rectangle", "material": "gold", "transform": [{"translate": [-0.6, 0, 0]}]},
            {"type": "rectangle", "material": "coat", "transform": [{"translate": [1.0, 0, 0]}]},
            {"type": "sphere", "center": [0.6, 0.9, 1.0], "radius": 0.2, "subdivisions": 3, "material": "black",
             "emitter": {"type": "area", "radiance": 6.0}},
            {"type": "rectangle", "material": "black", "emitter": {"type": "area", "radiance": 3.0},
             "transform": [{"scale": 0.3}, {"rotate": {"axis": [1, 0, 0], "angle": 180}}, {"translate": [-0.5, 0.6, 1.4]}]},
        ],
        "emitters": [{"type": "point", "position": [0.4, -0.6, 1.0], "intensity": 0.6},
                     {"type": "constant", "radiance": 0.2}],
    }


def _cube(albedo, mis="optimal"):
    return {
        "camera": {"fov": 20, "look_at": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": 12, "height": 12, "spp": 16},
        "integrator": {"type": "path", "mis": mis, "rr": "off", "max_depth": 2},
        "materials": {"m": {"type": "diffuse", "reflectance": albedo}},
        "shapes": [{"type": "cube", "material": "m", "transform": [{"rotate": {"axis": [0, 1, 0], "angle": 30}}]}],
        "emitters": [{"type": "constant", "radiance": 1}],
    }


def _moments(scene, spec, seed, spp):
    """Per-pixel mean and variance of the mean (H, W, 3) of `spp` samples, alpha as the scene holds it."""
    first, second, _ = _path_film(scene, spec, base_key(seed), 0, spp)
    first, second = np.asarray(first, np.float64)[:, :3], np.asarray(second, np.float64)
    mean = first / spp
    var = np.maximum(second / spp - mean**2, 0.0) / (spp - 1)
    shape = (spec.height, spec.width, 3)
    return mean.reshape(shape), var.reshape(shape)


def _with_alpha(cs, alpha):
    integrator = {**cs.scene.integrator, "mis_alpha": jnp.asarray(alpha, jnp.float32)}
    return dataclasses.replace(cs.scene, integrator=integrator)


def _assert_agree(a, b, label):
    """Means of the four quadrants and of the whole image agree within Z standard errors."""
    (ma, va), (mb, vb) = a, b
    h, w = ma.shape[0] // 2, ma.shape[1] // 2
    regions = [np.s_[:h, :w], np.s_[:h, w:], np.s_[h:, :w], np.s_[h:, w:], np.s_[:, :]]
    for region in regions:
        n = ma[region].shape[0] * ma[region].shape[1]
        diff = ma[region].mean(axis=(0, 1)) - mb[region].mean(axis=(0, 1))
        se = np.sqrt(va[region].sum(axis=(0, 1)) + vb[region].sum(axis=(0, 1))) / n
        assert np.all(np.abs(diff) <= Z * se + 1e-7), (label, region, diff, se)


@pytest.fixture(scope="module")
def mixed():
    return jaxrt.load_scene(_mixed("optimal")), jaxrt.load_scene(_mixed("power"))


def test_mixed_scene_has_a_weight_per_light_and_for_the_delta_lights(mixed):
    optimal, _ = mixed
    # Two area triangles, the sphere light and the sky, the point light, the BSDF.
    assert optimal.spec.optimal_mis == 6
    assert optimal.scene.integrator["mis_alpha"].shape == (W * H, 6, 3)


def test_direct_estimator_is_unbiased_for_random_alpha(mixed):
    optimal, power = mixed
    reference = _moments(power.scene, power.spec, 11, 256)
    rng = np.random.default_rng(0)
    for scale in (0.3, 3.0):  # weights of the pixels' scale, and ten times that
        alpha = rng.normal(0.0, scale, (W * H, optimal.spec.optimal_mis, 3))
        estimate = _moments(_with_alpha(optimal, alpha), optimal.spec, 12, 256)
        assert np.all(np.isfinite(estimate[0]))
        _assert_agree(estimate, reference, f"alpha scale {scale}")
        # The control terms did act: random weights add variance.
        assert estimate[1].sum() > reference[1].sum()


def test_learned_alpha_stays_unbiased(mixed):
    optimal, power = mixed
    r = jaxrt.render(optimal, 256, seed=13, progress=False)
    reference = _moments(power.scene, power.spec, 11, 256)
    _assert_agree((r.image.astype(np.float64), r.variance.astype(np.float64)), reference, "learned")


def test_zero_alpha_is_the_balance_heuristic_where_one_light_hides_another():
    """With alpha = 0 the estimator is the balance heuristic's, sample for sample,
    also where a small light hangs below a large one: a light sample of the large
    light behind it is blocked and adds nothing, so contributions are weighted
    against the light a sample reaches, not against every light the direction
    crosses (which biased them)."""
    def scene(mis):
        return {
            "camera": {"fov": 60, "look_at": {"origin": [0, 1.0, 2.5], "target": [0, 0, 0], "up": [0, 1, 0]}},
            "film": {"width": 12, "height": 12, "spp": 8},
            "integrator": {"type": "path", "mis": mis, "rr": "off", "max_depth": 2},
            "materials": {"white": {"type": "diffuse", "reflectance": 0.6}, "black": {"type": "diffuse", "reflectance": 0.0}},
            "shapes": [
                {"type": "rectangle", "material": "white", "transform": [{"scale": 2}, {"rotate": {"axis": [1, 0, 0], "angle": -90}}]},
                {"type": "rectangle", "material": "black", "emitter": {"type": "area", "radiance": 2.0},
                 "transform": [{"scale": 0.8}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0, 1.5, 0]}]},
                {"type": "rectangle", "material": "black", "emitter": {"type": "area", "radiance": 5.0},
                 "transform": [{"scale": 0.25}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0.1, 1.0, 0]}]},
            ],
            "emitters": [],
        }

    optimal, balance = jaxrt.load_scene(scene("optimal")), jaxrt.load_scene(scene("balance"))
    a, _ = _moments(optimal.scene, optimal.spec, 7, 8)
    b, _ = _moments(balance.scene, balance.spec, 7, 8)
    assert b.max() > 0
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)


def test_combination_of_densities_has_no_variance():
    albedo = 0.3
    cs = jaxrt.load_scene(_cube(albedo))
    assert cs.spec.optimal_mis == 2  # the sky and the BSDF
    # alpha = (0, rho L): every sample is exact, on the cube and in the sky around it.
    alpha = np.zeros((12 * 12, 2, 3))
    alpha[:, 1] = albedo
    mean, var = _moments(_with_alpha(cs, alpha), cs.spec, 3, 8)
    on_cube = mean[..., 0] < 0.99
    assert on_cube.sum() > 20
    np.testing.assert_allclose(mean[on_cube], albedo, rtol=2e-5)
    assert var.max() < 1e-10
    # With alpha = 0 (balance) the same samples vary.
    _, var0 = _moments(cs.scene, cs.spec, 3, 8)
    assert var0[on_cube].min() > 1e-6
    # The statistics of a render solve to that alpha.
    first, _, _ = _path_film(cs.scene, cs.spec, base_key(4), 0, 16)
    solved = optimal_mis.solve_alpha(np.asarray(first)[:, 3:], 16, 2, ridge=0.0).reshape(12, 12, 2, 3)
    np.testing.assert_allclose(solved[on_cube][:, 1], albedo, rtol=1e-3)
    np.testing.assert_allclose(solved[on_cube][:, 0], 0.0, atol=1e-3)
    # And the learning render converges on the answer: its passes after the first
    # solve are (nearly) exact, so 64 spp beat balance's error many times over.
    learned = jaxrt.render(cs, 64, seed=5, progress=False)
    balance = jaxrt.render(jaxrt.load_scene(_cube(albedo, "balance")), 64, seed=5, progress=False)
    err = lambda r: np.mean((r.image[on_cube] - albedo) ** 2)  # noqa: E731
    assert err(learned) < 0.2 * err(balance), (err(learned), err(balance))


def test_nee_density_integrates_to_the_continuous_lights_probability(mixed):
    optimal, _ = mixed
    scene, spec = optimal.scene, optimal.spec
    n = 1 << 18
    u = jax.random.uniform(jax.random.key(1), (n, 2))
    z = 1.0 - 2.0 * u[:, 0]
    rho = jnp.sqrt(jnp.maximum(1.0 - z * z, 0.0))
    phi = 2.0 * math.pi * u[:, 1]
    d = jnp.stack([rho * jnp.cos(phi), rho * jnp.sin(phi), z], axis=-1)
    x = jnp.broadcast_to(jnp.asarray([0.0, 0.0, 0.05]), (n, 3))
    dens = np.asarray(optimal_mis.slot_densities(scene, spec, x, d), np.float64)
    estimate = dens.mean(axis=0) * 4.0 * math.pi  # per slot: its selection probability
    se = dens.std(axis=0) * 4.0 * math.pi / math.sqrt(n)
    pmf = np.asarray(scene.lights.pmf)
    table = scene.lights
    continuous = np.concatenate([pmf[: table.n_area], pmf[table.size - table.n_environment - table.n_sphere :]])
    assert np.all(np.abs(estimate - continuous) <= Z * se + 1e-6), (estimate, continuous, se)
    assert continuous.sum() < 0.999  # the point light takes the rest


def test_solver_recovers_an_exactly_linear_integrand():
    rng = np.random.default_rng(2)
    k, samples = 3, 4000
    r = rng.uniform(0.0, 1.0, (samples, k))
    truth = np.asarray([[0.5, 1.0, 2.0], [-0.3, 0.0, 0.7], [1.5, 0.2, 0.1]])  # (K, RGB)
    c = r @ truth
    sums = np.asarray(optimal_mis.statistics(jnp.asarray(r), jnp.asarray(c))).sum(axis=0, keepdims=True)
    np.testing.assert_allclose(optimal_mis.solve_alpha(sums, samples, k, ridge=0.0)[0], truth, rtol=1e-4, atol=1e-5)
    # The ridge shrinks alpha towards 0 (balance), never past it.
    shrunk = optimal_mis.solve_alpha(sums, samples, k)[0]
    assert np.linalg.norm(shrunk) < np.linalg.norm(truth)
    assert np.all(optimal_mis.solve_alpha(np.zeros((2, optimal_mis.statistics_channels(k))), 4, k) == 0)


def test_update_points_double_from_the_first():
    assert optimal_mis.update_points(4) == []
    assert optimal_mis.update_points(5) == [4]
    assert optimal_mis.update_points(64) == [4, 8, 16, 32]


def test_unsupported_scenes_are_refused():
    desc = _cube(0.5)
    desc["film"].update({"filter": "gaussian", "filter_method": "splat"})
    with pytest.raises(JaxrtInputError, match=r"integrator\.mis.*splat"):
        jaxrt.load_scene(desc)
    table = types.SimpleNamespace(n_area_disks=0, n_area=70, n_sphere=0, n_environment=0, environment_strategy="uniform")
    camera = types.SimpleNamespace(filter_method="importance")
    assert "at most 64" in optimal_mis.check_supported(table, camera)
    table.n_area, table.n_environment, table.environment_strategy = 2, 1, "tessellated"
    assert "tessellated" in optimal_mis.check_supported(table, camera)
    table.environment_strategy, table.n_area_disks = "importance", 1
    assert "disk" in optimal_mis.check_supported(table, camera)
