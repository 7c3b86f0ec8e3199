"""Analytic spheres: ray queries against a float64 reference, the hit point and its
error bound, rays leaving a sphere (near the origin and at 1e4), the combination
with triangles, and scenes that use them (furnace, sphere lights, enclosure)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.bvh.analytic import WithAnalytic
from jaxrt.bvh.query import closest_hit, occluded
from jaxrt.bvh.spheres import sphere_hit_point, sphere_query, spheres
from jaxrt.bvh.triangle_list import triangle_list
from jaxrt.float_error import offset_ray_origin, sphere_point_error
from jaxrt.testing.brute_force import brute_force_closest_hit

RNG = np.random.default_rng(7)

# Jitted as in the traversal (op by op, each call's shapes compiled a program per
# operation).
_sphere_query = jax.jit(sphere_query, static_argnums=5)


def _reference_hits(center, radius, o, d, t_min, t_max):
    """(n,) nearest t in [t_min, t_max) over all spheres, float64, and its sphere."""
    f = o[:, None, :] - center[None]
    a = np.sum(d * d, axis=-1)[:, None]
    b = np.sum(f * d[:, None, :], axis=-1)
    c = np.sum(f * f, axis=-1) - radius[None] ** 2
    disc = b * b - a * c
    root = np.sqrt(np.maximum(disc, 0))
    t0, t1 = (-b - root) / a, (-b + root) / a
    ok0 = (disc >= 0) & (t0 >= t_min[:, None]) & (t0 < t_max[:, None])
    ok1 = (disc >= 0) & (t1 >= t_min[:, None]) & (t1 < t_max[:, None])
    t = np.where(ok0, t0, np.where(ok1, t1, np.inf))
    k = np.argmin(t, axis=1)
    return t[np.arange(len(o)), k], np.where(np.isfinite(t.min(axis=1)), k, -1)


def _random_scene(n_spheres=6):
    center = RNG.uniform(-3, 3, (n_spheres, 3))
    radius = RNG.uniform(0.2, 1.2, n_spheres)
    return center, radius


def _random_rays(n, center):
    o = RNG.uniform(-6, 6, (n, 3))
    # Half aimed at a sphere, half anywhere, with lengths that are not 1.
    target = center[RNG.integers(0, len(center), n)] + RNG.normal(0, 0.6, (n, 3))
    d = np.where((np.arange(n) % 2 == 0)[:, None], target - o, RNG.normal(size=(n, 3)))
    d *= RNG.uniform(0.3, 3.0, (n, 1))
    return o, d


def test_sphere_hits_match_a_float64_reference():
    center, radius = _random_scene()
    o, d = _random_rays(4096, center)
    sph = spheres(center, radius, first_prim=10)
    t_min, t_max = np.zeros(len(o)), np.full(len(o), np.inf)
    t, prim = jax.jit(lambda s, *r: sphere_query(s, *r, False))(
        sph, jnp.asarray(o, jnp.float32), jnp.asarray(d, jnp.float32), jnp.asarray(t_min, jnp.float32),
        jnp.asarray(t_max, jnp.float32)
    )
    o32, d32 = o.astype(np.float32).astype(float), d.astype(np.float32).astype(float)
    c32, r32 = center.astype(np.float32).astype(float), radius.astype(np.float32).astype(float)
    t_ref, k_ref = _reference_hits(c32, r32, o32, d32, t_min, t_max)
    t, prim = np.asarray(t), np.asarray(prim)
    hit = k_ref >= 0
    assert 0.3 < hit.mean() < 0.9  # the rays exercise both outcomes
    # A ray whose float64 nearest root sits within rounding of a tangent or of t = 0
    # may legitimately go either way; there are none in this set.
    np.testing.assert_array_equal(prim >= 0, hit)
    np.testing.assert_array_equal(prim[hit], 10 + k_ref[hit])
    # t in units of |d|: relative to the distance travelled, float32 rounding.
    np.testing.assert_allclose(t[hit], t_ref[hit], rtol=2e-5, atol=2e-6 * np.max(np.abs(o)))
    assert np.all(np.isinf(t[~hit]))


def test_interval_ends_select_the_near_or_far_root():
    sph = spheres([[0.0, 0.0, 5.0]], [1.0], first_prim=0)
    o = jnp.zeros((4, 3))
    d = jnp.tile(jnp.array([[0.0, 0.0, 1.0]]), (4, 1))
    t_min = jnp.array([0.0, 4.5, 6.0, 0.0])
    t_max = jnp.array([jnp.inf, jnp.inf, jnp.inf, 4.0])
    t, prim = _sphere_query(sph, o, d, t_min, t_max, False)
    np.testing.assert_allclose(np.asarray(t[:2]), [4.0, 6.0], rtol=1e-6)
    # t_max is open: a hit at exactly t_max does not count; t_min is closed.
    assert np.isinf(float(t[3])) and int(prim[3]) == -1
    t, _ = _sphere_query(sph, o[:1], d[:1], jnp.array([6.0]), jnp.array([jnp.inf]), False)
    np.testing.assert_allclose(np.asarray(t), [6.0])
    assert np.isinf(float(_sphere_query(sph, o[2:3], d[2:3], jnp.array([6.0001]), jnp.array([jnp.inf]), False)[0][0]))


def test_zero_direction_and_tangent_rays():
    sph = spheres([[0.0, 0.0, 5.0]], [1.0], first_prim=0)
    o = jnp.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0001, 0.0, 0.0]])
    d = jnp.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    t, prim = _sphere_query(sph, o, d, jnp.zeros(3), jnp.full(3, jnp.inf), False)
    assert int(prim[0]) == -1 and np.isinf(float(t[0]))  # a zero direction hits nothing
    np.testing.assert_allclose(float(t[1]), 5.0, rtol=1e-5)  # the tangent grazes it
    assert int(prim[2]) == -1
    assert np.all(np.isfinite(np.asarray(t[1:2])))


@pytest.mark.parametrize("offset", [0.0, 1e4])
def test_rays_leaving_a_sphere_never_find_the_point_they_left(offset):
    """Hit points from random rays, then a new ray from each, offset by the error
    bound: outwards (convex) it must miss the sphere, inwards it must cross to the far
    side, a chord of 2 r cos(theta)."""
    c = np.array([0.3, -0.2, 0.1]) + offset
    r = 0.7
    sph = spheres(c[None], [r], first_prim=0)
    n = 8192
    w = RNG.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    o = c + 3.0 * w
    aim = c + r * RNG.uniform(-0.999, 0.999, (n, 3)) / math.sqrt(3)
    d = aim - o
    o32, d32 = jnp.asarray(o, jnp.float32), jnp.asarray(d, jnp.float32)
    t, prim = _sphere_query(sph, o32, d32, jnp.zeros(n), jnp.full(n, jnp.inf), False)
    assert np.all(np.asarray(prim) == 0)
    center = jnp.broadcast_to(sph.center[0], (n, 3))
    radius = jnp.full(n, sph.radius[0])
    p, normal = sphere_hit_point(center, radius, o32, d32, t)
    p_error = sphere_point_error(p, radius)
    # The bound holds the true point nearest to p on the float32 sphere.
    p64 = np.asarray(p, float)
    c64, r64 = np.asarray(sph.center[0], float), float(sph.radius[0])
    true = c64 + r64 * (p64 - c64) / np.linalg.norm(p64 - c64, axis=1, keepdims=True)
    assert np.all(np.abs(p64 - true) <= np.asarray(p_error))
    new = RNG.normal(size=(n, 3)).astype(np.float32)
    leaving = np.sum(new * np.asarray(normal), axis=1) > 0
    origin = offset_ray_origin(p, p_error, normal, jnp.asarray(new))
    t2, prim2 = _sphere_query(sph, origin, jnp.asarray(new), jnp.zeros(n), jnp.full(n, jnp.inf), False)
    t2, prim2 = np.asarray(t2), np.asarray(prim2)
    assert np.all(prim2[leaving] == -1), int(np.sum(prim2[leaving] != -1))
    assert np.all(prim2[~leaving] == 0)
    cos = -np.sum(new * np.asarray(normal), axis=1) / np.linalg.norm(new, axis=1)
    chord = 2 * r64 * cos[~leaving] / np.linalg.norm(new[~leaving], axis=1)
    # The origin sits up to the error bound inside: the chord is shorter by at most
    # the offset along the ray.
    slack = 4 * float(np.max(np.asarray(p_error))) / np.abs(cos[~leaving]) / np.linalg.norm(new[~leaving], axis=1)
    assert np.all(np.abs(t2[~leaving] - chord) <= slack + 1e-5 * r64)


def test_closest_hit_takes_the_nearer_of_triangles_and_spheres():
    center, radius = _random_scene(4)
    tris = RNG.uniform(-4, 4, (30, 3, 3))
    o, d = _random_rays(2048, center)
    structure = WithAnalytic(triangles=triangle_list(tris), spheres=spheres(center, radius, first_prim=len(tris)))
    o32, d32 = jnp.asarray(o, jnp.float32), jnp.asarray(d, jnp.float32)
    hit = closest_hit(structure, o32, d32, shard=False)
    blocked = occluded(structure, o32, d32, shard=False)
    tri = brute_force_closest_hit(jnp.asarray(tris, jnp.float32), o32, d32)
    ts, ps = _sphere_query(structure.spheres, o32, d32, jnp.zeros(len(o)), jnp.full(len(o), jnp.inf), False)
    sphere_first = np.asarray(ts) < np.asarray(tri.t)
    expected_prim = np.where(sphere_first, np.asarray(ps), np.asarray(tri.prim))
    np.testing.assert_array_equal(np.asarray(hit.prim), expected_prim)
    # Triangle hits agree bit for bit.  A sphere hit's t is the same quadratic here and
    # in the standalone sphere_query, but compiled in a different program: XLA:CPU
    # contracts a * b + c into one FMA or not depending on how it fuses the
    # surrounding code, so the root may differ in its last bits (it did by 1 ulp once
    # the triangle list's ray setup got its own kernel).  Bit equality was asking for
    # identical fusion decisions, not for a correct query.
    t_hit, t_expected = np.asarray(hit.t), np.minimum(np.asarray(ts), np.asarray(tri.t))
    np.testing.assert_array_equal(t_hit[~sphere_first], t_expected[~sphere_first])
    np.testing.assert_array_max_ulp(t_hit[sphere_first], t_expected[sphere_first], maxulp=4)
    assert 0 < sphere_first.mean() < 1 and 0 < (np.asarray(tri.prim) >= 0).mean()
    np.testing.assert_array_equal(np.asarray(blocked), np.asarray(hit.prim) >= 0)
    assert np.all(np.asarray(hit.b1)[sphere_first] == 0)


# ------------------------------------------------------------------------ scenes


def _mean_se(r):
    n = r.image.shape[0] * r.image.shape[1]
    return r.image.mean(axis=(0, 1)), np.sqrt(r.variance.sum(axis=(0, 1))) / n


def test_analytic_diffuse_sphere_under_a_constant_sky_renders_its_albedo_sample_by_sample():
    """With BSDF sampling only, every path is one cosine-sampled bounce into the sky,
    so every sample is exactly the albedo, unless a bounce ray finds the sphere it
    left (a self-intersection makes a sample darker).  A tessellated sphere cannot
    pass this: its smooth normals send some directions back into the surface."""
    scene = {
        "camera": {"fov": 30, "look_at": {"origin": [0, 0, 4], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": 24, "height": 24, "spp": 16},
        "integrator": {"type": "path", "max_depth": 6, "mis": "bsdf", "rr": "off"},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.4}},
        "shapes": [{"type": "sphere", "radius": 1.0, "analytic": True, "material": "m"}],
        "emitters": [{"type": "constant", "radiance": 1.0}],
    }
    r = jaxrt.render(jaxrt.load_scene(scene), seed=3, progress=False)
    # Pixels wholly inside the silhouette (on the image plane at distance 1 it is a
    # disc of radius tan(asin(1/4)); a pixel is 2 tan(15 deg) / 24 wide).
    half = math.tan(math.radians(15))
    size = 2 * half / 24
    centre = (np.arange(24) + 0.5) * size - half
    radius = np.hypot(centre[:, None], centre[None, :])
    disc = radius + size / math.sqrt(2) < math.tan(math.asin(1 / 4))
    assert disc.sum() > 300
    np.testing.assert_allclose(r.image[disc], 0.4, rtol=2e-6)
    # With NEE too (power heuristic), the mean stays the albedo.
    scene["integrator"]["mis"] = "power"
    r = jaxrt.render(jaxrt.load_scene(scene), seed=4, progress=False)
    mean = r.image[disc].mean()
    se = math.sqrt(r.variance[disc].sum()) / disc.sum()
    assert abs(mean - 0.4) <= 4.5 * se, (mean, se)


def test_inside_an_analytic_emissive_sphere_renders_le_over_one_minus_albedo():
    albedo, le, depth = 0.5, 1.0, 24
    scene = {
        "camera": {"fov": 90, "look_at": {"origin": [0.1, 0, 0], "target": [0, 0, 1], "up": [0, 1, 0]}},
        "film": {"width": 12, "height": 12, "spp": 16},
        "integrator": {"type": "path", "max_depth": depth, "mis": "power", "rr": "mitsuba", "rr_depth": 2},
        "materials": {"m": {"type": "diffuse", "reflectance": albedo}},
        "shapes": [{"type": "sphere", "radius": 2.0, "analytic": True, "flip_normals": True, "material": "m",
                    "emitter": {"type": "area", "radiance": le}}],
    }
    cs = jaxrt.load_scene(scene)
    assert (cs.spec.n_triangles, cs.spec.n_spheres) == (1, 1)  # a placeholder triangle
    r = jaxrt.render(cs, seed=5, progress=False)
    mean, se = _mean_se(r)
    expected = le / (1 - albedo) * (1 - albedo**depth)
    assert np.all(np.isfinite(r.image)) and np.all(se > 0)
    assert np.all(np.abs(mean - expected) <= 4.5 * se), (mean, se, expected)


def _floor_and_light(analytic: bool, mis: str, spp: int = 64, fov: float = 30):
    return {
        "camera": {"fov": fov, "look_at": {"origin": [0, 4, 0.001], "target": [0, 0, 0], "up": [0, 0, -1]}},
        "film": {"width": 16, "height": 16, "spp": spp},
        "integrator": {"type": "path", "max_depth": 2, "mis": mis, "rr": "off"},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.6}},
        "shapes": [
            {"type": "rectangle", "material": "m", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 2}]},
            {"type": "sphere", "center": [1.0, 1.5, 0], "radius": 0.25, "material": "m",
             "emitter": {"type": "area", "radiance": 5.0}, **({"analytic": True} if analytic else {"subdivisions": 4})},
        ],
    }


def test_analytic_sphere_light_techniques_agree_and_match_the_tessellated_light():
    results = {mis: jaxrt.render(jaxrt.load_scene(_floor_and_light(True, mis)), seed=5, progress=False)
               for mis in ("bsdf", "nee", "power")}
    means = {m: _mean_se(r) for m, r in results.items()}
    for m in ("nee", "power"):
        diff = means[m][0] - means["bsdf"][0]
        assert np.all(np.abs(diff) <= 4.5 * np.hypot(means[m][1], means["bsdf"][1])), (m, diff)
    assert results["nee"].variance.mean() * 20 < results["bsdf"].variance.mean()
    table = jaxrt.load_scene(_floor_and_light(True, "power")).scene.lights
    assert (table.n_sphere, table.n_area) == (1, 0)
    # The icosphere (subdivision 4) is inscribed and subtends ~0.5% less.
    tess = _mean_se(jaxrt.render(jaxrt.load_scene(_floor_and_light(False, "power")), seed=6, progress=False))
    diff = means["power"][0] - tess[0]
    assert np.all(np.abs(diff) <= 4.5 * np.hypot(means["power"][1], tess[1]) + 1e-2 * tess[0]), diff


def test_floor_under_an_analytic_sphere_light_matches_the_analytic_irradiance():
    """E = pi L sin^2(theta_max) cos(theta) at the point under the camera; with the
    true sphere there is no tessellation allowance (the mesh version needs 0.2%)."""
    r = jaxrt.render(jaxrt.load_scene(_floor_and_light(True, "power", spp=256, fov=0.5)), seed=6, progress=False)
    mean, se = _mean_se(r)
    to_c = np.array([1.0, 1.5, 0.0])
    dist = np.linalg.norm(to_c)
    expected = 0.6 / math.pi * math.pi * 5.0 * (0.25 / dist) ** 2 * to_c[1] / dist
    assert np.all(np.abs(mean - expected) <= 4.5 * se + 2e-4 * expected), (mean, se, expected)


def test_analytic_sphere_keys_are_checked():
    base = _floor_and_light(True, "power")
    bad = dict(base)
    bad["shapes"] = [base["shapes"][0], dict(base["shapes"][1], subdivisions=3)]
    with pytest.raises(jaxrt.SceneError, match="subdivisions"):
        jaxrt.load_scene(bad)
    squashed = dict(base)
    squashed["shapes"] = [base["shapes"][0], dict(base["shapes"][1], transform=[{"scale": [1, 0.5, 1]}])]
    with pytest.raises(jaxrt.SceneError, match="uniformly"):
        jaxrt.load_scene(squashed)
