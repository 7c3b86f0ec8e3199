"""The renderer's random streams: the unrolled Threefry equals JAX's primitive bit for
bit, per-lane streams equal the scalar ones, and draws are uniform and independent
across purposes, bounces, samples and pixels."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import scipy.stats
from jax.extend.random import threefry2x32_p

from jaxrt.sampling.rng import Purpose, Streams, base_key, threefry2x32, uniforms


def test_threefry_matches_jax_primitive_bit_for_bit():
    rng = np.random.default_rng(0)
    words = [jnp.asarray(rng.integers(0, 2**32, 50_000, dtype=np.uint64).astype(np.uint32)) for _ in range(4)]
    words[0] = words[0].at[:3].set(jnp.asarray([0, 0xFFFFFFFF, 0x1BD11BDA], jnp.uint32))
    expected = threefry2x32_p.bind(*words)
    got = jax.jit(threefry2x32)(*words)
    for e, g in zip(expected, got):
        np.testing.assert_array_equal(np.asarray(g), np.asarray(e))


def test_per_lane_streams_equal_the_scalar_draws():
    key = base_key(11)
    streams = Streams.of(key, 6)
    pixels = jnp.arange(257, dtype=jnp.int32) * 13
    # Jitted (integer hashing: the same bits in any program); op by op, each
    # combination compiled its own small programs.
    scalar = jax.jit(uniforms, static_argnums=(3, 5))
    per_lane = jax.jit(Streams.uniforms, static_argnums=(3, 5))
    for bounce in (0, 3, 5):
        for purpose in (Purpose.BSDF, Purpose.ROULETTE):
            for dim in (1, 2):
                a = scalar(key, 7, bounce, purpose, pixels, dim)
                b = per_lane(streams, jnp.full(257, 7), jnp.full(257, bounce), purpose, pixels, dim)
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_draws_are_uniform_and_independent_across_streams():
    key = base_key(3)
    n = 200_000
    pixels = jnp.arange(n, dtype=jnp.int32)
    draws = {
        "a": uniforms(key, 0, 1, Purpose.BSDF, pixels, 3),
        "other purpose": uniforms(key, 0, 1, Purpose.LIGHT_POINT, pixels, 2),
        "other bounce": uniforms(key, 0, 2, Purpose.BSDF, pixels, 2),
        "other sample": uniforms(key, 1, 1, Purpose.BSDF, pixels, 2),
        "other seed": uniforms(base_key(4), 0, 1, Purpose.BSDF, pixels, 2),
    }
    for name, u in draws.items():
        u = np.asarray(u)
        assert u.min() >= 0 and u.max() < 1, name
        for column in u.T:
            hist = np.histogram(column, bins=64, range=(0, 1))[0]
            assert scipy.stats.chisquare(hist).pvalue > 1e-4, name
    base = np.asarray(draws["a"])
    for name, u in draws.items():
        if name != "a":
            r = np.corrcoef(base[:, 0], np.asarray(u)[:, 0])[0, 1]
            assert abs(r) < 5 / np.sqrt(n), name  # independent: |r| ~ 1/sqrt(n)
    # Neighbouring pixels and the dimensions of one draw are uncorrelated too.
    assert abs(np.corrcoef(base[:-1, 0], base[1:, 0])[0, 1]) < 5 / np.sqrt(n)
    assert abs(np.corrcoef(base[:, 0], base[:, 2])[0, 1]) < 5 / np.sqrt(n)
