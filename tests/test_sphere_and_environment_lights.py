"""NEE for sphere lights (the cone they subtend) and the constant environment
(uniform directions): the samplers match their densities (chi-square, integral 1),
the light table gives them slots, and renders with every technique agree with each
other and with the analytic irradiance of a sphere light."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.lights import ENVIRONMENT, SPHERE, build_light_table
from jaxrt.lights.environment import environment_pdf, sample_environment
from jaxrt.lights.sphere import sample_sphere_cone, sphere_cone_pdf
from jaxrt.scene.types import Emitters
from jaxrt.testing import chi2_test, pdf_integral

# (point, centre, radius): far and small, near and large, inside (uniform).  The
# cone's density jumps at its rim, which the histogram's cell integrals (Simpson on
# a fine sub-grid) resolve only to about 1/ires of a cell; cones of a few cells'
# width keep that error below the chi-square test's noise.
CONES = {
    "far-small": ([0.0, 0.0, 0.0], [3.0, 1.0, -2.0], 1.2),
    "near-large": ([0.1, -0.2, 0.0], [0.0, 0.0, 1.5], 1.2),
    "inside": ([0.1, 0.1, 0.1], [0.0, 0.0, 0.0], 1.0),
}
CHI2_TEST_COUNT = len(CONES) + 1


def _cone_fns(point, center, radius):
    def batch(x, n):
        return jnp.broadcast_to(jnp.asarray(x, jnp.float32), (n,) + np.shape(x))

    def sample(u):
        n = u.shape[0]
        return sample_sphere_cone(batch(point, n), batch(center, n), batch(radius, n), u)[0]

    def pdf(d):
        n = d.shape[0]
        return sphere_cone_pdf(batch(point, n), batch(center, n), batch(radius, n), d)

    return jax.jit(sample), jax.jit(pdf)


@pytest.mark.parametrize("name", sorted(CONES))
def test_sphere_cone_samples_follow_their_density(name):
    sample, pdf = _cone_fns(*CONES[name])
    result = chi2_test(sample, pdf, "sphere", sample_count=1_000_000, res=(48, 24), ires=32)
    # The cells the rim crosses are integrated with an O(1/ires) error (Simpson
    # assumes a smooth integrand), which leaves the grid's total of the density up
    # to ~2e-3 off 1; the default 1e-3 check suits smooth densities only.  The exact
    # integral is checked apart, below.
    assert result.passed(test_count=CHI2_TEST_COUNT, integral_tolerance=3e-3), result.summary()


@pytest.mark.parametrize("name", sorted(CONES))
def test_sphere_cone_density_integrates_to_one(name):
    _, pdf = _cone_fns(*CONES[name])
    assert pdf_integral(pdf, "sphere", res=(256, 128)) == pytest.approx(1.0, abs=5e-3)


def test_sphere_cone_density_matches_the_returned_one_and_the_solid_angle():
    point, center, radius = [0.0, 0.0, 0.0], [3.0, 1.0, -2.0], 0.3
    n = 1000
    u = jnp.asarray(np.random.default_rng(0).random((n, 2)), jnp.float32)
    b = lambda x: jnp.broadcast_to(jnp.asarray(x, jnp.float32), (n,) + np.shape(x))  # noqa: E731
    d, density = sample_sphere_cone(b(point), b(center), b(radius), u)
    np.testing.assert_allclose(np.asarray(sphere_cone_pdf(b(point), b(center), b(radius), d)), np.asarray(density), rtol=1e-6)
    dist = np.linalg.norm(np.subtract(center, point))
    solid_angle = 2 * math.pi * (1 - math.sqrt(1 - (radius / dist) ** 2))
    np.testing.assert_allclose(np.asarray(density), 1 / solid_angle, rtol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(d), axis=1), 1.0, atol=1e-6)


def test_tiny_far_sphere_cone_is_finite_and_points_at_it():
    n = 64
    u = jnp.asarray(np.random.default_rng(1).random((n, 2)), jnp.float32)
    p = jnp.zeros((n, 3))
    c = jnp.broadcast_to(jnp.asarray([0.0, 1e4, 0.0]), (n, 3))
    r = jnp.full(n, 1e-3)
    d, density = sample_sphere_cone(p, c, r, u)
    assert np.all(np.isfinite(np.asarray(d))) and np.all(np.isfinite(np.asarray(density)))
    assert np.all(np.asarray(d)[:, 1] > 1 - 1e-6)


def test_environment_samples_follow_their_density():
    emitters = Emitters(constant_radiance=jnp.asarray([0.5, 1.0, 2.0], jnp.float32))
    sample = jax.jit(lambda u: sample_environment(emitters, "uniform", u, u[:, 0])[0])
    pdf = jax.jit(lambda d: environment_pdf(emitters, "uniform", d))
    result = chi2_test(sample, pdf, "sphere", sample_count=500_000, res=(32, 16))
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()
    d, radiance, density, density_mis = sample_environment(emitters, "uniform", jnp.full((2, 2), 0.3), jnp.zeros(2))
    np.testing.assert_array_equal(np.asarray(density), np.asarray(density_mis))
    np.testing.assert_allclose(np.asarray(radiance), [[0.5, 1.0, 2.0]] * 2)
    np.testing.assert_allclose(np.asarray(density), 1 / (4 * math.pi), rtol=1e-6)


# ------------------------------------------------------------------------ scenes


def _scene(mis="power", radius=0.25, height=1.5, subdivisions=4, env=None, spp=64):
    """A floor seen from straight above (the view is 2.1 wide at the floor), lit by a
    sphere light off to the side, outside the view."""
    scene = {
        "camera": {"fov": 30, "look_at": {"origin": [0, 4, 0.001], "target": [0, 0, 0], "up": [0, 0, -1]}},
        "film": {"width": 16, "height": 16, "spp": spp},
        "integrator": {"type": "path", "max_depth": 2, "mis": mis, "rr": "off"},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.6}},
        "shapes": [
            {"type": "rectangle", "material": "m", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 2}]},
            {"type": "sphere", "center": [1.0, height, 0], "radius": radius, "subdivisions": subdivisions, "material": "m",
             "emitter": {"type": "area", "radiance": 5.0}},
        ],
    }
    if env is not None:
        scene["emitters"] = [{"type": "constant", "radiance": env}]
    return scene


def test_sphere_light_and_environment_get_their_own_slots():
    cs = jaxrt.load_scene(_scene(env=0.5))
    table = cs.scene.lights
    assert (table.n_area, table.n_sphere, table.n_environment, table.size) == (0, 1, 1, 2)
    assert np.asarray(table.kind).tolist() == [SPHERE, ENVIRONMENT]
    owner = np.asarray(table.sphere_slot_of_triangle)
    assert np.all(owner[:2] == -1) and np.all(owner[2:] == 0)  # the floor's two, then the sphere's
    assert np.all(np.asarray(table.area_slot_of_triangle) == -1)
    np.testing.assert_allclose(float(jnp.sum(table.pmf)), 1.0, rtol=1e-6)
    # An ellipsoid (non-uniform scale) is sampled triangle by triangle instead.
    squashed = _scene()
    squashed["shapes"][1]["transform"] = [{"scale": [1, 0.5, 1]}]
    t2 = build_light_table(*(lambda s: (s.emitters, s.geometry))(jaxrt.load_scene(squashed).scene))
    assert t2.n_sphere == 0 and t2.n_area == 20 * 4**4


def _mean_se(r):
    n = r.image.shape[0] * r.image.shape[1]
    return r.image.mean(axis=(0, 1)), np.sqrt(r.variance.sum(axis=(0, 1))) / n


def test_sphere_light_techniques_agree():
    """BSDF sampling alone does not use the cone sampler at all, so it checks NEE's
    cone sampling and the MIS weights of both techniques independently."""
    results = {}
    for mis in ("bsdf", "nee", "power"):
        results[mis] = jaxrt.render(jaxrt.load_scene(_scene(mis)), seed=5, progress=False)
    means = {m: _mean_se(r) for m, r in results.items()}
    assert np.all(means["bsdf"][0] > 0)
    for m in ("nee", "power"):
        diff = means[m][0] - means["bsdf"][0]
        se = np.hypot(means[m][1], means["bsdf"][1])
        assert np.all(np.abs(diff) <= 4.5 * se), (m, diff, se)
    # NEE by cone sampling is far less noisy than hitting a small light by chance,
    # and the power heuristic keeps (about) the better technique's variance.
    assert results["nee"].variance.mean() * 20 < results["bsdf"].variance.mean()
    assert results["power"].variance.mean() < 1.5 * results["nee"].variance.mean()


def test_floor_under_a_sphere_light_matches_the_analytic_irradiance():
    """Albedo 0.6 under a sphere light of radiance 5: at a floor point whose distance
    to the centre is D and whose normal makes angle theta with the axis, E = pi L
    sin^2(theta_max) cos(theta) (the whole sphere is above the horizon), and the
    floor's radiance is 0.6 / pi E.  A narrow view sees only the point under the
    camera.  The mesh (5 subdivisions) is inscribed in the sphere and subtends a
    little less: its silhouette's area falls short of the disc's by about 0.03%,
    well inside the 0.2% allowed beside the noise."""
    scene = _scene("power", subdivisions=5, spp=256)
    scene["camera"]["fov"] = 0.5
    r = jaxrt.render(jaxrt.load_scene(scene), seed=6, progress=False)
    mean, se = _mean_se(r)
    to_c = np.array([1.0, 1.5, 0.0])
    dist = np.linalg.norm(to_c)
    sin2 = (0.25 / dist) ** 2
    cos_theta = to_c[1] / dist
    expected = 0.6 / math.pi * math.pi * 5.0 * sin2 * cos_theta
    assert np.all(np.abs(mean - expected) <= 4.5 * se + 2e-3 * expected), (mean, se, expected)
