"""What keeps XLA:CPU's fusion from costing us: reductions over a vector's components
and atan2 written out (jaxrt.vecmath), and stage results materialised (jaxrt.xla.fusion).

The helpers must compute exactly what the reductions they replace compute, and the
compiled path vertex must contain none of the library calls they exist to avoid.
"""

from __future__ import annotations

import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxrt.vecmath import acos, atan2, component_any, component_max, component_sum, dot, first_minimum, mat_vec, sincos

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _samples(shape, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=shape).astype(np.float32) * rng.choice([1e-3, 1.0, 1e3], size=shape).astype(np.float32)
    # Signed zeros, infinities and a NaN, where the reductions' semantics differ most.
    flat = x.reshape(-1)
    flat[:6] = [0.0, -0.0, np.inf, -np.inf, np.nan, 1.0]
    return jnp.asarray(x)


@pytest.mark.parametrize("shape", [(64, 3), (16, 4), (8, 3, 3), (32, 1)])
def test_component_reductions_equal_jnp_reductions(shape):
    x = _samples(shape)
    np.testing.assert_array_equal(np.asarray(component_max(x)), np.asarray(jnp.max(x, axis=-1)))
    np.testing.assert_array_equal(np.asarray(component_any(x > 0)), np.asarray(jnp.any(x > 0, axis=-1)))
    # Sums are sequential, ((x0 + x1) + x2) in float32: exactly numpy's float32 sum
    # in that order, and the reduction's value to rounding.
    ref = np.asarray(x)
    seq = ref[..., 0].copy()
    with np.errstate(invalid="ignore"):
        for i in range(1, shape[-1]):
            seq = seq + ref[..., i]
    np.testing.assert_array_equal(np.asarray(component_sum(x)), seq)
    close = np.abs(ref).max(axis=-1) < 1e30
    np.testing.assert_allclose(
        np.asarray(component_sum(x))[close], np.asarray(jnp.sum(x, axis=-1))[close], rtol=1e-5, atol=1e-3
    )


def test_dot_and_mat_vec_equal_the_products_they_replace():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 128, 3)).astype(np.float32)
    m = rng.normal(size=(3, 3)).astype(np.float32)
    np.testing.assert_allclose(np.asarray(dot(a, b)), np.sum(a.astype(np.float64) * b, axis=-1), rtol=2e-6, atol=1e-6)
    np.testing.assert_allclose(np.asarray(mat_vec(jnp.asarray(m), jnp.asarray(a))), a.astype(np.float64) @ m.T, rtol=2e-6, atol=1e-6)
    # Leading batch axes broadcast as in v @ m.T.
    v = a.reshape(8, 16, 3)
    np.testing.assert_allclose(np.asarray(mat_vec(jnp.asarray(m), jnp.asarray(v))), v @ m.T, rtol=2e-6, atol=1e-6)


def test_atan2_and_acos_equal_numpy_to_float32_rounding():
    rng = np.random.default_rng(2)
    scale = rng.choice([1e-30, 1e-3, 1.0, 1e3, 1e30], size=(2, 200_000))
    y, x = (rng.normal(size=(2, 200_000)) * scale).astype(np.float32)
    # Every quadrant's axes and diagonals, signed zeros, and one infinite input (two
    # are outside the contract).
    edges = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf], np.float32)
    ey, ex = (a.ravel() for a in np.meshgrid(edges, edges))
    one_finite = np.isfinite(ey) | np.isfinite(ex)
    ey, ex = ey[one_finite], ex[one_finite]
    y, x = np.concatenate([y, ey]), np.concatenate([x, ex])
    got = np.asarray(jax.jit(atan2)(y, x)).astype(np.float64)
    ref = np.arctan2(y.astype(np.float64), x.astype(np.float64))
    # 3e-7 rad: a couple of float32 ulps of pi (jnp.arctan2 itself is off by 2.5e-7).
    np.testing.assert_allclose(got, ref, rtol=0, atol=3e-7)
    assert np.array_equal(np.signbit(got), np.signbit(ref))
    c = np.concatenate([np.tanh(rng.normal(size=100_000) * 3), [1.0, -1.0, 0.0, -0.0, 1 - 6e-8, -1 + 6e-8]]).astype(np.float32)
    np.testing.assert_allclose(np.asarray(jax.jit(acos)(c)), np.arccos(c.astype(np.float64)), rtol=0, atol=4e-7)


def test_atan2_and_acos_gradients_match_finite_differences_and_the_derivative():
    with jax.enable_x64(True):
        g = jax.grad(lambda p: atan2(p[0], p[1]))
        for p in ([0.3, -0.7], [-2.0, 0.1], [1e-3, 5.0], [-0.4, -0.4]):
            p = jnp.asarray(p, jnp.float64)
            eps = 1e-7
            fd = [(atan2(*(p + eps * e)) - atan2(*(p - eps * e))) / (2 * eps) for e in jnp.eye(2)]
            np.testing.assert_allclose(np.asarray(g(p)), np.asarray(fd), rtol=1e-7)
        # At the origin the gradient is finite (jnp.arctan2's is NaN).
        assert np.all(np.isfinite(np.asarray(g(jnp.zeros(2)))))
        # acos: -1 / sqrt(1 - c^2) inside, finite (0) at the ends.
        ga = jax.grad(acos)
        for c in (0.3, -0.8, 0.999):
            np.testing.assert_allclose(float(ga(jnp.float64(c))), -1 / np.sqrt(1 - c * c), rtol=1e-7)
        assert np.isfinite(float(ga(jnp.float64(1.0)))) and np.isfinite(float(ga(jnp.float64(-1.0))))


def test_sincos_equals_numpy_to_float32_rounding_and_differentiates_exactly():
    rng = np.random.default_rng(4)
    # Dense over the warps' angles, wide over the contract, and every multiple of
    # pi / 4 (the reduction's quadrant boundaries) with its float32 neighbours.
    k = np.arange(-1200, 1201) * (np.pi / 4)
    edges = np.concatenate([np.nextafter(k.astype(np.float32), np.float32(-np.inf)), k.astype(np.float32),
                            np.nextafter(k.astype(np.float32), np.float32(np.inf))])
    x = np.concatenate([np.linspace(0, 2 * np.pi, 400_001), rng.uniform(-1000, 1000, 400_000), edges]).astype(np.float32)
    s, c = (np.asarray(v, np.float64) for v in jax.jit(sincos)(jnp.asarray(x)))
    np.testing.assert_allclose(s, np.sin(x.astype(np.float64)), rtol=0, atol=2.5e-7)
    np.testing.assert_allclose(c, np.cos(x.astype(np.float64)), rtol=0, atol=2.5e-7)
    # Small angles keep their relative accuracy (sin x = x; the sign of a zero is
    # not kept: sin(-0) gives +0).
    tiny = np.array([1e-30, 1e-10, -3e-6, 1e-3], np.float32)
    np.testing.assert_allclose(np.asarray(sincos(jnp.asarray(tiny))[0]), np.sin(tiny.astype(np.float64)), rtol=2e-7)
    # The derivative is cos and -sin, and float64 goes to jnp's sin and cos.
    g = jax.grad(lambda t: sincos(t)[0] + 3.0 * sincos(t)[1])
    for t in (0.3, 2.0, -5.5):
        assert float(g(jnp.float32(t))) == pytest.approx(np.cos(t) - 3.0 * np.sin(t), abs=1e-6)
    with jax.enable_x64(True):
        t = jnp.linspace(-10.0, 10.0, 101, dtype=jnp.float64)
        assert np.array_equal(np.asarray(sincos(t)[0]), np.asarray(jnp.sin(t)))


def test_first_minimum_is_argmin_with_its_ties():
    rng = np.random.default_rng(2)
    x = rng.integers(0, 4, size=(7, 256)).astype(np.float32)  # many ties
    x[:, :8] = np.inf  # all-miss columns: index 0, as argmin
    best, index = first_minimum(jnp.asarray(x))
    np.testing.assert_array_equal(np.asarray(index), np.argmin(x, axis=0))
    np.testing.assert_array_equal(np.asarray(best), np.min(x, axis=0))


def test_materialize_keeps_a_boolean_only_tree():
    """A shadow ray's answer is all booleans; the predicate is then read from a
    converted leaf, which XLA must not fold either."""
    from jaxrt.xla.fusion import materialize

    f = jax.jit(lambda x: materialize(jnp.sqrt(jnp.abs(x)) > 0.5))
    x = jnp.linspace(-1.0, 1.0, 64)
    assert " conditional(" in f.lower(x).compile().as_text()
    np.testing.assert_array_equal(np.asarray(f(x)), np.sqrt(np.abs(np.asarray(x))) > 0.5)


def _compiled_vertex(scene_file: str) -> str:
    import jaxrt
    from jaxrt.camera import primary_t_max, sample_primary_rays
    from jaxrt.integrators.path import PathState, path_vertex
    from jaxrt.integrators.path_refill import _LOCAL
    from jaxrt.sampling.rng import Streams

    cs = jaxrt.load_scene(ROOT / scene_file, width=32, height=32)
    spec = cs.spec
    pixel = jnp.arange(1024, dtype=jnp.int32)

    def vertex(scene, key):
        o, d, t_min = sample_primary_rays(scene.camera, spec.camera, spec.width, key, 0, pixel)
        state = PathState.start(o, d, t_min, pixel, 0, t_max=primary_t_max(scene.camera, d))
        return path_vertex(scene, spec, _LOCAL, Streams.of(key, spec.max_depth + 1), state)

    return jax.jit(vertex).lower(cs.scene, jax.random.key(0)).compile().as_text()


@pytest.mark.parametrize("scene_file", ["scenes/mitsuba/cornell-box.xml", "scenes/mitsuba/mis-plates.xml"])
def test_compiled_path_vertex_has_no_library_reductions_and_keeps_its_barriers(scene_file):
    """jaxlib 0.10's XLA:CPU turns each reduction into a YNNPACK library call that
    splits the elementwise kernels around it (30 % of a Cornell vertex); the path
    vertex has none left.  Without those splits XLA copies long producers into
    every consumer, so the stage hand-offs (ray queries, interaction, light sample,
    BSDF results) must reach the compiled program as conditionals: a mis-plates
    vertex without them took 2.4x the time."""
    hlo = _compiled_vertex(scene_file)
    assert "__ynn_fusion" not in hlo
    # Nor libm's scalar sine and cosine (jaxrt.vecmath.sincos replaces them).
    assert " sine(" not in hlo and " cosine(" not in hlo
    # Before the hand-offs were materialised these vertices compiled to 8 and 9
    # conditionals (random draws, the triangle list's ray setup); now 21 and 28.
    assert hlo.count(" conditional(") >= 16
