"""jaxrt.render with the ``ao`` integrator: unbiased against analytic answers, an honest
variance estimate, and a render loop that does what its docstring says.

The analytic scene is a large grey floor (albedo ``A``) in the plane z = 0, normal +z,
with a square occluder of half-size ``S`` parallel to it at height ``H``, centred over
the point the camera looks at.  The camera sits between the two at ``z = H / 2`` and
looks straight down with a 0.5 degree field of view, so every pixel sees the floor
within ~3e-3 of the point under the occluder's centre.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt import progressive
from jaxrt.sampling.rng import base_key

A = 0.6  # floor albedo
H = 1.0  # occluder height
S = 1.0  # occluder half-size: s/h = 1 gives F ~ 0.554
CAMERA_Z = 0.5 * H
FOV = 0.5  # degrees
FILM = 32
SPP = 16


# --------------------------------------------------------------------------------------
# the analytic answer


def corner_view_factor(x: float, y: float) -> float:
    """View factor from a differential area to a parallel rectangle whose corner lies on
    the element's normal.

    With the rectangle of sides a, b at distance c, ``x = a / c``, ``y = b / c``:

        F = 1/(2 pi) [ x/sqrt(1+x^2) atan(y/sqrt(1+x^2)) + y/sqrt(1+y^2) atan(x/sqrt(1+y^2)) ]

    (Howell's catalog of configuration factors, "plane element dA1 to a plane parallel
    rectangle; normal to element passes through a corner of the rectangle"; also
    Modest, *Radiative Heat Transfer*, appendix D.)  It is the integral of
    ``cos(theta) / pi`` over the rectangle's solid angle, which is exactly the
    probability that a cosine-sampled direction hits the rectangle (Nusselt's analogue),
    i.e. the occluded fraction that AO estimates.
    """
    sx, sy = math.sqrt(1 + x * x), math.sqrt(1 + y * y)
    return (x / sx * math.atan(y / sx) + y / sy * math.atan(x / sy)) / (2 * math.pi)


def square_view_factor(half_size: float, height: float, dx: float = 0.0, dy: float = 0.0) -> float:
    """View factor from a floor element at (dx, dy) to the square [-s, s]^2 at `height`.

    The square splits into four rectangles that each have a corner above the element
    (sides ``s +- dx`` by ``s +- dy``; all positive while |dx|, |dy| < s), so
    ``F = sum of four corner factors``; at the centre ``F = 4 F_corner(s/h, s/h)``.
    """
    return sum(
        corner_view_factor((half_size + ex * dx) / height, (half_size + ey * dy) / height)
        for ex in (-1, 1)
        for ey in (-1, 1)
    )


def test_square_view_factor_limits():
    # A huge square covers the whole hemisphere.
    assert square_view_factor(1e6, 1.0) == pytest.approx(1.0, abs=1e-5)
    # A tiny square at distance h along the normal: F ~ area cos^2 / (pi h^2), cos = 1.
    s = 1e-3
    assert square_view_factor(s, 1.0) == pytest.approx((2 * s) ** 2 / math.pi, rel=1e-5)
    # Closed form at s/h = 1: (4/pi) (1/sqrt 2) atan(1/sqrt 2).
    assert square_view_factor(1.0, 1.0) == pytest.approx(
        4 / math.pi * math.atan(1 / math.sqrt(2)) / math.sqrt(2), rel=1e-12
    )


def test_square_view_factor_matches_monte_carlo():
    """Cosine-sample the hemisphere in numpy and count hits on the square (off-centre
    too, which exercises the four-rectangle split)."""
    rng = np.random.default_rng(0)
    n = 400_000
    u1, u2 = rng.random(n), rng.random(n)
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    wx, wy, wz = r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1 - u1, 0))
    for s, h, dx, dy in [(1.0, 1.0, 0.0, 0.0), (0.5, 1.3, 0.2, -0.1)]:
        t = h / wz
        hit = (np.abs(dx + t * wx) < s) & (np.abs(dy + t * wy) < s)
        f = square_view_factor(s, h, dx, dy)
        se = math.sqrt(f * (1 - f) / n)
        assert abs(hit.mean() - f) < 4 * se, (s, h, dx, dy, hit.mean(), f)


# --------------------------------------------------------------------------------------
# scenes


def analytic_scene(*, occluder_z: float = H, distance: float | None = None, spp: int = SPP) -> dict:
    """Floor + occluder, camera between them looking down.  `occluder_z` < 0 puts the
    occluder under the floor, outside the hemisphere every AO ray samples: the same
    scene structure (no recompile) with nothing that can occlude."""
    scene = {
        "camera": {
            "fov": FOV,
            "look_at": {"origin": [0, 0, CAMERA_Z], "target": [0, 0, 0], "up": [0, 1, 0]},
        },
        "film": {"width": FILM, "height": FILM, "spp": spp},
        "materials": {"grey": {"type": "diffuse", "reflectance": A}},
        "shapes": [
            {"name": "floor", "type": "rectangle", "material": "grey", "transform": [{"scale": 100}]},
            {
                "name": "occluder",
                "type": "rectangle",
                "material": "grey",
                "transform": [{"scale": S}, {"translate": [0, 0, occluder_z]}],
            },
        ],
    }
    if distance is not None:
        scene["integrator"] = {"type": "ao", "distance": distance}
    return scene


@pytest.fixture(scope="module")
def analytic():
    """The analytic scene, compiled, and one 32x32, 16 spp render of it."""
    compiled = jaxrt.load_scene(analytic_scene())
    return compiled, jaxrt.render(compiled, seed=1, progress=False)


def expected_ao() -> tuple[float, float]:
    """``(p, mean)``: the unoccluded probability ``1 - F`` and the expected AO value."""
    p = 1.0 - square_view_factor(S, H)
    return p, A * p


# --------------------------------------------------------------------------------------
# the AO estimator


def test_ao_under_square_occluder_matches_view_factor(analytic):
    _, result = analytic
    p, expected = expected_ao()
    assert 0.3 < p < 0.7  # a meaningful, non-trivial occlusion
    n = result.image.shape[0] * result.image.shape[1] * result.spp
    # Each sample is A * Bernoulli(p): the standard error of the mean of all of them.
    se = A * math.sqrt(p * (1 - p) / n)
    # The pixels see floor points up to `reach` from the centre; F changes there by far
    # less than the noise, so one analytic value serves the whole film.
    reach = CAMERA_Z * math.tan(math.radians(FOV / 2))
    variation = abs(square_view_factor(S, H, reach, reach) - square_view_factor(S, H))
    assert A * variation < 0.01 * se
    image = result.image
    assert image.shape == (FILM, FILM, 3)
    np.testing.assert_array_equal(image[..., 0], image[..., 1])  # grey: one visibility per sample
    np.testing.assert_array_equal(image[..., 0], image[..., 2])
    mean = float(image[..., 0].mean())
    assert abs(mean - expected) < 4 * se, f"mean {mean}, expected {expected} +- {se}"
    # Each per-pixel sample is 0 or A, so every pixel mean is a multiple of A / spp.
    k = image[..., 0] * result.spp / A
    np.testing.assert_allclose(k, np.round(k), atol=1e-4)


def test_ao_does_not_depend_on_the_size_of_a_distant_floor():
    """AO is scale-invariant: s = h = 0.1 has the same answer as s = h = 1.  The floor
    stays 200 x 200, which changes nothing a hemisphere ray from the centre can see, but
    a secondary-ray offset proportional to the scene's size (not to the hit point's
    float32 error) lifts the AO origin towards the occluder and biases the estimate."""
    scale = 0.1
    scene = analytic_scene()
    scene["shapes"][1]["transform"] = [{"scale": S * scale}, {"translate": [0, 0, H * scale]}]
    scene["camera"]["look_at"]["origin"] = [0, 0, CAMERA_Z * scale]
    result = jaxrt.render(jaxrt.load_scene(scene), spp=64, seed=3, progress=False)
    p, expected = expected_ao()
    n = result.image.shape[0] * result.image.shape[1] * result.spp
    se = A * math.sqrt(p * (1 - p) / n)
    mean = float(result.image[..., 0].mean())
    assert abs(mean - expected) < 4 * se, f"mean {mean}, expected {expected} +- {se}"


def test_ao_without_occluder_is_exactly_the_albedo():
    result = jaxrt.render(jaxrt.load_scene(analytic_scene(occluder_z=-H)), seed=1, progress=False)
    np.testing.assert_array_equal(result.image, np.float32(A))
    # Only float32 rounding of second_moment - mean^2 is left of the variance.
    assert np.all(result.variance <= 1e-7)


def test_ao_distance_shorter_than_the_occluder_height_sees_no_occlusion():
    result = jaxrt.render(jaxrt.load_scene(analytic_scene(distance=0.5 * H)), seed=1, progress=False)
    np.testing.assert_array_equal(result.image, np.float32(A))
    assert np.all(result.variance <= 1e-7)


def test_ao_distance_longer_than_the_occluder_still_occludes(analytic):
    """A finite `distance` that reaches every point of the occluder (the far corners are
    at sqrt(2 s^2 + h^2) = 1.74) gives the same answer as an infinite one."""
    result = jaxrt.render(jaxrt.load_scene(analytic_scene(distance=2.0)), seed=1, progress=False)
    np.testing.assert_array_equal(result.image, analytic[1].image)


# --------------------------------------------------------------------------------------
# the variance estimate


def _var_of_sample_variance(sigma2: float, mu4: float, n: int) -> float:
    """Variance of the unbiased sample variance of n iid values with variance `sigma2`
    and central fourth moment `mu4`."""
    return mu4 / n - sigma2**2 * (n - 3) / (n * (n - 1))


def test_variance_estimate_matches_bernoulli_variance(analytic):
    _, result = analytic
    p, _ = expected_ao()
    q = 1 - p
    n, pixels = result.spp, result.image.shape[0] * result.image.shape[1]
    var = result.variance[..., 0]
    assert np.all(np.isfinite(var)) and np.all(var >= 0)

    # Within a pixel: samples A * Bernoulli(p), sigma^2 = A^2 p q, mu4 = A^4 p q (1 - 3 p q).
    sigma2 = A**2 * p * q
    expected = sigma2 / n  # variance of the pixel mean
    sd_within = math.sqrt(_var_of_sample_variance(sigma2, A**4 * p * q * (1 - 3 * p * q), n) / pixels) / n
    assert 4 * sd_within < 0.05 * expected  # the test can resolve a few percent
    within = float(var.mean())
    assert abs(within - expected) < 4 * sd_within, f"{within} vs {expected} +- {sd_within}"

    # Across pixels: means A K / n with K ~ Binomial(n, p), iid over pixels.
    mean_var = A**2 * p * q / n
    mu4_mean = A**4 * n * p * q * (1 + 3 * (n - 2) * p * q) / n**4
    sd_across = math.sqrt(_var_of_sample_variance(mean_var, mu4_mean, pixels))
    across = float(result.image[..., 0].var(ddof=1))
    assert abs(across - expected) < 4 * sd_across
    assert abs(across - within) < 4 * (sd_across + sd_within)


def test_variance_is_nan_for_one_sample(analytic):
    result = jaxrt.render(analytic[0], spp=1, seed=3, progress=False)
    assert np.all(np.isnan(result.variance))


# --------------------------------------------------------------------------------------
# emitters and the environment

RADIANCE = [2.0, 3.0, 4.0]
ENVIRONMENT = [0.25, 0.5, 0.75]


def emitter_scene(origin, target, *, two_sided: bool = False, fov: float = 10.0) -> dict:
    """A black (reflectance 0) emissive square [-1, 1]^2 at z = 0, normal +z, under a
    constant environment.  One structure for every variant, so one compile."""
    return {
        "camera": {"fov": fov, "look_at": {"origin": origin, "target": target, "up": [0, 1, 0]}},
        "film": {"width": 8, "height": 8, "spp": 4},
        "materials": {"black": {"type": "diffuse", "reflectance": 0.0}},
        "shapes": [
            {
                "type": "rectangle",
                "material": "black",
                "emitter": {"type": "area", "radiance": RADIANCE, "two_sided": two_sided},
            }
        ],
        "emitters": [{"type": "constant", "radiance": ENVIRONMENT}],
    }


def render_dict(scene: dict, **kwargs) -> jaxrt.RenderResult:
    return jaxrt.render(jaxrt.load_scene(scene), progress=False, **kwargs)


def test_emitter_front_shows_its_radiance():
    result = render_dict(emitter_scene([0, 0, 2], [0, 0, 0]))
    np.testing.assert_array_equal(result.image, np.broadcast_to(np.float32(RADIANCE), result.image.shape))
    assert np.all(result.variance == 0)


def test_one_sided_emitter_back_is_black():
    result = render_dict(emitter_scene([0, 0, -2], [0, 0, 0]))
    np.testing.assert_array_equal(result.image, 0.0)


def test_two_sided_emitter_back_shows_its_radiance():
    result = render_dict(emitter_scene([0, 0, -2], [0, 0, 0], two_sided=True))
    np.testing.assert_array_equal(result.image, np.broadcast_to(np.float32(RADIANCE), result.image.shape))


def test_escaped_rays_see_the_constant_environment():
    result = render_dict(emitter_scene([0, 0, 2], [0, 0, 4]))  # looking away from the square
    np.testing.assert_array_equal(result.image, np.broadcast_to(np.float32(ENVIRONMENT), result.image.shape))


def test_escaped_rays_are_black_without_an_environment(analytic):
    scene = analytic_scene()
    scene["camera"]["look_at"] = {"origin": [0, 0, 2 * H], "target": [0, 0, 3 * H], "up": [0, 1, 0]}
    result = render_dict(scene, spp=2)
    np.testing.assert_array_equal(result.image, 0.0)


def test_rays_traced_counts_camera_rays_plus_one_ao_ray_per_hit():
    """A 60 degree view of the square from distance 2: the film's border misses it.
    A hit sample is exactly RADIANCE (black material), a miss exactly ENVIRONMENT, so
    each pixel's number of hits can be read off its mean."""
    spp = 4
    result = render_dict(emitter_scene([0, 0, 2], [0, 0, 0], fov=60.0), spp=spp)
    k = (result.image[..., 0] * spp - spp * ENVIRONMENT[0]) / (RADIANCE[0] - ENVIRONMENT[0])
    np.testing.assert_allclose(k, np.round(k), atol=1e-4)
    hits = int(np.round(k).sum())
    w, h = 8, 8
    assert 0 < hits < w * h * spp  # some rays miss, some hit
    assert result.spp == spp
    assert result.rays_traced == w * h * spp + hits


# --------------------------------------------------------------------------------------
# the render loop


def test_same_seed_is_bitwise_identical_and_seeds_differ(analytic):
    compiled, _ = analytic
    a = jaxrt.render(compiled, spp=2, seed=7, progress=False)
    b = jaxrt.render(compiled, spp=2, seed=7, progress=False)
    c = jaxrt.render(compiled, spp=2, seed=8, progress=False)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.second_moment, b.second_moment)
    assert a.seed == 7 and c.seed == 8
    assert not np.array_equal(a.image, c.image)


def test_render_is_the_mean_of_independent_passes(analytic):
    """The image and second moment of a 4 spp render are the mean of 4 single passes,
    each run on its own from zero accumulators (pass k depends on k and the seed only)."""
    compiled, _ = analytic
    seed, spp = 5, 4
    result = jaxrt.render(compiled, spp=spp, seed=seed, progress=False)
    assert result.spp == spp and not result.interrupted
    n = FILM * FILM
    zeros = lambda: jnp.zeros((n, 3), jnp.float32)  # noqa: E731 (donated, so fresh each time)
    key = base_key(seed)
    run, compile_seconds = progressive._compiled_pass(
        compiled.scene, compiled.spec, (key, jnp.int32(0), zeros(), zeros())
    )
    assert compile_seconds == 0.0  # the render above compiled it
    passes = [np.asarray(run(compiled.scene, key, jnp.int32(k), zeros(), zeros())[0]) for k in range(spp)]
    passes = np.stack(passes).reshape(spp, FILM, FILM, 3)
    assert not np.array_equal(passes[0], passes[1])  # passes take different samples
    np.testing.assert_allclose(result.image, passes.mean(0), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(result.second_moment, (passes**2).mean(0), rtol=1e-6, atol=1e-7)
    # A 2 spp render is the first two of those passes.
    two = jaxrt.render(compiled, spp=2, seed=seed, progress=False)
    np.testing.assert_allclose(two.image, passes[:2].mean(0), rtol=1e-6, atol=1e-7)


def test_spp_defaults_to_the_film_and_reports_what_was_taken(analytic):
    compiled, result = analytic
    assert result.spp == SPP == compiled.description.film.spp
    assert jaxrt.render(compiled, spp=3, seed=0, progress=False).spp == 3
    with pytest.raises(ValueError):
        jaxrt.render(compiled, spp=0, progress=False)


def test_interrupt_after_two_passes_returns_those_passes(analytic):
    compiled, _ = analytic
    calls = []

    def stop_after_two(done: int) -> None:
        calls.append(done)
        if done == 2:
            raise KeyboardInterrupt

    result = jaxrt.render(compiled, spp=8, seed=4, progress=False, on_pass=stop_after_two)
    assert calls == [1, 2]
    assert result.interrupted
    assert result.spp == 2
    assert np.all(np.isfinite(result.image))
    assert result.rays_traced == 2 * 2 * FILM * FILM  # every camera ray hits the floor
    full = jaxrt.render(compiled, spp=2, seed=4, progress=False)
    assert not full.interrupted
    np.testing.assert_array_equal(result.image, full.image)
    np.testing.assert_array_equal(result.second_moment, full.second_moment)


def test_rays_traced_when_every_camera_ray_hits(analytic):
    _, result = analytic
    assert result.rays_traced == 2 * FILM * FILM * SPP
    assert result.render_seconds > 0


# --------------------------------------------------------------------------------------
# cameras and the compile cache


def thinlens_scene(aperture: dict, *, radius: float = 0.01) -> dict:
    scene = analytic_scene(spp=2)
    # A film size no other test uses, so the first render must compile.
    scene["film"] = {"width": 9, "height": 7, "spp": 2}
    scene["camera"].update(
        {"type": "thinlens", "aperture_radius": radius, "focus_distance": CAMERA_Z, "aperture": aperture}
    )
    return scene


def check_thinlens_render(result: jaxrt.RenderResult) -> None:
    assert result.image.shape == (7, 9, 3)
    assert np.all(np.isfinite(result.image))
    assert np.all((result.image >= 0) & (result.image <= A))
    assert result.rays_traced == 2 * 9 * 7 * 2


def test_thinlens_disc_renders_and_compiles_once_per_structure():
    first = render_dict(thinlens_scene({"type": "disc"}), seed=0)
    check_thinlens_render(first)
    assert first.compile_seconds > 0
    again = render_dict(thinlens_scene({"type": "disc"}), seed=1)
    assert again.compile_seconds == 0.0
    # A different aperture radius is an array, not structure: still no recompile.
    wider = render_dict(thinlens_scene({"type": "disc"}, radius=0.05), seed=1)
    assert wider.compile_seconds == 0.0
    check_thinlens_render(wider)


def test_thinlens_ngon_renders():
    result = render_dict(thinlens_scene({"type": "ngon", "blades": 5, "rotation": 10}), seed=0)
    check_thinlens_render(result)
