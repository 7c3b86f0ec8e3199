"""Ray origins are moved off surfaces by per-hit float32 error bounds, so a scene far
from the world origin renders like the same scene at the origin.

The scene: a floor, a thin slab whose underside is 3 cm above it (5 mm thick) and a
small area light to the side, so the slab casts a shadow the camera sees.  Rendered
at the origin and again rotated and translated by (1e4, 1e4, 1e4) (camera too), the
two images must agree within noise: per-region means in units of their standard
error, and the pixels' squared differences against their variances.  The same test
fails for jaxrt's old heuristic offset (4 cm at 1e4: floor points in the shadow
start above the slab and see the light) and for a fixed 1e-4 offset (below the
float32 spacing at 1e4: the floor shadows itself).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
import jaxrt.integrators.path as path_module
from jaxrt import progressive
from jaxrt import transform as tf
from jaxrt.float_error import offset_ray_origin, point_error

SIZE = 24
SPP = 192
FAR = np.array([1e4, 1e4, 1e4])
AXIS, ANGLE = [1.0, 2.0, 3.0], 37.0


def _place(point, far: bool):
    if not far:
        return list(map(float, point))
    m = tf.translate(FAR) @ tf.rotate(AXIS, ANGLE)
    return list(map(float, tf.transform_points(m, np.asarray([point], np.float64))[0]))


def _scene(far: bool) -> dict:
    where = [{"rotate": {"axis": AXIS, "angle": ANGLE}}, {"translate": FAR.tolist()}] if far else []
    up = np.asarray(_place([0, 0, 1], far)) - np.asarray(_place([0, 0, 0], far))
    return {
        "camera": {
            "fov": 16,
            "look_at": {"origin": _place([0.0, -0.55, 0.55], far), "target": _place([0.04, 0.0, 0.0], far), "up": up.tolist()},
        },
        "film": {"width": SIZE, "height": SIZE},
        "integrator": {"type": "path", "max_depth": 3, "rr": "off"},
        "materials": {"grey": {"type": "diffuse", "reflectance": 0.5}},
        "shapes": [
            {"type": "rectangle", "material": "grey", "transform": [{"scale": 0.5}] + where},
            {
                "type": "cube",
                "material": "grey",
                "transform": [{"scale": [0.06, 0.06, 0.0025]}, {"translate": [0.0, 0.0, 0.0325]}] + where,
            },
            {
                "type": "rectangle",
                "material": "grey",
                "emitter": {"type": "area", "radiance": 40},
                # Facing the slab from 65 degrees off the vertical, so its umbra falls
                # about 6 cm beside it.
                "transform": [
                    {"scale": 0.08},
                    {"rotate": {"axis": [0, 1, 0], "angle": 115}},
                    {"translate": [-0.453, 0.0, 0.24]},
                ]
                + where,
            },
        ],
    }


def _render(far: bool, seed: int):
    r = jaxrt.render(jaxrt.load_scene(_scene(far)), spp=SPP, seed=seed, progress=False)
    return r.image.mean(axis=-1), r.variance.mean(axis=-1)


def _smooth_pixels(image, contrast=0.25, reach=2):
    """Pixels whose neighbourhood (`reach` pixels each way) varies by less than
    `contrast` of its largest value.  Edges are left out of the comparison: at 1e4
    every float32 coordinate is rounded to about a millimetre and ray origins rise
    about 4 mm off the surface, which moves a grazing shadow's edge by h tan(theta),
    a visible share of a 0.9 cm pixel."""
    padded = np.pad(image, reach, mode="edge")
    h, w = image.shape
    k = 2 * reach + 1
    windows = np.stack([padded[i : i + h, j : j + w] for i in range(k) for j in range(k)])
    return windows.max(axis=0) - windows.min(axis=0) <= contrast * windows.max(axis=0)


# The far scene is not exactly the same scene: its float32 vertices are rounded to
# about a millimetre, which changes the 16 cm light's area (and so every lit pixel)
# by a few tenths of a percent.  Differences up to this share of the value count as
# agreement; the failures this test exists for are tens of percent.
QUANTIZATION = 0.006


def _compare(a, var_a, b, var_b, mask, block=6):
    """Over the `mask`ed pixels: (largest |z| of the block means, sum (a - b)^2 /
    sum (var_a + var_b), relMSE), with differences below QUANTIZATION of the value
    not counted."""
    h, w = a.shape
    m = mask.astype(np.float64)
    blocks = lambda x: (x * m).reshape(h // block, block, w // block, block).sum(axis=(1, 3))  # noqa: E731
    n = np.maximum(blocks(np.ones_like(a)), 1.0)
    diff, var = (blocks(a) - blocks(b)) / n, (blocks(var_a) + blocks(var_b)) / n**2
    diff = np.sign(diff) * np.maximum(np.abs(diff) - QUANTIZATION * blocks(b) / n, 0.0)
    # Blocks that see only the black background (or no masked pixel) are zero in both.
    z = np.where(var > 0, diff / np.sqrt(np.where(var > 0, var, 1.0)), np.where(diff == 0, 0.0, np.inf))
    excess = np.maximum(np.abs(a - b) - QUANTIZATION * b, 0.0)
    ratio = np.sum(m * excess**2) / np.sum(m * (var_a + var_b))
    rel_mse = np.sum(m * (a - b) ** 2 / (b**2 + 1e-2)) / np.sum(m)
    return float(np.max(np.abs(z))), float(ratio), float(rel_mse)


def _legacy(p, p_error, ng, w):
    """jaxrt's offset before error bounds: 2^-18 of the largest coordinate."""
    side = jnp.where(jnp.sum(w * ng, axis=-1, keepdims=True) >= 0, 1.0, -1.0)
    return p + side * ng * (2.0**-18 * jnp.max(jnp.abs(p), axis=-1, keepdims=True) + 1e-30)


def _fixed(p, p_error, ng, w):
    """Mitsuba-style fixed offset of 1e-4 along the normal."""
    side = jnp.where(jnp.sum(w * ng, axis=-1, keepdims=True) >= 0, 1.0, -1.0)
    return p + side * ng * 1e-4


@pytest.fixture(scope="module")
def at_origin():
    return _render(far=False, seed=1)


def test_scene_far_from_the_origin_renders_like_at_the_origin(at_origin):
    a, var_a = at_origin
    assert a.max() > 0.05 and np.all(np.isfinite(a))
    b, var_b = _render(far=True, seed=2)
    mask = _smooth_pixels(a)
    assert mask.mean() > 0.4 and np.sum(mask & (a < 0.2 * a.max())) >= 4  # some umbra is compared
    z, ratio, rel_mse = _compare(b, var_b, a, var_a, mask)
    # 16 blocks: |z| < 4.5 has a false-alarm rate below 1e-4.
    assert z < 4.5, (z, ratio, rel_mse)
    assert ratio < 1.3, (z, ratio, rel_mse)  # ~1 when the images differ by noise only


@pytest.mark.parametrize("offset", [_legacy, _fixed], ids=["legacy-2^-18", "fixed-1e-4"])
def test_old_offsets_fail_far_from_the_origin(at_origin, offset, monkeypatch):
    a, var_a = at_origin
    # A changed offset function must be traced afresh: its program goes into a cache
    # of its own (the others' programs stay for later tests), and JAX's traces are
    # dropped before and after, so the patched offset takes effect here only.
    monkeypatch.setattr(path_module, "offset_ray_origin", offset)
    monkeypatch.setattr(progressive, "_compiled", {})
    jax.clear_caches()
    try:
        b, var_b = _render(far=True, seed=2)
    finally:
        monkeypatch.undo()
        jax.clear_caches()
    z, ratio, rel_mse = _compare(b, var_b, a, var_a, _smooth_pixels(a))
    assert z > 10 and ratio > 3, (z, ratio, rel_mse)


def test_offset_origin_lies_past_the_error_box_on_the_chosen_side():
    """Points on random triangles far from the origin: the offset origin's signed
    distance to the triangle's plane (in float64) is positive on the side `w`
    points to, and it is no more than a few error bounds away."""
    rng = np.random.default_rng(0)
    n = 4096
    centre = rng.uniform(-2e4, 2e4, (n, 1, 3))
    v = centre + rng.normal(size=(n, 3, 3))
    b = rng.dirichlet([1, 1, 1], n).astype(np.float32)
    # As the interaction computes them: b0 = 1 - b1 - b2 in float32, so the weights
    # sum to 1 only within rounding (which the bound must cover, at 2e4 a millimetre).
    b[:, 0] = np.float32(1) - b[:, 1] - b[:, 2]
    v32 = jnp.asarray(v, jnp.float32)
    bv = [jnp.asarray(b[:, i : i + 1]) * v32[:, i] for i in range(3)]
    p = bv[0] + bv[1] + bv[2]
    err = point_error(v32, *bv, p)
    v64 = np.asarray(v32, np.float64)
    ng = np.cross(v64[:, 1] - v64[:, 0], v64[:, 2] - v64[:, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    w = rng.normal(size=(n, 3))
    origin = np.asarray(offset_ray_origin(p, err, jnp.asarray(ng, jnp.float32), jnp.asarray(w, jnp.float32)), np.float64)
    side = np.sign(np.sum(w * ng, axis=1))
    distance = side * np.sum((origin - v64[:, 0]) * ng, axis=1)
    assert np.all(distance > 0)
    # The bound itself holds: the float32 point is within err of the true point.
    true_p = np.einsum("ni,nij->nj", b.astype(np.float64), v64)
    assert np.all(np.abs(np.asarray(p, np.float64) - true_p) <= np.asarray(err, np.float64))
    assert np.median(distance) < 0.05  # millimetres to centimetres at 2e4, not metres
