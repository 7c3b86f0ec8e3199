"""Sampling warps: each is chi-square tested against its pdf, its pdf integrates to one,
its inverse round-trips, and the double-where guards keep gradients finite."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrt.sampling import warp
from jaxrt.testing import chi2_test, pdf_integral, polar_domain

NGON_ROTATION = 0.3  # radians; not a multiple of the cell width, so vertices cut cells
NGON_BLADES = (3, 5, 6, 8)
# Every chi-square test in this module, for the Sidak correction (4 n-gons + 4 others).
CHI2_TEST_COUNT = len(NGON_BLADES) + 4


pytestmark = pytest.mark.usefixtures("strict_promotion")


@pytest.fixture(scope="module")
def jitted():
    """Every warp jitted once for the module (blades is static for the n-gon)."""
    names = [
        "square_to_uniform_disk_concentric",
        "square_to_uniform_disk_concentric_pdf",
        "uniform_disk_to_square_concentric",
        "square_to_cosine_hemisphere",
        "square_to_cosine_hemisphere_pdf",
        "cosine_hemisphere_to_square",
        "square_to_uniform_sphere",
        "square_to_uniform_sphere_pdf",
        "uniform_sphere_to_square",
        "square_to_uniform_hemisphere",
        "square_to_uniform_hemisphere_pdf",
        "uniform_hemisphere_to_square",
        "coordinate_system",
        "to_world",
        "to_local",
    ]
    fns = {name: jax.jit(getattr(warp, name)) for name in names}
    for name in ("square_to_uniform_ngon", "square_to_uniform_ngon_pdf", "uniform_ngon_to_square"):
        fns[name] = jax.jit(getattr(warp, name), static_argnums=1)
    return fns


def uniforms(n: int, seed: int = 0) -> jax.Array:
    return jnp.asarray(np.random.default_rng(seed).random((n, 2), dtype=np.float32))


def ngon_domain(blades: int, rotation: float):
    """Polar domain of the n-gon: its cells end exactly on the polygon's edges, so the
    pdf's jump there cuts no cell (on the plain disc the cut cells fail the test)."""
    half_wedge = math.pi / blades

    def radius(phi):
        # Angle from the nearest edge normal (normals at rotation + (2k + 1) pi / n).
        rel = jnp.mod(phi - rotation, 2 * half_wedge) - half_wedge
        return math.cos(half_wedge) / jnp.cos(rel)

    return polar_domain(f"{blades}-gon", radius)


# ------------------------------------------------------------------ chi-square


CHI2_CASES = {
    "disk_concentric": ("square_to_uniform_disk_concentric", "square_to_uniform_disk_concentric_pdf", "disk"),
    "cosine_hemisphere": ("square_to_cosine_hemisphere", "square_to_cosine_hemisphere_pdf", "hemisphere"),
    "uniform_sphere": ("square_to_uniform_sphere", "square_to_uniform_sphere_pdf", "sphere"),
    "uniform_hemisphere": ("square_to_uniform_hemisphere", "square_to_uniform_hemisphere_pdf", "hemisphere"),
}


@pytest.mark.parametrize("case", sorted(CHI2_CASES))
def test_warp_passes_chi2_against_its_pdf(jitted, case):
    sample, pdf, domain = CHI2_CASES[case]
    result = chi2_test(jitted[sample], jitted[pdf], domain)
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()


@pytest.mark.parametrize("blades", NGON_BLADES)
def test_ngon_warp_passes_chi2_against_its_pdf(jitted, blades):
    rotation = jnp.float32(NGON_ROTATION)
    result = chi2_test(
        lambda u: jitted["square_to_uniform_ngon"](u, blades, rotation),
        lambda p: jitted["square_to_uniform_ngon_pdf"](p, blades, rotation),
        ngon_domain(blades, NGON_ROTATION),
    )
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()


# ------------------------------------------------------------------ normalisation


@pytest.mark.parametrize("case", sorted(CHI2_CASES))
def test_pdf_integrates_to_one(jitted, case):
    _, pdf, domain = CHI2_CASES[case]
    assert pdf_integral(jitted[pdf], domain) == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize("blades", NGON_BLADES)
def test_ngon_pdf_integrates_to_one_on_the_plain_disk(jitted, blades):
    # The plain disc is independent of ngon_domain; its cut cells cost a little accuracy.
    integral = pdf_integral(
        lambda p: jitted["square_to_uniform_ngon_pdf"](p, blades, jnp.float32(NGON_ROTATION)), "disk", res=128
    )
    assert integral == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("blades", NGON_BLADES)
def test_ngon_domain_has_the_ngon_area(blades):
    ones = lambda p: jnp.ones(p.shape[:-1], jnp.float32)  # noqa: E731
    assert pdf_integral(ones, ngon_domain(blades, NGON_ROTATION)) == pytest.approx(warp.ngon_area(blades), rel=1e-4)


def test_ngon_area_matches_known_polygons():
    assert warp.ngon_area(4) == pytest.approx(2.0)  # square of diagonal 2
    assert warp.ngon_area(6) == pytest.approx(3 * math.sqrt(3) / 2)
    assert warp.ngon_area(3) == pytest.approx(3 * math.sqrt(3) / 4)


def test_pdfs_vanish_off_their_domain(jitted):
    outside_disk = jnp.asarray([[1.01, 0.0], [0.8, 0.8], [0.0, -1.5]], jnp.float32)
    assert np.all(np.asarray(jitted["square_to_uniform_disk_concentric_pdf"](outside_disk)) == 0)
    below = jnp.asarray([[0.0, 0.6, -0.8], [0.0, 0.0, -1.0]], jnp.float32)
    assert np.all(np.asarray(jitted["square_to_cosine_hemisphere_pdf"](below)) == 0)
    assert np.all(np.asarray(jitted["square_to_uniform_hemisphere_pdf"](below)) == 0)
    # The 6-gon's apothem is cos(30 deg) = 0.866: a point on an edge normal at r = 0.9 is out.
    edge_normal = NGON_ROTATION + math.pi / 6
    out = jnp.asarray([[0.9 * math.cos(edge_normal), 0.9 * math.sin(edge_normal)]], jnp.float32)
    inside = jnp.asarray([[0.85 * math.cos(edge_normal), 0.85 * math.sin(edge_normal)]], jnp.float32)
    pdf = jitted["square_to_uniform_ngon_pdf"]
    assert float(pdf(out, 6, jnp.float32(NGON_ROTATION))[0]) == 0
    assert float(pdf(inside, 6, jnp.float32(NGON_ROTATION))[0]) == pytest.approx(1 / warp.ngon_area(6))


@pytest.mark.parametrize("blades", NGON_BLADES)
def test_ngon_samples_stay_inside_and_reach_every_vertex(jitted, blades):
    rotation = jnp.float32(NGON_ROTATION)
    p = np.asarray(jitted["square_to_uniform_ngon"](uniforms(200_000), blades, rotation))
    assert np.all(np.asarray(jitted["square_to_uniform_ngon_pdf"](jnp.asarray(p), blades, rotation)) > 0)
    angles = NGON_ROTATION + 2 * math.pi * np.arange(blades) / blades
    vertices = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    nearest = np.min(np.linalg.norm(p[:, None, :] - vertices[None], axis=-1), axis=0)
    assert np.all(nearest < 0.02), nearest


# ------------------------------------------------------------------ inverses


def test_concentric_inverse_round_trips(jitted):
    u = uniforms(200_000)
    p = jitted["square_to_uniform_disk_concentric"](u)
    back = jitted["uniform_disk_to_square_concentric"](p)
    assert float(jnp.max(jnp.abs(back - u))) < 1e-5


def test_concentric_map_sends_square_edges_to_the_circle_and_centre_to_origin(jitted):
    t = np.linspace(0, 1, 101, dtype=np.float32)
    zero, one = np.zeros_like(t), np.ones_like(t)
    edges = np.concatenate([np.stack(e, -1) for e in ((t, zero), (one, t), (t, one), (zero, t))])
    r = np.linalg.norm(np.asarray(jitted["square_to_uniform_disk_concentric"](jnp.asarray(edges))), axis=-1)
    assert np.max(np.abs(r - 1)) < 1e-6
    centre = jitted["square_to_uniform_disk_concentric"](jnp.asarray([[0.5, 0.5]], jnp.float32))
    assert np.all(np.asarray(centre) == 0)


@pytest.mark.parametrize(
    "forward, inverse, min_z",
    [
        ("square_to_cosine_hemisphere", "cosine_hemisphere_to_square", 0.0),
        ("square_to_uniform_sphere", "uniform_sphere_to_square", -1.0),
        ("square_to_uniform_hemisphere", "uniform_hemisphere_to_square", 0.0),
    ],
)
def test_direction_warp_gives_unit_vectors_and_its_inverse_round_trips(jitted, forward, inverse, min_z):
    u = uniforms(200_000, seed=1)
    v = jitted[forward](u)
    assert float(jnp.max(jnp.abs(jnp.linalg.norm(v, axis=-1) - 1))) < 1e-6
    assert float(jnp.min(v[:, 2])) >= min_z
    back = jitted[inverse](v)
    # The azimuth wraps at u = 0 / 1; compare on the circle there.
    err = jnp.abs(back - u)
    err = err.at[:, 0].set(jnp.minimum(err[:, 0], 1 - err[:, 0]))
    assert float(jnp.max(err)) < 1e-5


@pytest.mark.parametrize("blades", NGON_BLADES)
def test_ngon_inverse_round_trips(jitted, blades):
    # u[1] avoids the seams between triangles, where the neighbouring triangle's
    # preimage of the same point is equally valid (see uniform_ngon_to_square).
    u = uniforms(200_000, seed=2)
    u = u.at[:, 1].set(1e-3 + (1 - 2e-3) * u[:, 1])
    rotation = jnp.float32(NGON_ROTATION)
    p = jitted["square_to_uniform_ngon"](u, blades, rotation)
    back = jitted["uniform_ngon_to_square"](p, blades, rotation)
    assert float(jnp.max(jnp.abs(back - u))) < 1e-5


def test_ngon_rejects_non_static_or_too_few_blades():
    u = uniforms(4)
    with pytest.raises(ValueError):
        warp.square_to_uniform_ngon(u, 2)
    with pytest.raises(ValueError):
        warp.square_to_uniform_ngon(u, 5.0)


# ------------------------------------------------------------------ gradients


@pytest.mark.parametrize(
    "name, point",
    [
        ("square_to_uniform_disk_concentric", [0.5, 0.5]),  # disc centre: r = 0
        ("uniform_disk_to_square_concentric", [0.0, 0.0]),
        ("square_to_cosine_hemisphere", [1.0, 0.5]),  # rim: sqrt(1 - r^2) at 0
        ("square_to_uniform_hemisphere", [0.5, 0.5]),
        ("square_to_uniform_sphere", [0.3, 0.0]),  # pole: sqrt(1 - z^2) at 0
        ("uniform_sphere_to_square", [0.0, 0.0, 1.0]),  # atan2(0, 0)
    ],
)
def test_warp_gradient_is_finite_at_its_singular_point(name, point):
    jac = jax.jit(jax.jacfwd(getattr(warp, name)))(jnp.asarray(point, jnp.float32))
    assert np.all(np.isfinite(np.asarray(jac))), jac


def test_ngon_gradient_is_finite_at_the_centre():
    jac = jax.jit(jax.jacfwd(lambda u: warp.square_to_uniform_ngon(u, 5, 0.0)))(jnp.asarray([0.0, 0.5], jnp.float32))
    assert np.all(np.isfinite(np.asarray(jac)))
    jac = jax.jit(jax.jacfwd(lambda p: warp.uniform_ngon_to_square(p, 5, 0.0)))(jnp.zeros(2, jnp.float32))
    assert np.all(np.isfinite(np.asarray(jac)))


# ------------------------------------------------------------------ frames


def test_coordinate_system_is_right_handed_orthonormal(jitted):
    n = jitted["square_to_uniform_sphere"](uniforms(100_000, seed=3))
    # Include the poles and the z = 0 plane, where branchy constructions break.
    n = jnp.concatenate([n, jnp.asarray([[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, -1, 0]], jnp.float32)])
    s, t = jitted["coordinate_system"](n)
    for a, b in ((s, t), (s, n), (t, n)):
        assert float(jnp.max(jnp.abs(jnp.sum(a * b, axis=-1)))) < 1e-5
    for a in (s, t):
        assert float(jnp.max(jnp.abs(jnp.linalg.norm(a, axis=-1) - 1))) < 1e-5
    assert float(jnp.max(jnp.abs(jnp.cross(s, t) - n))) < 1e-5


def test_to_world_and_to_local_are_inverse_and_map_z_to_the_normal(jitted):
    n = jitted["square_to_uniform_sphere"](uniforms(10_000, seed=4))
    v = jitted["square_to_uniform_sphere"](uniforms(10_000, seed=5))
    back = jitted["to_local"](jitted["to_world"](v, n), n)
    assert float(jnp.max(jnp.abs(back - v))) < 1e-5
    z = jnp.broadcast_to(jnp.asarray([0.0, 0.0, 1.0], jnp.float32), n.shape)
    assert float(jnp.max(jnp.abs(jitted["to_world"](z, n) - n))) < 1e-6
    # Cosine samples land in the hemisphere around the normal.
    local = jitted["square_to_cosine_hemisphere"](uniforms(10_000, seed=6))
    assert float(jnp.min(jnp.sum(jitted["to_world"](local, n) * n, axis=-1))) >= -1e-6
