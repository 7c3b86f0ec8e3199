"""Spotlights: a point light whose intensity falls off away from its axis.

A spot at position x_s with unit axis a, axis intensity I (W/sr) and half-angles
theta_i <= theta_o (degrees from the axis in scene files) sends intensity
I f(theta) in a direction at angle theta from a, with one of two falloff laws:

- ``smoothstep`` (the default, as pbrt-v4's spotlight): with c = cos(theta),
  f = smoothstep(cos theta_o, cos theta_i, c), i.e. t = (c - cos theta_o) /
  (cos theta_i - cos theta_o) clamped to [0, 1] and f = t^2 (3 - 2 t): 1 inside the
  inner cone, 0 outside the outer cone, C1-smooth in cos(theta) between.
- ``mitsuba`` (Mitsuba 3's ``spot`` emitter, for imported scenes): linear in the
  angle, f = (theta_o - theta) / (theta_o - theta_i) between the cones (1 inside the
  inner cone, 0 outside the outer one), where Mitsuba calls theta_o
  ``cutoff_angle`` and theta_i ``beam_width``.

When theta_i == theta_o the beam has a hard edge (f = 1 inside, 0 outside).

With an IES profile (:mod:`jaxrt.lights.ies`, its nadir along a), the intensity is
I P(w) f(theta), P the profile's candela towards w, as a luminaire is measured: the
profile is the spot's beam, and the cone cuts it off.

Power, for light selection: the integral of I P f over the sphere (P = 1 without a
profile), computed on the host by quadrature in theta of f times P's mean over the
horizontal angle, which is exact (:func:`spot_power`).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.lights.ies import IESTable, azimuthal_mean
from jaxrt.vecmath import acos

SMOOTHSTEP = 0
MITSUBA = 1
FALLOFF_CODES = {"smoothstep": SMOOTHSTEP, "mitsuba": MITSUBA}


def spot_falloff(cos_theta, cos_inner, cos_outer, inner, outer, law) -> jax.Array:
    """f(theta) of spots, all arguments (n,): the cosine of the angle to the axis, the
    cones' cosines and half-angles (radians), and the law code."""
    hard = cos_inner <= cos_outer
    t = jnp.clip((cos_theta - cos_outer) / jnp.where(hard, 1.0, cos_inner - cos_outer), 0.0, 1.0)
    smooth = t * t * (3.0 - 2.0 * t)
    theta = acos(jnp.clip(cos_theta, -1.0, 1.0))
    linear = jnp.clip((outer - theta) / jnp.where(outer > inner, outer - inner, 1.0), 0.0, 1.0)
    f = jnp.where(law == MITSUBA, linear, smooth)
    inside_inner = cos_theta >= cos_inner
    inside_outer = cos_theta > cos_outer
    return jnp.where(inside_inner & inside_outer | (hard & inside_outer), 1.0, jnp.where(inside_outer, f, 0.0))


# One compiled program for the host's power estimate: called eagerly, each of the
# falloff's jnp operations would compile on its own (50 programs, about 1 s).
_spot_falloff_program = jax.jit(spot_falloff)


def spot_power(
    intensity_luminance: float, inner_deg: float, outer_deg: float, law: str, profile: IESTable | None = None
) -> float:
    """Luminous power estimate 2 pi I int_0^outer Pbar(theta) f(theta) sin(theta)
    dtheta (host), with Pbar the `profile`'s mean candela over C at vertical angle
    theta (1 without a profile).  The trapezoid rule on 4097 angles: Pbar is
    piecewise linear, so its kinks cost O(h^2) and a cut-off at a profile's last
    measured angle O(h), h = outer / 4096 (2e-5 of the power for BEGA's profile in
    tests/test_ies_lights.py); the estimate only steers light selection."""
    theta = np.linspace(0.0, math.radians(outer_deg), 4097)
    c = np.cos(theta)
    f = np.asarray(
        _spot_falloff_program(
            jnp.asarray(c, jnp.float32),
            jnp.float32(math.cos(math.radians(inner_deg))),
            jnp.float32(math.cos(math.radians(outer_deg))),
            jnp.float32(math.radians(inner_deg)),
            jnp.float32(math.radians(outer_deg)),
            jnp.int32(FALLOFF_CODES[law]),
        ),
        np.float64,
    )
    if profile is not None:
        f = f * azimuthal_mean(profile, np.degrees(theta))
    return float(2 * math.pi * intensity_luminance * np.trapezoid(f * np.sin(theta), theta))
