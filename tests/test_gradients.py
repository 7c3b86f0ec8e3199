"""Derivatives of rendered images with respect to emitter and material parameters,
against central finite differences.

The render is a deterministic function of the parameters once the seed is fixed
(every random number is derived from it), so finite differences of two renders
measure the derivative of the same estimator.  The scene has no visibility boundary
that the perturbed light could move across (the derivative holds visibility fixed).
Differences are taken in float64 from float32 renders (their image means in float64):
with steps of 1e-2 the rounding of float32 pixels (~1e-7 relative) contributes at
most ~1e-5 relative error, and the truncation error of a central difference of a
smooth function is O(h^2).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.progressive import render_image
from jaxrt.sampling.rng import base_key

SCENE = {
    "camera": {"fov": 40, "look_at": {"origin": [0, 1, 3], "target": [0, 0, 0], "up": [0, 1, 0]}},
    "film": {"width": 8, "height": 8, "spp": 1},
    "integrator": {"type": "path", "max_depth": 3, "rr": "off", "mis": "power"},
    "materials": {"m": {"type": "diffuse", "reflectance": [0.5, 0.4, 0.3]}},
    "shapes": [
        {"type": "rectangle", "material": "m", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 2}]},
        # An area light facing down from above the point light: it casts no shadow
        # the point light could move across.
        {"type": "rectangle", "material": "m", "emitter": {"type": "area", "radiance": 2},
         "transform": [{"scale": 0.4}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0, 2.0, 0]}]},
    ],
    "emitters": [{"type": "point", "position": [0.2, 1.0, 0.3], "intensity": 3}],
}
SPP = 4


@pytest.fixture(scope="module")
def setup():
    cs = jaxrt.load_scene(SCENE)
    key = base_key(7)

    def image(point_pos, area_scale, point_scale, reflectance):
        em = cs.scene.emitters
        em = dataclasses.replace(
            em,
            point_position=point_pos,
            area_radiance=em.area_radiance * area_scale,
            point_intensity=em.point_intensity * point_scale,
        )
        mats = cs.scene.materials
        params = dict(mats.params)
        params["diffuse"] = dict(params["diffuse"], reflectance=reflectance)
        scene = dataclasses.replace(cs.scene, emitters=em, materials=dataclasses.replace(mats, params=params))
        return render_image(scene, cs.spec, key, SPP)

    def image_mean(*args):
        return jnp.mean(image(*args))

    args = (
        cs.scene.emitters.point_position,
        jnp.float32(1.0),
        jnp.float32(1.0),
        cs.scene.materials.params["diffuse"]["reflectance"],
    )
    # The image itself, not its mean, is compiled: the finite differences take the
    # mean in float64, and the last test compares that image (at the unperturbed
    # arguments, which leave every scene value as it was) with jaxrt.render, so
    # render_image compiles once for both.
    f = jax.jit(image)
    grads = jax.jit(jax.grad(image_mean, argnums=(0, 1, 2, 3)))(*args)
    return f, args, grads


def _central(f, args, index, delta):
    plus = list(args)
    minus = list(args)
    plus[index] = args[index] + delta
    minus[index] = args[index] - delta
    h = float(np.max(np.abs(np.asarray(delta))))
    mean = lambda a: np.mean(np.asarray(f(*a), np.float64))  # noqa: E731
    return (mean(plus) - mean(minus)) / (2 * h)


def test_gradient_wrt_emission_scales_matches_finite_differences(setup):
    f, args, grads = setup
    for index in (1, 2):
        fd = _central(f, args, index, jnp.float32(1e-2))
        assert float(grads[index]) == pytest.approx(fd, rel=1e-3), index
        assert abs(fd) > 1e-3  # the light does contribute


def test_gradient_wrt_point_light_position_matches_finite_differences(setup):
    f, args, grads = setup
    for axis in range(3):
        delta = jnp.zeros((1, 3), jnp.float32).at[0, axis].set(1e-2)
        fd = _central(f, args, 0, delta)
        assert float(grads[0][0, axis]) == pytest.approx(fd, rel=2e-3, abs=2e-5), axis


def test_gradient_wrt_reflectance_matches_finite_differences(setup):
    f, args, grads = setup
    for channel in range(3):
        delta = jnp.zeros((1, 3), jnp.float32).at[0, channel].set(1e-2)
        fd = _central(f, args, 3, delta)
        assert float(grads[3][0, channel]) == pytest.approx(fd, rel=2e-3, abs=2e-5), channel


def test_render_image_equals_the_progressive_render(setup):
    """The differentiable entry point computes the same estimator as jaxrt.render."""
    f, args, _ = setup
    cs = jaxrt.load_scene(SCENE)
    r = jaxrt.render(cs, spp=SPP, seed=7, progress=False)
    img = np.asarray(f(*args))  # render_image of this scene, key base_key(7), SPP passes
    assert img.shape == r.image.shape and img.max() > 0
    np.testing.assert_allclose(img, r.image, rtol=1e-5, atol=1e-6)
