"""Light sampling for NEE: points on triangles are uniform by area (chi-square), their
area and solid-angle pdfs integrate to one, the inverse round-trips, and light
selection follows the estimated power (or is uniform) with a pmf MIS can look up."""

from __future__ import annotations

import copy
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

import jaxrt
from jaxrt.color import luminance
from jaxrt.lights import (
    AREA,
    DIRECTIONAL,
    ENVIRONMENT,
    POINT,
    area_to_solid_angle_pdf,
    build_light_table,
    light_pmf,
    light_pmf_of_triangle,
    sample_triangle,
    select_light,
    triangle_area,
    triangle_to_square,
)
from jaxrt.scene.types import Emitters, Geometry
from jaxrt.testing import Domain, chi2_test, pdf_integral, sidak_significance

TRIANGLES = {
    "oblique": [[0.2, -0.1, 0.3], [1.5, 0.4, -0.2], [-0.3, 1.1, 0.9]],
    "sliver": [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [1.5, 0.05, 0.02]],
}
# Chi-square tests in this module, for the Sidak correction: one per triangle and
# three light-selection frequency tests.
CHI2_TEST_COUNT = len(TRIANGLES) + 3

sample_tri = jax.jit(sample_triangle)
to_square = jax.jit(triangle_to_square)
solid_angle_pdf = jax.jit(area_to_solid_angle_pdf)
select = jax.jit(select_light)


pytestmark = pytest.mark.usefixtures("strict_promotion")


def uniforms(n: int, seed: int = 0, dim: int = 2) -> jax.Array:
    return jnp.asarray(np.random.default_rng(seed).random((n, dim), dtype=np.float32))


def batch(v, n: int) -> jax.Array:
    return jnp.broadcast_to(jnp.asarray(v, jnp.float32), (n, 3, 3))


def area_np(v) -> float:
    v = np.asarray(v, np.float64)
    return 0.5 * float(np.linalg.norm(np.cross(v[1] - v[0], v[2] - v[0])))


def triangle_domain(name: str, v) -> Domain:
    """The triangle parametrised as a collapsed square, independently of the sampler:
    ``p = v0 + x0 (v1 - v0 + x1 (v2 - v1))`` (x0 from v0 to the opposite edge, x1
    along it), area element ``2 A x0``; the inverse solves for barycentrics in float64."""
    v = np.asarray(v, np.float64)
    e1, e2 = v[1] - v[0], v[2] - v[0]
    basis = np.stack([e1, e2], axis=-1)  # (3, 2)
    area = area_np(v)

    def to_point(x):
        x = np.asarray(x, np.float64)
        p = v[0] + x[:, :1] * (e1 + x[:, 1:] * (v[2] - v[1]))
        return jnp.asarray(p, jnp.float32)

    def from_point(p):
        b, *_ = np.linalg.lstsq(basis, (np.asarray(p, np.float64) - v[0]).T, rcond=None)
        s = b[0] + b[1]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.stack([s, np.where(s > 0, b[1] / s, 0.0)], axis=-1)

    def jacobian(x):
        return 2 * area * np.asarray(x, np.float64)[:, 0]

    return Domain(name, to_point, from_point, jacobian)


# ------------------------------------------------------------ points on triangles


@pytest.mark.parametrize("name", sorted(TRIANGLES))
def test_triangle_samples_are_uniform_by_area(name):
    v = TRIANGLES[name]
    n = 1_000_000
    u = uniforms(n, seed=1)
    _, _, area_pdf = sample_tri(batch(v, 4), u[:4])
    pdf_value = jnp.float32(area_pdf[0])
    result = chi2_test(
        lambda u: sample_tri(batch(v, u.shape[0]), u)[0],
        lambda p: jnp.full(p.shape[:-1], pdf_value),
        triangle_domain(name, v),
        sample_count=n,
    )
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()


def test_chi2_rejects_a_triangle_warp_without_the_square_root():
    # Power check: b0 = 1 - u0 (no sqrt) crowds samples towards v0 and must fail.
    v = TRIANGLES["oblique"]

    def linear_warp(u):
        return sample_tri(batch(v, u.shape[0]), u.at[:, 0].set(u[:, 0] ** 2))[0]

    result = chi2_test(linear_warp, lambda p: jnp.full(p.shape[:-1], jnp.float32(1 / area_np(v))),
                       triangle_domain("oblique", v), sample_count=200_000)
    assert result.p_value < 1e-6, result.summary()


@pytest.mark.parametrize("name", sorted(TRIANGLES))
def test_triangle_area_pdf_integrates_to_one(name):
    v = TRIANGLES[name]
    _, _, area_pdf = sample_tri(batch(v, 1), uniforms(1))
    integral = pdf_integral(lambda p: jnp.full(p.shape[:-1], area_pdf[0]), triangle_domain(name, v))
    assert integral == pytest.approx(1.0, abs=1e-5)
    assert float(triangle_area(jnp.asarray(v, jnp.float32))) == pytest.approx(area_np(v), rel=1e-5)


@pytest.mark.parametrize("name", sorted(TRIANGLES))
def test_triangle_inverse_round_trips(name):
    v = batch(TRIANGLES[name], 100_000)
    u = uniforms(100_000, seed=2)
    p, _, _ = sample_tri(v, u)
    back = to_square(v, p)
    # u1 is ill-conditioned near v0 (s -> 0); compare points everywhere, u away from v0.
    p_again, _, _ = sample_tri(v, back)
    assert float(jnp.max(jnp.abs(p_again - p))) < 1e-5
    far = np.asarray(u[:, 0]) > 0.01
    assert float(jnp.max(jnp.abs(back - u)[far])) < 5e-4
    assert float(jnp.median(jnp.abs(back - u))) < 1e-6


def test_triangle_normal_is_the_unit_right_handed_geometric_normal():
    v = jnp.asarray([TRIANGLES["oblique"], TRIANGLES["sliver"]], jnp.float32)
    p, n_geo, _ = sample_tri(v, uniforms(2))
    np.testing.assert_allclose(np.linalg.norm(np.asarray(n_geo), axis=-1), 1, atol=1e-6)
    vn = np.asarray(v, np.float64)
    cross = np.cross(vn[:, 1] - vn[:, 0], vn[:, 2] - vn[:, 0])
    np.testing.assert_allclose(np.asarray(n_geo), cross / np.linalg.norm(cross, axis=-1, keepdims=True), atol=1e-5)
    # Samples lie in the triangle's plane.
    assert np.max(np.abs(np.sum((np.asarray(p) - vn[:, 0]) * np.asarray(n_geo), axis=-1))) < 1e-5


def test_degenerate_triangle_gives_zero_pdf_and_finite_gradients():
    line = jnp.asarray([[[0, 0, 0], [1, 1, 1], [2, 2, 2]]], jnp.float32)
    u = jnp.asarray([[0.3, 0.6]], jnp.float32)
    p, n_geo, area_pdf = sample_tri(line, u)
    assert float(area_pdf[0]) == 0 and np.all(np.asarray(n_geo) == 0) and np.all(np.isfinite(np.asarray(p)))

    def loss(v, u):
        p, n_geo, pdf = sample_triangle(v, u)
        return jnp.sum(p) + jnp.sum(n_geo) + jnp.sum(pdf) + jnp.sum(triangle_to_square(v, p))

    for grads in jax.jit(jax.grad(loss, argnums=(0, 1)))(line, u):
        assert np.all(np.isfinite(np.asarray(grads)))
    # u0 = 0 (sqrt at 0) and the inverse at v0 on a proper triangle.
    v = batch(TRIANGLES["oblique"], 1)
    for grads in jax.jit(jax.grad(loss, argnums=(0, 1)))(v, jnp.zeros((1, 2), jnp.float32)):
        assert np.all(np.isfinite(np.asarray(grads)))


# ------------------------------------------------------------ solid angle


def spherical_triangle_solid_angle(v, ref) -> float:
    """Van Oosterom & Strackee (1983)."""
    a, b, c = (np.asarray(x, np.float64) - ref for x in v)
    la, lb, lc = (np.linalg.norm(x) for x in (a, b, c))
    num = abs(np.dot(a, np.cross(b, c)))
    den = la * lb * lc + np.dot(a, b) * lc + np.dot(a, c) * lb + np.dot(b, c) * la
    return 2 * math.atan2(num, den)


def ray_triangle_hits(origin, directions, v):
    """Moeller-Trumbore in float64: (hit mask, hit points) of rays from one origin."""
    v = np.asarray(v, np.float64)
    e1, e2 = v[1] - v[0], v[2] - v[0]
    pvec = np.cross(directions, e2)
    det = pvec @ e1
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1 / np.where(ok, det, 1), 0)
    tvec = origin - v[0]
    b1 = (pvec @ tvec) * inv
    qvec = np.cross(tvec, e1)
    b2 = (directions @ qvec) * inv
    t = (qvec @ e2) * inv
    hit = ok & (b1 >= 0) & (b2 >= 0) & (b1 + b2 <= 1) & (t > 0)
    return hit, origin + t[:, None] * directions


def reference_point(where: str) -> np.ndarray:
    """A shading point in front of, behind, or nearly in the plane of the oblique triangle."""
    v = np.asarray(TRIANGLES["oblique"], np.float64)
    n = np.cross(v[1] - v[0], v[2] - v[0])
    n /= np.linalg.norm(n)
    tangent = (v[1] - v[0]) / np.linalg.norm(v[1] - v[0])
    centroid = v.mean(0)
    offset = {"front": 1.5 * n + 0.2 * tangent, "behind": -1.2 * n - 0.3 * tangent, "grazing": 0.15 * n + 1.5 * tangent}
    return centroid + offset[where]


REF_POINTS = ("front", "behind", "grazing")


def sample_cone(axis: np.ndarray, cos_max: float, n: int, seed: int) -> np.ndarray:
    """Directions uniform in the cone around `axis` (density 1 / (2 pi (1 - cos_max)))."""
    u = np.random.default_rng(seed).random((n, 2))
    z = 1 - u[:, 0] * (1 - cos_max)
    r = np.sqrt(np.maximum(1 - z * z, 0))
    phi = 2 * math.pi * u[:, 1]
    helper = np.asarray([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.asarray([0, 1.0, 0])
    s = np.cross(axis, helper)
    s /= np.linalg.norm(s)
    t = np.cross(axis, s)
    return (r * np.cos(phi))[:, None] * s + (r * np.sin(phi))[:, None] * t + z[:, None] * axis


@pytest.mark.parametrize("where", REF_POINTS)
def test_solid_angle_pdf_integrates_to_one_over_the_directions_that_see_the_triangle(where):
    # Directions are drawn uniformly in a cone that holds the triangle (uniform on the
    # sphere would waste ~99% of them): integral of pdf d omega = E_cone[pdf / pdf_cone].
    v = np.asarray(TRIANGLES["oblique"], np.float64)
    ref = reference_point(where)
    to_vertices = (v - ref) / np.linalg.norm(v - ref, axis=-1, keepdims=True)
    axis = to_vertices.mean(0) / np.linalg.norm(to_vertices.mean(0))
    cos_max = float(np.min(to_vertices @ axis)) - 1e-3  # a cap under 90 deg holds the spherical triangle
    n = 400_000
    w = sample_cone(axis, cos_max, n, seed=3)
    hit, p = ray_triangle_hits(ref, w, v)
    m = int(hit.sum())
    _, n_geo, area_pdf = sample_tri(batch(v, 1), uniforms(1))
    pdf = np.asarray(
        solid_angle_pdf(
            jnp.full((m,), area_pdf[0]),
            jnp.asarray(np.broadcast_to(ref, (m, 3)), jnp.float32),
            jnp.asarray(p[hit], jnp.float32),
            jnp.broadcast_to(n_geo, (m, 3)),
        ),
        np.float64,
    )
    values = np.zeros(n)
    values[hit] = pdf * (2 * math.pi * (1 - cos_max))
    estimate, stderr = values.mean(), values.std() / math.sqrt(n)
    assert stderr < 0.01, (stderr, m)
    assert abs(estimate - 1) < 4 * stderr, (estimate, stderr, m)


@pytest.mark.parametrize("where", REF_POINTS)
def test_mean_inverse_solid_angle_pdf_of_light_samples_is_the_triangle_solid_angle(where):
    v = TRIANGLES["oblique"]
    ref = reference_point(where).astype(np.float32)
    n = 200_000
    p, n_geo, area_pdf = sample_tri(batch(v, n), uniforms(n, seed=4))
    pdf = solid_angle_pdf(area_pdf, jnp.broadcast_to(jnp.asarray(ref), (n, 3)), p, n_geo)
    inv = 1 / np.asarray(pdf, np.float64)
    expected = spherical_triangle_solid_angle(v, ref.astype(np.float64))
    assert abs(inv.mean() - expected) < 4 * inv.std() / math.sqrt(n) + 1e-6, (inv.mean(), expected)


def test_solid_angle_pdf_is_zero_edge_on_and_at_the_point_with_finite_gradients():
    n_light = jnp.asarray([[0, 0, 1.0]] * 3, jnp.float32)
    p = jnp.zeros((3, 3), jnp.float32)
    ref = jnp.asarray([[1.0, 0, 0], [0, 0, 0], [0, 0, -2.0]], jnp.float32)  # edge-on, coincident, below
    pdf_area = jnp.full((3,), 0.5, jnp.float32)
    pdf = np.asarray(solid_angle_pdf(pdf_area, ref, p, n_light))
    np.testing.assert_allclose(pdf, [0, 0, 0.5 * 4 / 1], rtol=1e-6)
    grads = jax.jit(jax.grad(lambda *a: jnp.sum(area_to_solid_angle_pdf(*a)), argnums=(0, 1, 2, 3)))(
        pdf_area, ref, p, n_light
    )
    for g in grads:
        assert np.all(np.isfinite(np.asarray(g)))


# ------------------------------------------------------------ light selection

# Triangles: 0 floor (not emissive), 1 emissive one-sided, 2 not emissive,
# 3 emissive two-sided, 4 emissive but zero area, 5 "emissive" with black radiance.
SCENE_TRIANGLES = np.asarray(
    [
        [[-4, 0, -4], [4, 0, -4], [0, 0, 4]],
        [[0, 2, 0], [1, 2, 0], [0, 2, 1]],
        [[0, 0, 0], [0, 1, 0], [1, 0, 0]],
        [[-1, 1, 0], [-1, 1, 2], [-1, 2, 0]],
        [[0, 3, 0], [1, 3, 0], [2, 3, 0]],
        [[2, 1, 0], [3, 1, 0], [2, 1, 1]],
    ],
    np.float32,
)
AREA_RADIANCE = np.asarray([[0, 0, 0], [1, 2, 3], [0, 0, 0], [5, 0, 0], [1, 1, 1], [0, 0, 0]], np.float32)
TWO_SIDED = np.asarray([False, False, False, True, False, False])
POINT_INTENSITY = np.asarray([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]], np.float32)  # the second one is black
DIRECTIONAL_IRRADIANCE = np.asarray([[2.0, 1.0, 0.5]], np.float32)


def synthetic_scene(point=True, directional=True):
    geometry = Geometry(
        vertices=jnp.asarray(SCENE_TRIANGLES), normals=None, uvs=None, material=jnp.zeros(6, jnp.int32)
    )
    emitters = Emitters(
        area_radiance=jnp.asarray(AREA_RADIANCE),
        area_two_sided=jnp.asarray(TWO_SIDED),
        point_position=jnp.zeros((2, 3), jnp.float32) if point else None,
        point_intensity=jnp.asarray(POINT_INTENSITY) if point else None,
        directional_direction=jnp.asarray([[0, -1.0, 0]], jnp.float32) if directional else None,
        directional_irradiance=jnp.asarray(DIRECTIONAL_IRRADIANCE) if directional else None,
    )
    return emitters, geometry


def expected_power() -> dict[tuple[int, int], float]:
    """Hand-written power estimates, keyed by (kind, index)."""
    y = lambda rgb: float(0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2])  # noqa: E731
    r = 0.5 * np.linalg.norm(np.asarray([8.0, 3.0, 8.0]))  # bounding box of SCENE_TRIANGLES
    return {
        (AREA, 1): y(AREA_RADIANCE[1]) * 0.5 * math.pi,
        (AREA, 3): y(AREA_RADIANCE[3]) * 1.0 * math.pi * 2,
        (POINT, 0): 4 * math.pi * 1.0,
        (POINT, 1): 0.0,
        (DIRECTIONAL, 0): y(DIRECTIONAL_IRRADIANCE[0]) * math.pi * r * r,
    }


def slots_of(table) -> list[tuple[int, int]]:
    return list(zip(np.asarray(table.kind).tolist(), np.asarray(table.index).tolist()))


def test_luminance_uses_rec709_weights():
    primaries = np.asarray(luminance(jnp.eye(3, dtype=jnp.float32)))
    np.testing.assert_allclose(primaries, [0.2126, 0.7152, 0.0722], rtol=1e-6)
    assert float(luminance(jnp.ones(3, jnp.float32))) == pytest.approx(1.0, abs=1e-6)


def test_power_table_has_one_slot_per_light_in_kind_order_with_power_proportional_pmf():
    table = build_light_table(*synthetic_scene(), strategy="power")
    power = expected_power()
    assert slots_of(table) == list(power)  # area (triangle order), point, directional
    assert (table.n_area, table.n_point, table.n_directional, table.size) == (2, 2, 1, 5)
    w = np.asarray(list(power.values()))
    np.testing.assert_allclose(np.asarray(table.pmf), w / w.sum(), rtol=1e-5)
    assert float(jnp.sum(table.pmf)) == pytest.approx(1.0, abs=1e-6)


def test_uniform_table_gives_every_slot_the_same_pmf():
    table = build_light_table(*synthetic_scene(), strategy="uniform")
    np.testing.assert_allclose(np.asarray(table.pmf), np.full(5, 0.2), rtol=1e-6)
    assert table.strategy == "uniform"


@pytest.mark.parametrize("strategy", ["power", "uniform"])
def test_selection_frequencies_match_the_strategy(strategy):
    table = build_light_table(*synthetic_scene(), strategy=strategy)
    n = 1_000_000
    slot, pmf, u_reused = select(table, uniforms(n, seed=5, dim=1)[:, 0])
    slot = np.asarray(slot)
    counts = np.bincount(slot, minlength=table.size)
    w = np.asarray(list(expected_power().values())) if strategy == "power" else np.ones(5)
    chosen = w > 0
    assert np.all(counts[~chosen] == 0)  # the black point light, under "power"
    p = scipy.stats.chisquare(counts[chosen], n * w[chosen] / w[chosen].sum()).pvalue
    assert p > sidak_significance(0.01, CHI2_TEST_COUNT), (counts, p)
    # The pmf returned with a choice is the one MIS looks up for that slot.
    np.testing.assert_array_equal(np.asarray(pmf), np.asarray(light_pmf(table, jnp.asarray(slot))))
    assert np.all((np.asarray(u_reused) >= 0) & (np.asarray(u_reused) < 1))


def test_selection_of_area_lights_alone_follows_their_power():
    table = build_light_table(*synthetic_scene(point=False, directional=False))
    assert (table.n_area, table.n_point, table.n_directional) == (2, 0, 0)
    assert not np.any(np.asarray(table.kind) != AREA)
    n = 400_000
    slot = np.asarray(select(table, uniforms(n, seed=6, dim=1)[:, 0])[0])
    power = expected_power()
    w = np.asarray([power[(AREA, 1)], power[(AREA, 3)]])
    p = scipy.stats.chisquare(np.bincount(slot, minlength=2), n * w / w.sum()).pvalue
    assert p > sidak_significance(0.01, CHI2_TEST_COUNT)


def test_triangle_to_slot_map_is_consistent_with_the_table():
    table = build_light_table(*synthetic_scene())
    slot_of = np.asarray(table.area_slot_of_triangle)
    kind, index, pmf = np.asarray(table.kind), np.asarray(table.index), np.asarray(table.pmf)
    np.testing.assert_array_equal(slot_of, [-1, 0, -1, 1, -1, -1])  # zero-area and black are out
    for t in range(len(SCENE_TRIANGLES)):
        if slot_of[t] >= 0:
            assert kind[slot_of[t]] == AREA and index[slot_of[t]] == t
    # Every area slot is reached from its triangle.
    assert sorted(slot_of[slot_of >= 0]) == np.flatnonzero(kind == AREA).tolist()
    tri = jnp.asarray([-1, 0, 1, 2, 3, 4, 5, 6], jnp.int32)  # -1 (a miss) and 6 are out of range
    mis = np.asarray(jax.jit(light_pmf_of_triangle)(table, tri))
    np.testing.assert_array_equal(mis, [0, 0, pmf[0], 0, pmf[1], 0, 0, 0])


def scene_dict(**changes):
    d = {
        "camera": {
            "type": "pinhole", "fov": 40, "look_at": {"origin": [0, 2, 4], "target": [0, 0, 0], "up": [0, 1, 0]}
        },
        "film": {"width": 8, "height": 6, "spp": 2},
        "materials": {"grey": {"type": "diffuse", "reflectance": 0.5}},
        "shapes": [
            {"type": "rectangle", "material": "grey",
             "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 3}]},
            {"type": "rectangle", "material": "grey", "emitter": {"type": "area", "radiance": [4, 4, 4]},
             "transform": [{"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0, 2, 0]}]},
        ],
        "emitters": [{"type": "point", "position": [0, 1, 0], "intensity": 2}],
    }
    d.update(copy.deepcopy(changes))
    return d


def test_loaded_scene_builds_a_table_with_its_lights_only():
    scene = jaxrt.load_scene(scene_dict()).scene
    table = build_light_table(scene.emitters, scene.geometry)
    # The emissive rectangle is 2 triangles (indices 2 and 3, after the floor's 2), plus one point light.
    assert (table.n_area, table.n_point, table.n_directional, table.size) == (2, 1, 0, 3)
    assert slots_of(table) == [(AREA, 2), (AREA, 3), (POINT, 0)]
    # Each triangle: area 2, Y = 4, one-sided -> 8 pi; the point light 4 pi * 2 = 8 pi.
    np.testing.assert_allclose(np.asarray(table.pmf), [1 / 3, 1 / 3, 1 / 3], rtol=1e-5)
    np.testing.assert_array_equal(np.asarray(table.area_slot_of_triangle), [-1, -1, 0, 1])


def test_scene_lit_by_a_constant_environment_alone_has_one_environment_slot():
    shapes = scene_dict()["shapes"][:1]
    scene = jaxrt.load_scene(scene_dict(shapes=shapes, emitters=[{"type": "constant", "radiance": 1}])).scene
    table = build_light_table(scene.emitters, scene.geometry)
    assert (table.size, table.n_environment) == (1, 1)
    assert np.asarray(table.kind).tolist() == [ENVIRONMENT]
    assert float(table.environment_pmf()) == 1.0
    assert np.all(np.asarray(light_pmf_of_triangle(table, jnp.asarray([0, 1], jnp.int32))) == 0)


def test_scene_without_lights_has_an_empty_table():
    shapes = scene_dict()["shapes"][:1]
    scene = jaxrt.load_scene(scene_dict(shapes=shapes, emitters=[])).scene
    table = build_light_table(scene.emitters, scene.geometry)
    assert table.size == 0 and table.dist is None
    assert np.all(np.asarray(light_pmf_of_triangle(table, jnp.asarray([0, 1], jnp.int32))) == 0)
    with pytest.raises(ValueError, match="empty"):
        select_light(table, jnp.zeros(4, jnp.float32))


def test_unknown_strategy_is_rejected():
    with pytest.raises(ValueError, match="strategy"):
        build_light_table(*synthetic_scene(), strategy="importance")
