"""The splatting film (``film.filter_method: splat``, Mitsuba 3's estimator): it
converges to the same filtered image as filter importance sampling, with the
per-pixel variance the filter's effective sample count predicts, and its
delta-method variance estimate matches the variance across seeds."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.errors import SceneError
from jaxrt.film.filters import gaussian_filter, gaussian_filter_cdf
from jaxrt.progressive import render_image
from jaxrt.sampling.rng import base_key
from jaxrt.scene import load_description


def _film(width, height, method, stddev):
    return {"width": width, "height": height, "filter": "gaussian", "filter_stddev": stddev, "filter_method": method}


def _half_plane(method: str, stddev: float = 1.0):
    # The emitter covers camera x < 0, i.e. film x > 8 (camera +x is image left).
    return {
        "camera": {"fov": 60, "look_at": {"origin": [0, 0, 0], "target": [0, 0, 1], "up": [0, 1, 0]}},
        "film": _film(16, 2, method, stddev),
        "integrator": {"type": "path", "max_depth": 1},
        "shapes": [
            {
                "type": "rectangle",
                "material": {"type": "diffuse", "reflectance": 0.5},
                "emitter": {"type": "area", "radiance": 1.0, "two_sided": True},
                "transform": [{"scale": [10, 10, 1]}, {"translate": [-10, 0, 1]}],
            }
        ],
    }


@pytest.mark.parametrize("method", ["importance", "splat"])
def test_both_methods_blur_a_sharp_edge_by_the_filter_profile(method):
    """Pixel centre c of a half-plane edge at film x = 8 converges to CDF(c - 8)
    either way; the splatted pixels lie within their own delta-method error bars.
    (The image's first and last 4 columns are flat, so the border's renormalised
    footprint does not change them.)"""
    stddev, spp = 1.0, 1024
    cs = jaxrt.load_scene(_half_plane(method, stddev))
    assert cs.spec.camera.filter_method == method
    r = jaxrt.render(cs, spp=spp, seed=3, progress=False)
    value = r.image[..., 0].mean(axis=0)
    expected = gaussian_filter_cdf(np.arange(16) + 0.5 - 8, stddev)
    se = np.sqrt(r.variance[..., 0].mean(axis=0) / 2)  # two rows
    if method == "importance":
        se = np.sqrt(np.maximum(expected * (1 - expected), 1e-12) / (2 * spp))
    assert np.all(np.abs(value - expected) <= 4.5 * se + 2e-6), np.stack([value, expected, se])


def _flat(method: str, size: int, integrator: dict | None = None):
    """A diffuse plane filling the view under a constant sky: every pixel has the same
    mean and per-sample variance (NEE of the uniformly sampled sky is noisy)."""
    return {
        "camera": {"fov": 40, "look_at": {"origin": [0, 0, 1], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": _film(size, size, method, 0.5),
        "integrator": integrator or {"type": "path", "max_depth": 2},
        "shapes": [{"type": "rectangle", "material": {"type": "diffuse", "reflectance": 0.8}, "transform": [{"scale": 50}]}],
        "emitters": [{"type": "constant", "radiance": 1.0}],
    }


def _splat_gain(stddev: float) -> float:
    """Variance of one sample per pixel over that of the splatted pixel at equal spp:
    with per-sample variance s2 the ratio's is s2 sum w^2 / (sum w)^2, and spp
    uniform samples per unit of film area make that s2 int f^2 / (spp (int f)^2);
    the filter is separable, so the gain is ((int f1)^2 / int f1^2)^2 (pi for
    stddev 0.5, truncation aside)."""
    x = np.linspace(-4 * stddev, 4 * stddev, 200001)
    f = gaussian_filter(x, stddev)
    return (np.trapezoid(f, x) ** 2 / np.trapezoid(f * f, x)) ** 2


def test_splat_variance_is_lower_by_the_filters_gain_and_its_estimate_matches_across_seeds():
    size, spp, seeds = 20, 4, 24
    renders = {}
    for method in ("importance", "splat"):
        cs = jaxrt.load_scene(_flat(method, size))
        renders[method] = [jaxrt.render(cs, spp=spp, seed=s, progress=False) for s in range(seeds)]
    inner = (slice(2, -2), slice(2, -2))  # away from the border's thinner footprint
    imp = renders["importance"]
    images = np.stack([r.image for r in renders["splat"]])
    assert abs(images[:, 2:-2, 2:-2].mean() / np.stack([r.image for r in imp]).mean() - 1) < 0.01
    across = images.var(axis=0, ddof=1)[inner].mean()
    var_importance = np.mean([r.variance[inner].mean() for r in imp])
    gain = _splat_gain(0.5)
    assert gain == pytest.approx(np.pi, rel=0.01)
    assert var_importance / across == pytest.approx(gain, rel=0.2), (var_importance, across)
    # (c) The delta-method estimate agrees with the variance across seeds.
    delta = np.mean([r.variance[inner].mean() for r in renders["splat"]])
    assert delta / across == pytest.approx(1.0, rel=0.15), (delta, across)
    # second_moment is the equivalent per-sample moment of that variance.
    r = renders["splat"][0]
    np.testing.assert_allclose((r.second_moment - r.image**2) / (spp - 1), r.variance, rtol=1e-3, atol=1e-9)


# The path case is the splatting scene of the variance test above (20 x 20, depth 2),
# whose compiled program it reuses: the plane never sees itself, so a third segment
# would only have escaped into the sky, and every border and corner pixel with its
# clipped footprint is still there at spp 1.
@pytest.mark.parametrize(
    "integrator", [{"type": "path", "max_depth": 2}, {"type": "ao"}, {"type": "normals"}], ids=lambda i: i["type"]
)
def test_splat_renders_are_finite_at_low_spp(integrator):
    cs = jaxrt.load_scene(_flat("splat", 20, integrator))
    for spp in (1, 4):
        r = jaxrt.render(cs, spp=spp, seed=1, progress=False)
        assert np.all(np.isfinite(r.image)) and np.all(np.isfinite(r.variance)) and r.image.max() > 0, spp
    # The differentiable full-batch schedule computes the slot-refill render's
    # estimate, and its derivative: the image is linear in the sky's radiance, so
    # d image / d scale at scale 1 is the image.
    if integrator["type"] == "path":
        sky = cs.scene.emitters.constant_radiance

        def image(scale):
            emitters = dataclasses.replace(cs.scene.emitters, constant_radiance=sky * scale)
            return render_image(dataclasses.replace(cs.scene, emitters=emitters), cs.spec, base_key(1), 4)

        value, slope = jax.jvp(image, (jnp.float32(1.0),), (jnp.float32(1.0),))
        np.testing.assert_allclose(np.asarray(value), r.image, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(np.asarray(slope), r.image, rtol=1e-4, atol=1e-6)


def test_loader_checks_filter_method():
    shapes = [{"type": "rectangle", "material": {"type": "diffuse", "reflectance": 0.5}}]
    assert load_description({"camera": {}, "shapes": shapes}).film.filter_method == "importance"
    for bad in ("splatting", 1, None):
        with pytest.raises(SceneError, match="film.filter_method"):
            load_description({"camera": {}, "film": {"filter": "gaussian", "filter_method": bad}, "shapes": shapes})
    # With the box filter both methods are one estimator: accepted, and one program.
    box = jaxrt.load_scene({"camera": {}, "film": {"width": 4, "height": 4, "filter_method": "splat"}, "shapes": shapes})
    assert box.spec.camera.filter_method == "importance"


def test_slot_refill_splats_what_the_full_batch_schedule_splats(monkeypatch):
    """The slot-refill schedule splats its ended paths after the loop, from a buffer
    of estimates by work item, with shifted slices instead of a scatter per path
    (jaxrt/integrators/path_refill.py, _splat_items).  Both films, first and second
    order, equal the per-sample scatter of the full-batch schedule (film_splat
    .accumulate) up to float32 summation order, at the image border too (a 10 x 8
    film with a 5 x 5 footprint), with tiny slot counts and an spp that needs
    several blocks, the last one partial.  The second slot count also splats its
    buffer in chunks of 48 items (path_refill.SPLAT_CHUNK), which cut samples'
    footprints across chunks (80 pixels a sample) and leave the last block's
    last chunk part-filled."""
    from jaxrt.integrators import path_refill
    from jaxrt.integrators.path_refill import path_film, samples_per_call
    from jaxrt.progressive import _sample_pass

    scene = {
        "camera": {"fov": 50, "look_at": {"origin": [0, 1.0, 4], "target": [0, 0.3, 0], "up": [0, 1, 0]}},
        "film": {"width": 10, "height": 8, "filter": "gaussian", "filter_stddev": 0.5, "filter_method": "splat"},
        "integrator": {"type": "path", "max_depth": 5, "rr": "mitsuba", "rr_depth": 2},
        "shapes": [
            {"type": "rectangle", "material": {"type": "diffuse", "reflectance": 0.6},
             "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 4}]},
            {"type": "sphere", "radius": 0.5, "center": [0.3, 0.5, 0], "material": {"type": "dielectric", "int_ior": 1.5}},
            {"type": "rectangle", "material": {"type": "diffuse", "reflectance": 0.8}, "emitter": {"type": "area", "radiance": 4},
             "transform": [{"scale": 0.5}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0, 2.5, 0]}]},
        ],
        "emitters": [{"type": "constant", "radiance": 0.3}],
    }
    cs = jaxrt.load_scene(scene)
    assert cs.spec.camera.splat_reach == 2
    spp, key = 5, base_key(3)
    n = cs.spec.width * cs.spec.height
    first = jnp.zeros((n, 4), jnp.float32)
    second = jnp.zeros((n, 7), jnp.float32)
    passes = jax.jit(_sample_pass, static_argnums=1)
    for sample in range(spp):
        first, second, _ = passes(cs.scene, cs.spec, key, jnp.int32(sample), first, second)
    assert float(first[:, 3].min()) > 0  # every pixel, corners included, got weight
    for slots, chunk in ((1, None), (2, 48)):
        block = samples_per_call(cs.spec, jax.local_device_count(), slots)
        assert block < spp  # several blocks
        if chunk is not None:
            monkeypatch.setattr(path_refill, "SPLAT_CHUNK", chunk)
            # several chunks a block, and the last block's last chunk part-filled
            assert block * n > chunk and (spp % block) * n % chunk != 0
        f1, f2, _ = jax.jit(path_film, static_argnums=(1, 5))(cs.scene, cs.spec, key, 0, spp, slots)
        np.testing.assert_allclose(np.asarray(f1), np.asarray(first), rtol=2e-5, atol=1e-6)
        np.testing.assert_allclose(np.asarray(f2), np.asarray(second), rtol=2e-5, atol=1e-6)


def _wide_splat_scene(stddev):
    return jaxrt.load_scene({
        "camera": {"fov": 50},
        "film": {"width": 12, "height": 9, "filter": "gaussian", "filter_stddev": stddev, "filter_method": "splat"},
        "integrator": {"type": "path", "max_depth": 2},
        "shapes": [{"type": "rectangle", "material": {"type": "diffuse", "reflectance": 0.5}}],
    })  # fmt: skip


def test_a_wide_footprint_is_a_loop_that_splats_what_the_unrolled_one_does(monkeypatch):
    """Footprints wider than UNROLLED_SPLAT_REACH are a loop (a 7 x 7 one here, on a
    12 x 9 film, so most samples' footprints cross the border): the slot-refill
    schedule's shifted sums and the full-batch schedule's scatter give what the
    unrolled forms give, up to float32 summation order."""
    from jaxrt.film import splat
    from jaxrt.integrators import path_refill

    cs = _wide_splat_scene(0.8)
    reach = cs.spec.camera.splat_reach
    assert reach == 3 > splat.UNROLLED_SPLAT_REACH
    n_pix = cs.spec.width * cs.spec.height
    rng = np.random.default_rng(5)
    size = 3 * n_pix
    estimates = jnp.asarray(rng.exponential(size=(size, 3)), jnp.float32)
    film_xy = jnp.asarray(rng.uniform([0, 0], [cs.spec.width, cs.spec.height], size=(size, 2)), jnp.float32)
    pixels = jnp.floor(film_xy[:, 1]).astype(jnp.int32) * cs.spec.width + jnp.floor(film_xy[:, 0]).astype(jnp.int32)
    active = jnp.asarray(rng.uniform(size=size) < 0.9)
    empty = (jnp.zeros((n_pix, 4), jnp.float32), jnp.zeros((n_pix, 7), jnp.float32))

    def both():
        items = jax.jit(path_refill._splat_items, static_argnums=1)(
            cs.scene, cs.spec, base_key(2), jnp.int32(1), jnp.int32(5), jnp.int32(size - 9), estimates
        )
        scatter = jax.jit(splat.accumulate, static_argnums=1)(
            cs.scene.camera, cs.spec.camera, *empty, pixels, film_xy, estimates, active
        )
        return items + scatter

    looped = both()
    monkeypatch.setattr(splat, "UNROLLED_SPLAT_REACH", reach)
    monkeypatch.setattr(path_refill, "UNROLLED_SPLAT_REACH", reach)
    unrolled = both()
    assert float(looped[2][:, 3].min()) > 0  # the scatter reached every pixel
    for a, b in zip(looped, unrolled):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-5, atol=1e-6)


def test_the_splatting_programs_size_does_not_grow_with_the_filters_radius():
    """Issue 28 (item 2): stddev 2 once compiled for 19 s against 10 s at 1, and 4 ran
    out of memory; the loop's program is the same size at every wide radius."""
    from jaxrt.progressive import lower_pass

    sizes = [len(lower_pass(_wide_splat_scene(s)).as_text()) for s in (0.8, 4.0)]
    assert abs(sizes[1] - sizes[0]) < 0.01 * sizes[0], sizes


def test_the_loader_bounds_a_splatting_filters_radius():
    shapes = [{"type": "rectangle", "material": {"type": "diffuse", "reflectance": 0.5}}]
    film = {"filter": "gaussian", "filter_method": "splat", "filter_stddev": 4.0}
    assert load_description({"camera": {}, "film": film, "shapes": shapes}).film.filter_stddev == 4.0
    for bad in (4.01, 1000.0):
        with pytest.raises(SceneError, match=r"film.filter_stddev.*at most 4 pixels.*filter_method: importance"):
            load_description({"camera": {}, "film": {**film, "filter_stddev": bad}, "shapes": shapes})
    # Filter importance sampling costs the same at any radius: no bound there.
    wide = {**film, "filter_method": "importance", "filter_stddev": 1000.0}
    assert load_description({"camera": {}, "film": wide, "shapes": shapes}).film.filter_stddev == 1000.0
