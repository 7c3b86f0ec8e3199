"""Image-based environments: the equirectangular environment light (conventions,
lookup, importance sampling), the cube-map skybox, and the tessellated sky.  (The
bilinear 2-D density under the environment's NEE has its own tests in
test_bilinear2d.py.)

Two kinds of chi-square test are used.  The project's harness (``chi2_test``)
integrates the pdf with Simpson's rule per histogram cell, which is accurate for
smooth densities only: across a sharp peak (the real sun, a few texels wide) a
cell straddling the peak's kinks is mis-integrated and the expected counts would be
wrong, not the sampler.  For maps with a sun the histogram cells are the density's
own knot patches instead, over which the density per unit (u, v) area, ``pdf * 2
pi^2 sin(theta)`` (the Jacobian of the equirectangular map), is bilinear, so the
2 x 2 Gauss-Legendre rule gives each cell's expected count exactly; they are
compared with the same pooled Pearson statistic (``pooled_chi2``).
"""

from __future__ import annotations

import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

from jaxrt.lights.cubemap import FACE_NAMES, cube_map, cube_radiance, direction_to_face_uv, load_cube_map
from jaxrt.lights.envmap import (
    direction_to_uv,
    env_pdf,
    env_radiance,
    environment_map,
    load_environment_map,
    sample_env,
    sampling_knots,
    uv_to_direction,
)
from jaxrt.lights.tessellated_sky import tessellate_sky
from jaxrt.testing import chi2_test, pdf_integral
from jaxrt.testing.chi2 import pooled_chi2, sidak_significance

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scenes", "lights")
HILLY = os.path.join(DATA, "env", "hilly_terrain_01_1k.hdr")
HUMUS = os.path.join(DATA, "cubemap")
# chi-square tests in this module, for the Sidak correction.
CHI2_TEST_COUNT = 5

sample_env_jit = jax.jit(sample_env)
env_pdf_jit = jax.jit(env_pdf)
env_radiance_jit = jax.jit(env_radiance)
cube_radiance_jit = jax.jit(cube_radiance)
face_uv_jit = jax.jit(direction_to_face_uv)
to_uv = {c: jax.jit(lambda d, c=c: direction_to_uv(d, c)) for c in ("mitsuba", "lecture")}
to_dir = {c: jax.jit(lambda uv, c=c: uv_to_direction(uv, c)) for c in ("mitsuba", "lecture")}


def _uniforms(n, seed):
    return jnp.asarray(np.random.default_rng(seed).random((n, 2), dtype=np.float32))


def _exact_p_value(observed, expected):
    stat, dof, _, _ = pooled_chi2(observed, expected)
    return float(scipy.stats.chi2.sf(stat, dof)) if math.isfinite(stat) and dof > 0 else 0.0


def _unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ------------------------------------------------------------------ conventions


@pytest.mark.parametrize("convention", ["mitsuba", "lecture"])
def test_conventions_round_trip(convention):
    uv = np.random.default_rng(5).random((10_000, 2)).astype(np.float32)
    uv[:, 1] = 0.001 + 0.998 * uv[:, 1]  # away from the poles, where u is undefined
    back = np.asarray(to_uv[convention](to_dir[convention](jnp.asarray(uv))))
    du = np.abs(back[:, 0] - uv[:, 0])
    assert np.max(np.minimum(du, 1 - du)) < 1e-4
    assert np.max(np.abs(back[:, 1] - uv[:, 1])) < 1e-4
    d = _unit(np.random.default_rng(6).normal(size=(10_000, 3))).astype(np.float32)
    again = np.asarray(to_dir[convention](to_uv[convention](jnp.asarray(d))))
    assert np.max(np.abs(again - d)) < 1e-4


def test_conventions_documented_values():
    d = jnp.asarray([[0, 0, -1], [1, 0, 0], [0, 0, 1], [0, 1, 0]], jnp.float32)
    m = np.asarray(to_uv["mitsuba"](d))
    lec = np.asarray(to_uv["lecture"](d))
    np.testing.assert_allclose(m[:3], [[0, 0.5], [0.25, 0.5], [0.5, 0.5]], atol=1e-6)
    assert m[3, 1] == 0
    # The lecture mapping is the Mitsuba one turned by half a turn in u.
    np.testing.assert_allclose(np.mod(lec[:3, 0] - m[:3, 0], 1.0), 0.5, atol=1e-6)
    np.testing.assert_allclose(lec[:, 1], m[:, 1], atol=1e-7)
    # The lecture formulas as written: u' = 2u, theta = pi (u' - 1), phi = pi v.
    uv = np.random.default_rng(7).random((100, 2))
    theta, phi = math.pi * (2 * uv[:, 0] - 1), math.pi * uv[:, 1]
    expected = np.stack([np.sin(phi) * np.sin(theta), np.cos(phi), -np.sin(phi) * np.cos(theta)], -1)
    np.testing.assert_allclose(np.asarray(to_dir["lecture"](jnp.asarray(uv, jnp.float32))), expected, atol=1e-5)


# ------------------------------------------------------------------ environment map


def _smooth_map(h=32, w=64):
    """Smooth colours, dark towards the poles (see test_env_chi2_sphere_domain)."""
    v = (np.arange(h) + 0.5) / h
    u = (np.arange(w) + 0.5) / w
    uu, vv = np.meshgrid(u, v)
    lobe = 1.0 + 2.0 * np.exp(-((uu - 0.3) ** 2 + (vv - 0.4) ** 2) / 0.05)
    base = lobe * np.sin(math.pi * vv) ** 2
    return np.stack([base, 0.8 * base, 0.5 * base + 0.1 * np.sin(math.pi * vv) ** 2], -1)


def test_env_chi2_sphere_domain():
    # A smooth map whose pole rows are dark: the density per steradian is then
    # smooth on the sphere (the harness integrates it accurately), whereas a bright
    # pole row has a 1 / sin(theta) peak at the pole that Simpson cannot resolve.
    # The harness's sphere has its poles on +-Z; the map's are on +-Y, so turn the
    # map's +Y to world +Z (90 degrees about +X) to put the poles on the poles.
    y_to_z = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    env = environment_map(_smooth_map(), convention="lecture", to_world=y_to_z)
    result = chi2_test(
        lambda u: sample_env_jit(env, u)[0],
        lambda d: env_pdf_jit(env, d),
        "sphere",
        sample_count=500_000,
        # Fine cells: the density still steps at every pixel row, which Simpson
        # integrates to ~2e-3 at (32, 16) x 16 but ~4e-4 at (64, 64) x 16.
        res=(64, 64),
        ires=16,
    )
    assert result.passed(test_count=CHI2_TEST_COUNT), result.summary()


@pytest.fixture(scope="module")
def hilly_full():
    return load_environment_map(HILLY)


def _downsample(img, f):
    h, w, _ = img.shape
    return img.reshape(h // f, f, w // f, f, 3).mean(axis=(1, 3))


def _exact_env_chi2(env, n, seed):
    """Exact chi-square of sample_env over the NEE density's knot patches (see module
    doc): cells in ``(u' = u - 1/(2W) mod 1, v)``, W columns by the R - 1 strips."""
    w = env.image.shape[1]
    row_y = np.asarray(env.dist.row_y, np.float64)
    d, _, pdf = sample_env_jit(env, _uniforms(n, seed))
    uv = np.asarray(to_uv[env.convention](np.asarray(d) @ np.asarray(env.to_world)), np.float64)
    uk = np.mod(uv[:, 0] - 0.5 / w, 1.0)
    col = np.clip(np.floor(uk * w).astype(int), 0, w - 1)
    row = np.clip(np.searchsorted(row_y, uv[:, 1], side="right") - 1, 0, row_y.size - 2)
    strips = row_y.size - 1
    observed = np.bincount(row * w + col, minlength=strips * w).reshape(strips, w)
    mass = np.zeros((strips, w))
    c0, y0 = np.meshgrid(np.arange(w) / w, row_y[:-1])
    _, hy = np.meshgrid(np.arange(w), np.diff(row_y))
    for gx in (0.5 - 0.5 / math.sqrt(3), 0.5 + 0.5 / math.sqrt(3)):
        for gy in (0.5 - 0.5 / math.sqrt(3), 0.5 + 0.5 / math.sqrt(3)):
            u_pt, v_pt = c0 + gx / w + 0.5 / w, y0 + gy * hy
            dirs = to_dir[env.convention](jnp.asarray(np.stack([u_pt.ravel() % 1, v_pt.ravel()], -1), jnp.float32))
            p = np.asarray(env_pdf_jit(env, dirs @ env.to_world.T), np.float64).reshape(mass.shape)
            mass += p * 2 * math.pi**2 * np.sin(math.pi * v_pt) * hy / w / 4
    return _exact_p_value(observed, n * mass), float(mass.sum()), np.asarray(d), np.asarray(pdf)


def test_env_chi2_hilly_downsampled(hilly_full):
    img = _downsample(np.asarray(hilly_full.image), 8)  # 64 x 128, sun kept
    rot = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    env = environment_map(img, to_world=rot)
    p_value, total, d, pdf = _exact_env_chi2(env, 400_000, 8)
    assert p_value > sidak_significance(0.01, CHI2_TEST_COUNT), p_value
    assert abs(total - 1) < 1e-4
    assert np.all(pdf > 0) and np.all(np.isfinite(pdf))
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1, atol=1e-5)
    # The same map without rotation, the lecture convention and the Simpson harness
    # integral on the sphere (the map is not smooth, so only a loose tolerance).
    y_to_z = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # map poles on the harness's
    env2 = environment_map(img, convention="lecture", to_world=y_to_z)
    p2, total2, _, _ = _exact_env_chi2(env2, 200_000, 9)
    assert p2 > sidak_significance(0.01, CHI2_TEST_COUNT), p2
    assert abs(pdf_integral(lambda x: env_pdf_jit(env2, x), "sphere", res=(128, 64), ires=8) - 1) < 2e-2


def test_env_compensated_chi2_hilly_downsampled(hilly_full):
    # MIS compensation leaves most of the map at density 0: a sample there would make
    # the statistic infinite, and the knot patches' exact masses test the rest.
    img = _downsample(np.asarray(hilly_full.image), 8)
    env = environment_map(img, compensation=1.0)
    p_value, total, _, pdf = _exact_env_chi2(env, 400_000, 15)
    assert p_value > sidak_significance(0.01, CHI2_TEST_COUNT), p_value
    assert abs(total - 1) < 1e-4
    assert np.all(pdf > 0)
    knots = np.asarray(env.dist.values)
    assert 0.2 < np.mean(knots == 0) < 0.99  # compensation did remove part of the map


def test_env_compensation_subtracts_the_mean_luminance_over_the_sphere():
    img = _smooth_map(16, 32).astype(np.float32)
    plain, row_y = sampling_knots(img)
    for c in (0.5, 1.0, 2.0):
        values, rows = sampling_knots(img, compensation=c)
        np.testing.assert_array_equal(rows, row_y)
        # The knots' luminance (the Mitsuba layout: rows at v = j / (H - 1), the last
        # column repeating the first) and its sin(theta)-weighted mean, by hand.
        lum = np.concatenate([img, img[:, :1]], axis=1).astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])
        sin_theta = np.sin(math.pi * np.linspace(0, 1, 16))
        mean = np.sum(lum[:, :-1] * sin_theta[:, None]) / (32 * sin_theta.sum())
        np.testing.assert_allclose(values, np.maximum(lum - c * mean, 0) * sin_theta[:, None], rtol=1e-6, atol=1e-9)
        assert np.all((values > 0) <= (plain > 0))
    with pytest.raises(ValueError, match="nowhere brighter"):
        sampling_knots(np.full((8, 16, 3), 0.5, np.float32), compensation=1.0)


def test_env_sample_pdf_equals_env_pdf():
    env = environment_map(_smooth_map(16, 32) + 0.01, scale=[2.0, 1.0, 0.5])
    d, radiance, pdf = sample_env_jit(env, _uniforms(20_000, 10))
    np.testing.assert_array_equal(np.asarray(pdf), np.asarray(env_pdf_jit(env, d)))
    np.testing.assert_allclose(np.asarray(radiance), np.asarray(env_radiance_jit(env, d)), rtol=1e-6)
    # The pole rows (weak but positive radiance) have positive density.
    poles = jnp.asarray([[0, 1, 0.001], [0.001, -1, 0]], jnp.float32)
    assert np.all(np.asarray(env_pdf_jit(env, poles)) > 0)


def test_env_floor_covers_pixels_with_radiance():
    img = np.zeros((8, 16, 3), np.float32)
    img[3, 5] = [1e4, 1e4, 1e4]
    img[0, 0] = [1e-8, 0, 0]  # tiny radiance in the pole row
    img[6, 9] = [0.5, -0.5, 0.0]  # luminance < 0 but some radiance
    for convention, knots in (("mitsuba", 4), ("lecture", 6)):
        env = environment_map(img, convention=convention)
        values = np.asarray(env.dist.values)
        # One knot per radiant texel, the wrapped column 0 twice, and with the centred
        # layout the pole knot repeating row 0 (twice: columns 0 and W).
        assert np.count_nonzero(values) == knots, convention
        # Every direction in which the looked-up radiance is not zero has a density.
        g = (np.arange(5) + 0.5) / 5
        cu, cv = np.meshgrid(np.arange(16), np.arange(8))
        u, v = np.broadcast_arrays((cu[..., None, None] + g) / 16, (cv[..., None, None] + g[:, None]) / 8)
        d = to_dir[convention](jnp.asarray(np.stack([u, v], -1).reshape(-1, 2), jnp.float32))
        lit = np.abs(np.asarray(env_radiance_jit(env, d))).sum(-1) > 0
        assert lit.sum() > 100, convention
        assert np.all(np.asarray(env_pdf_jit(env, d))[lit] > 0), convention


def test_env_rotation_looks_up_rotated_direction():
    img = np.random.default_rng(11).random((32, 64, 3)).astype(np.float32)
    c, s = 0.0, 1.0  # 90 degrees about +Y: x -> -z, z -> x
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    plain = environment_map(img)
    turned = environment_map(img, to_world=rot)
    d = _unit(np.random.default_rng(12).normal(size=(2000, 3))).astype(np.float32)
    world = (d @ rot.T).astype(np.float32)
    np.testing.assert_allclose(
        np.asarray(env_radiance_jit(turned, world)), np.asarray(env_radiance_jit(plain, d)), atol=1e-4
    )
    np.testing.assert_allclose(np.asarray(env_pdf_jit(turned, world)), np.asarray(env_pdf_jit(plain, d)), rtol=1e-3)
    # Concretely: the map's -Z (u = 0) ends up at world -X.
    np.testing.assert_allclose(
        np.asarray(env_radiance_jit(turned, jnp.asarray([[-1.0, 0, 0]]))),
        np.asarray(env_radiance_jit(plain, jnp.asarray([[0, 0, -1.0]]))),
        atol=1e-5,
    )


def test_env_bilinear_lookup():
    img = np.zeros((4, 8, 3), np.float32)
    img[1, 0] = 1.0
    img[1, 7] = 3.0
    env = environment_map(img, scale=2.0)
    # u = 0 lies half way between the centres of columns 7 and 0 (wrap).  Mitsuba's
    # rows run from pole to pole: row 1 of 4 is at v = 1/3 (its envmap scales v by
    # H - 1), and half way to row 2 the value is halved.
    d = to_dir["mitsuba"](jnp.asarray([[0.0, 1.0 / 3], [0.0, 1.5 / 3], [0.0, 1.5 / 4]], jnp.float32))
    np.testing.assert_allclose(np.asarray(env_radiance_jit(env, d))[:2], [[4.0] * 3, [2.0] * 3], rtol=1e-4)
    # ... which is not the pixel-centre lookup: at row 1's centre, v = 1.5 / 4, Mitsuba
    # is 1/8 of a row past row 1 (y = 0.375 * 3 = 1.125), so 4 * 7/8.
    np.testing.assert_allclose(np.asarray(env_radiance_jit(env, d))[2], [3.5] * 3, rtol=1e-4)
    # Scaling a direction changes nothing.
    np.testing.assert_allclose(np.asarray(env_radiance_jit(env, 7.0 * d))[:1], [[4.0, 4.0, 4.0]], rtol=1e-4)
    # The lecture convention interpolates between pixel centres in v too (the same
    # (u, v) indexes the image in both conventions; only the direction differs).
    lecture = environment_map(img, scale=2.0, convention="lecture")
    d = to_dir["lecture"](jnp.asarray([[0.0, 1.5 / 4]], jnp.float32))
    np.testing.assert_allclose(np.asarray(env_radiance_jit(lecture, d)), [[4.0, 4.0, 4.0]], rtol=1e-4)


def test_env_constant_map_is_uniform():
    env = environment_map(np.full((512, 1024, 3), 0.7, np.float32))
    target = 1 / (4 * math.pi)
    # At pixel centres: the uniform density up to the linear interpolation of
    # sin(theta) between knot rows and the trapezoid rule on its integral, both
    # ~(pi / H)^2 / 8 relative.
    uu, vv = np.meshgrid((np.arange(0, 1024, 7) + 0.5) / 1024, (np.arange(512) + 0.5) / 512)
    centres = to_dir["mitsuba"](jnp.asarray(np.stack([uu.ravel(), vv.ravel()], -1), jnp.float32))
    np.testing.assert_allclose(np.asarray(env_pdf_jit(env, centres)), target, rtol=1e-3)
    # Anywhere with sin(theta) > 0.5, the same.  (The piecewise-constant density this
    # replaced went as sin(theta_centre) / sin(theta) inside a row and needed 1e-2.)
    d = _unit(np.random.default_rng(13).normal(size=(50_000, 3)))
    d = d[np.abs(d[:, 1]) < math.sqrt(0.75)].astype(np.float32)
    np.testing.assert_allclose(np.asarray(env_pdf_jit(env, d)), target, rtol=1e-3)
    np.testing.assert_allclose(np.asarray(env_radiance_jit(env, d)), 0.7, rtol=1e-5)


def test_env_hilly_sun_gets_its_share(hilly_full):
    env = hilly_full
    img = np.asarray(env.image, np.float64)
    lum = img @ np.array([0.2126, 0.7152, 0.0722])
    h, w = lum.shape
    sun = lum > 0.01 * lum.max()  # the sun's disc and its immediate glow
    power = lum * np.sin(math.pi * (np.arange(h) + 0.5) / h)[:, None]
    sun_power_share = power[sun].sum() / power.sum()
    d, _, pdf = sample_env_jit(env, _uniforms(200_000, 14))
    uv = np.asarray(to_uv["mitsuba"](d))
    col = np.clip(np.floor(uv[:, 0] * w).astype(int), 0, w - 1)
    row = np.clip(np.floor(uv[:, 1] * h).astype(int), 0, h - 1)
    sample_share = sun[row, col].mean()
    solid_angle_share = (np.sin(math.pi * (np.arange(h) + 0.5) / h)[:, None] * sun).sum() * 2 * math.pi**2 / (h * w) / (4 * math.pi)
    print(
        f"hilly sun: {sun.sum()} pixels, {solid_angle_share:.2e} of the sphere, "
        f"{sun_power_share:.3f} of the power, {sample_share:.3f} of the samples"
    )
    assert abs(sample_share - sun_power_share) < 0.01
    assert sample_share > 0.2
    assert sample_share > 1000 * solid_angle_share


# ------------------------------------------------------------------ cube map


def test_cube_face_centres():
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float32)
    face, st = face_uv_jit(jnp.asarray(axes))
    np.testing.assert_array_equal(np.asarray(face), np.arange(6))
    np.testing.assert_allclose(np.asarray(st), 0.5, atol=1e-7)
    # Orientation: the side faces' first row looks up, +Y's first row towards -Z.
    _, st_up = face_uv_jit(jnp.asarray([[1, 0.5, 0], [0, 1, -0.5]], jnp.float32))
    assert np.asarray(st_up)[:, 1].max() < 0.5


def test_cube_constant_faces_and_scale_invariance():
    colours = np.random.default_rng(15).random((6, 3)).astype(np.float32)
    cube = cube_map(np.broadcast_to(colours[:, None, None, :], (6, 4, 4, 3)))
    d = _unit(np.random.default_rng(16).normal(size=(5000, 3))).astype(np.float32)
    major = np.argmax(np.abs(d), axis=1)
    face = 2 * major + (np.take_along_axis(d, major[:, None], 1)[:, 0] < 0)
    np.testing.assert_allclose(np.asarray(cube_radiance_jit(cube, d)), colours[face], rtol=1e-6)
    factor = np.random.default_rng(17).uniform(1e-3, 1e3, size=(5000, 1)).astype(np.float32)
    np.testing.assert_allclose(
        np.asarray(cube_radiance_jit(cube, d * factor)), np.asarray(cube_radiance_jit(cube, d)), rtol=1e-6
    )


@pytest.fixture(scope="module")
def humus():
    return load_cube_map(HUMUS, flip_sides=True)


def test_cube_humus_orientation(humus):
    faces = np.asarray(humus.faces)
    assert faces.shape == (6, 512, 512, 3) and faces.max() <= 1.0
    lum = faces @ np.array([0.2126, 0.7152, 0.0722])
    blue = faces[..., 2].mean(axis=(1, 2)) / faces.sum(-1).mean(axis=(1, 2))
    up, down = FACE_NAMES.index("posy"), FACE_NAMES.index("negy")
    assert lum[up].mean() > lum[down].mean()
    assert blue[up] > blue[down]
    # Directions just above the horizon are bluer than just below, on every side.
    rng = np.random.default_rng(18)
    az = rng.uniform(0, 2 * math.pi, 4000)
    for elev, sign in ((0.3, 1), (-0.3, -1)):
        d = np.stack([np.cos(az), np.full_like(az, elev), np.sin(az)], -1).astype(np.float32)
        rgb = np.asarray(cube_radiance_jit(humus, d))
        ratio = (rgb[:, 2] / rgb.sum(-1)).mean()
        if sign > 0:
            above = ratio
        else:
            below = ratio
    assert above > below
    # Same value for any positive multiple of a direction (no camera position).
    d = _unit(rng.normal(size=(1000, 3))).astype(np.float32)
    np.testing.assert_allclose(
        np.asarray(cube_radiance_jit(humus, 50.0 * d)), np.asarray(cube_radiance_jit(humus, d)), atol=1e-5
    )


# ------------------------------------------------------------------ tessellated sky


def test_tessellated_constant_map():
    env = environment_map(np.full((16, 32, 3), [0.2, 0.5, 1.5], np.float32))
    dirs, radiance, solid_angle = tessellate_sky(env, subdivisions=2)
    assert dirs.shape == (320, 3, 3) and radiance.shape == (320, 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1, atol=1e-12)
    np.testing.assert_allclose(radiance, np.broadcast_to([0.2, 0.5, 1.5], radiance.shape), rtol=1e-5)
    assert abs(solid_angle.sum() / (4 * math.pi) - 1) < 5e-3


def test_tessellated_bright_direction():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3)
    d0 = _unit(np.asarray(sphere.vertices)[np.asarray(sphere.faces)[200]].mean(axis=0))
    h, w = 128, 256
    uu, vv = np.meshgrid((np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h)
    dirs = np.asarray(to_dir["mitsuba"](jnp.asarray(np.stack([uu.ravel(), vv.ravel()], -1), jnp.float32)))
    near = (dirs @ d0 > math.cos(math.radians(2.0))).reshape(h, w)
    img = np.where(near[..., None], 1000.0, 1.0).astype(np.float32) * np.ones(3, np.float32)
    tri, radiance, solid_angle = tessellate_sky(environment_map(img), subdivisions=3)
    assert tri.shape[0] == 1280
    assert abs(solid_angle.sum() / (4 * math.pi) - 1) < 5e-3
    brightest = int(np.argmax(radiance[:, 1]))
    centroid = _unit(tri[brightest].mean(axis=0))
    assert centroid @ d0 > math.cos(math.radians(1.0))
    assert radiance[brightest, 1] > 10 * np.median(radiance[:, 1])


def test_tessellated_sky_sampler_follows_its_exact_density():
    """The tessellated sky as a NEE sampler (triangle by average power, then uniform
    on the flat triangle, projected): chi-square of its directions against the exact
    density, which integrates to 1; its sampled density equals the exact one; and
    the tabulated MIS density equals the exact one at most directions."""
    from jaxrt.lights.tessellated_sky import (
        sample_tessellated_sky,
        tessellated_sky_mis_pdf,
        tessellated_sky_pdf,
        tessellated_sky_sampler,
    )

    image = np.ones((16, 32, 3), np.float32)
    image[2:5, 20:24] = 50.0  # a bright patch: triangles of very different power
    sky = tessellated_sky_sampler(environment_map(image), subdivisions=2)

    def exact_pdf(d):
        # tessellated_sky_pdf row by row, in chunks whose (rows x triangles)
        # temporaries stay in cache (0.7x the time on 5e5 directions; each row's
        # density is computed alone, so the values are the same).
        d = np.asarray(d)
        return np.concatenate([tessellated_sky_pdf(sky, d[i : i + 65536]) for i in range(0, len(d), 65536)])

    def sample(u):
        return sample_tessellated_sky(sky, u[:, 2], u[:, :2])[0]

    def pdf(d):
        return jnp.asarray(exact_pdf(d), jnp.float32)

    # The density jumps at every triangle edge (neighbours differ up to 50x in power),
    # which the harness's Simpson cell integrals only resolve on a fine sub-grid:
    # at ires 8 or 16 the expected counts are off by more than the noise of 4e5
    # samples (we measured p ~ 1e-10); at 32 they are not, and the grid total is
    # within 1e-3 of 1 (3e-3 allowed; the exact integral is checked by Monte Carlo below).
    result = chi2_test(jax.jit(sample), pdf, "sphere", sample_count=400_000, res=(32, 16), ires=32, sample_dim=3)
    assert result.passed(test_count=CHI2_TEST_COUNT, integral_tolerance=3e-3), result.summary()
    u = jnp.asarray(np.random.default_rng(5).random((2000, 3)), jnp.float32)
    d, density = jax.jit(lambda u: sample_tessellated_sky(sky, u[:, 2], u[:, :2]))(u)
    np.testing.assert_allclose(np.asarray(density), tessellated_sky_pdf(sky, np.asarray(d)), rtol=2e-4)
    # Monte Carlo integral of the exact density over the sphere: uniform directions.
    g = np.random.default_rng(6).normal(size=(400_000, 3))
    assert np.mean(exact_pdf(g)) * 4 * np.pi == pytest.approx(1.0, abs=5e-3)
    close = np.abs(np.asarray(tessellated_sky_mis_pdf(sky, d)) / np.asarray(density) - 1) < 0.05
    assert close.mean() > 0.8  # nearest-cell table: off only near triangle edges


def test_tessellated_average_lights_with_the_chosen_triangles_average():
    """The lecture's biased variant: NEE's radiance is the triangle's average, the
    direction and densities those of the unbiased sampler (same uniforms, same
    draw), so on a map that is constant inside every triangle it is exact and on a
    bright patch it is not."""
    from types import SimpleNamespace

    from jaxrt.lights.environment import sample_environment
    from jaxrt.lights.tessellated_sky import tessellated_sky_sampler
    from jaxrt.sampling.discrete import sample_discrete

    image = np.ones((16, 32, 3), np.float32)
    image[2:5, 20:24] = 50.0
    env = environment_map(image)
    sky = tessellated_sky_sampler(env, subdivisions=2)
    emitters = SimpleNamespace(envmap=env, skybox=None, sky_sampler=sky)
    rng = np.random.default_rng(16)
    u, u_choice = jnp.asarray(rng.random((4000, 2)), jnp.float32), jnp.asarray(rng.random(4000), jnp.float32)
    exact = sample_environment(emitters, "tessellated", u, u_choice)
    average = sample_environment(emitters, "tessellated_average", u, u_choice)
    for a, b in zip((exact[0], exact[2], exact[3]), (average[0], average[2], average[3])):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    triangle = np.asarray(jax.jit(lambda v: sample_discrete(sky.dist, v)[0])(u_choice))
    np.testing.assert_array_equal(np.asarray(average[1]), np.asarray(sky.radiance)[triangle])
    # Away from the patch the map is 1 everywhere: the average is exact.
    dim = np.asarray(sky.radiance)[triangle, 1] < 1.0001
    np.testing.assert_allclose(np.asarray(average[1])[dim], np.asarray(exact[1])[dim], rtol=1e-4)
    assert np.abs(np.asarray(average[1])[~dim] - np.asarray(exact[1])[~dim]).max() > 1.0  # the blur
