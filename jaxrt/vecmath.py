"""Small vector helpers shared by sampling, lights, BSDFs and integrators, every one
safe to differentiate.

Each guard uses the double-``where`` pattern: the unsafe operand is replaced before
the operation, so the discarded branch never produces a NaN that would poison the
gradient (``0 * nan = nan`` in the backward pass).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float


def as_float(x: ArrayLike) -> Array:
    x = jnp.asarray(x)
    return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(jnp.float32)


def safe_sqrt(x: Array) -> Array:
    """sqrt(max(x, 0)) with a finite (zero) gradient at and below zero."""
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1)), 0)


def safe_div(a: Array, b: Array) -> Array:
    """a / b where b != 0, else 0, with finite gradients everywhere."""
    nonzero = b != 0
    return jnp.where(nonzero, a / jnp.where(nonzero, b, 1), 0)


# Sums, maxima and minima over a short last axis (a vector's 3 components) are
# written out as elementwise operations rather than reductions: XLA:CPU (jaxlib
# 0.10) hands every reduction to a YNNPACK library call, which cuts the elementwise
# chain around it into separate kernels with their intermediates in memory.  In a
# Cornell-box path vertex those calls took 30 % of the time.  The order is the
# sequential one, ((x0 + x1) + x2).


def _fold(op, x: Array) -> Array:
    out = x[..., 0]
    for i in range(1, x.shape[-1]):
        out = op(out, x[..., i])
    return out


def component_sum(x: Float[Array, "... k"]) -> Float[Array, "..."]:
    """Sum over the (short, static) last axis, without a reduction."""
    return _fold(jnp.add, x)


def component_max(x: Float[Array, "... k"]) -> Float[Array, "..."]:
    """Maximum over the (short, static) last axis, without a reduction (NaN
    propagates, as in ``jnp.max``)."""
    return _fold(jnp.maximum, x)


def component_min(x: Float[Array, "... k"]) -> Float[Array, "..."]:
    """Minimum over the (short, static) last axis, without a reduction (NaN
    propagates, as in ``jnp.min``)."""
    return _fold(jnp.minimum, x)


def component_any(x: Array) -> Array:
    """``jnp.any(x, axis=-1)`` over a short last axis, without a reduction."""
    return _fold(jnp.logical_or, x)


def first_minimum(x: Float[Array, "k n"]) -> tuple[Float[Array, " n"], Array]:
    """``(min, argmin)`` over the (short, static) leading axis, by an ordered pass
    instead of XLA's variadic reduce (15 % of a Cornell-box render): the first of
    equal minima wins, as in ``jnp.argmin``.  `x` must hold no NaN."""
    best, index = x[0], jnp.zeros(x.shape[1:], jnp.int32)
    for k in range(1, x.shape[0]):
        closer = x[k] < best
        best, index = jnp.where(closer, x[k], best), jnp.where(closer, k, index)
    return best, index


# XLA:CPU (jaxlib 0.10) evaluates atan2 (and acos, which JAX lowers through atan2)
# one element at a time, while its atan is a vectorised polynomial: for 8192 lanes
# jnp.arctan2 took 0.21 ms and the form below 0.07 ms.  Spherical coordinates of
# environment-map lookups, disk hits, spot falloffs and IES profiles go through them.


def atan2(y: Array, x: Array) -> Array:
    """``jnp.arctan2(y, x)`` from the octant's ``arctan(small / big)``: the same value to
    within 3e-7 rad for normal float32 inputs, the same signed zeros and quadrant
    limits (``atan2(+-0, -0) = +-pi``), and 0 at the origin with a finite gradient
    (where ``jnp.arctan2``'s is NaN).  Subnormal inputs are flushed to zero, and two
    infinite inputs give NaN (``jnp.arctan2`` gives a multiple of pi / 4)."""
    ax, ay = jnp.abs(x), jnp.abs(y)
    # Selects, not minimum / maximum: their gradients split at ties (the diagonal).
    steep = ay > ax
    big, small = jnp.where(steep, ay, ax), jnp.where(steep, ax, ay)
    a = jnp.arctan(small / jnp.where(big > 0, big, 1))
    a = jnp.where(steep, math.pi / 2 - a, a)
    a = jnp.where(jnp.signbit(x), math.pi - a, a)
    return jnp.copysign(a, y)


# XLA:CPU (jaxlib 0.10) calls libm's scalar sinf, cosf and sincosf for jnp.sin and
# jnp.cos: 7 % of a glass-caustic render went to them (perf, 2026-12-21).  Below, the
# same in float32 as elementwise operations, which XLA vectorises.
_PIO2 = (1.5703125, 4.837512969970703125e-4, 7.54978995489188216e-8)  # pi / 2 in three parts


@jax.custom_jvp
def sincos(x: Array) -> tuple[Array, Array]:
    """``(jnp.sin(x), jnp.cos(x))``, within 2.5e-7 of the exact values for float32
    ``|x| <= 1000`` (tests/test_fusion.py); the derivative is exact (``cos``, ``-sin``).
    Float64 inputs go to ``jnp.sin`` and ``jnp.cos``.

    The angle is reduced to ``[-pi/4, pi/4]`` by a multiple ``j`` of pi/2 subtracted in
    three parts (exact for the first two, Cody and Waite), then Cephes' minimax
    polynomials for sin and cos there, swapped and negated by ``j mod 4``.
    """
    if jnp.result_type(x) == jnp.float64:
        return jnp.sin(x), jnp.cos(x)
    x = jnp.asarray(x, jnp.float32)
    j = jnp.round(x * (2 / math.pi))
    y = ((x - j * _PIO2[0]) - j * _PIO2[1]) - j * _PIO2[2]
    z = y * y
    s = ((-1.9515295891e-4 * z + 8.3321608736e-3) * z - 1.6666654611e-1) * z * y + y
    c = ((2.443315711809948e-5 * z - 1.388731625493765e-3) * z + 4.166664568298827e-2) * z * z - 0.5 * z + 1.0
    q = j.astype(jnp.int32) & 3
    sin = jnp.where(q == 0, s, jnp.where(q == 1, c, jnp.where(q == 2, -s, -c)))
    cos = jnp.where(q == 0, c, jnp.where(q == 1, -s, jnp.where(q == 2, -c, s)))
    return sin, cos


@sincos.defjvp
def _sincos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    s, c = sincos(x)
    return (s, c), (c * dx, -s * dx)


def acos(c: Array) -> Array:
    """``jnp.arccos(c)`` for c in [-1, 1], as ``atan2(sqrt((1 - c)(1 + c)), c)`` (see
    :func:`atan2`); within 4e-7 rad of the exact value, accurate near +-1 too.  At
    +-1 exactly the gradient is 0 (:func:`safe_sqrt`), where the true one, and
    ``jnp.arccos``'s, is infinite: a spot lit exactly on its axis stays finite."""
    return atan2(safe_sqrt((1 - c) * (1 + c)), c)


def dot(a: Float[Array, "... 3"], b: Float[Array, "... 3"]) -> Float[Array, "..."]:
    return component_sum(a * b)


def mat_vec(m: Float[Array, "3 3"], v: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    """``m @ v`` for each vector of `v` (i.e. ``v @ m.T``), written out: XLA:CPU makes a
    (n, 3) x (3, 3) product a library call, like a reduction."""
    col = lambda j: m[:, j].reshape((1,) * (v.ndim - 1) + (3,))  # noqa: E731
    return v[..., 0:1] * col(0) + v[..., 1:2] * col(1) + v[..., 2:3] * col(2)


def normalize(v: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    """v / |v|; the zero vector stays zero (and has a zero gradient)."""
    sq = dot(v, v)
    positive = sq > 0
    inv = jnp.where(positive, 1 / jnp.sqrt(jnp.where(positive, sq, 1)), 0)
    return v * inv[..., None]


def reflect(w: Float[Array, "... 3"], m: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    """Mirror `w` about the unit vector `m` (both pointing away from the surface)."""
    return 2 * dot(w, m)[..., None] * m - w


def reflect_z(w: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    """Mirror `w` about the local normal (0, 0, 1)."""
    return jnp.stack([-w[..., 0], -w[..., 1], w[..., 2]], axis=-1)
