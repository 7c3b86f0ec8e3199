"""Spotlights: the two falloff laws, the inverse-square law on a diffuse wall, light
selection that never picks a spot whose cone misses the shading point (with the
pmf it reports), and MIS with area lights staying unbiased under that selection."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

import jaxrt
from jaxrt.lights import select_light_at, selection_scale
from jaxrt.lights.spot import MITSUBA, SMOOTHSTEP, spot_falloff


def _falloff(theta_deg, inner, outer, law):
    r = np.radians
    f = spot_falloff(
        jnp.cos(jnp.asarray(r(theta_deg), jnp.float32)),
        jnp.float32(math.cos(r(inner))),
        jnp.float32(math.cos(r(outer))),
        jnp.float32(r(inner)),
        jnp.float32(r(outer)),
        jnp.int32(law),
    )
    return np.asarray(f, np.float64)


def test_falloff_laws():
    theta = np.array([0.0, 9.9, 20.0, 30.0, 39.9, 40.1, 90.0, 180.0])
    lin = _falloff(theta, 10, 40, MITSUBA)
    np.testing.assert_allclose(lin[[0, 1]], 1.0)
    np.testing.assert_allclose(lin[2], 2 / 3, rtol=1e-5)  # linear in the angle
    np.testing.assert_allclose(lin[3], 1 / 3, rtol=1e-5)
    np.testing.assert_allclose(lin[5:], 0.0)
    smooth = _falloff(theta, 10, 40, SMOOTHSTEP)
    np.testing.assert_allclose(smooth[[0, 1]], 1.0)
    c_i, c_o = math.cos(math.radians(10)), math.cos(math.radians(40))
    t = (math.cos(math.radians(20)) - c_o) / (c_i - c_o)
    np.testing.assert_allclose(smooth[2], t * t * (3 - 2 * t), rtol=1e-5)
    np.testing.assert_allclose(smooth[5:], 0.0)
    assert np.all(np.diff(smooth) <= 1e-7) and np.all(np.diff(lin) <= 1e-7)
    # A hard-edged beam (inner == outer).
    np.testing.assert_allclose(_falloff(np.array([0.0, 24.9, 25.1]), 25, 25, SMOOTHSTEP), [1, 1, 0])


def _wall(spots, extra_emitters=(), shapes=(), mis="power", spp=4, size=24, fov=70, max_depth=2):
    return {
        "camera": {"fov": fov, "look_at": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": size, "height": size, "spp": spp},
        "integrator": {"type": "path", "max_depth": max_depth, "mis": mis, "rr": "off"},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
        # The wall z = 0, facing +z (towards the camera and the spots).
        "shapes": [{"type": "rectangle", "material": "m", "transform": [{"scale": 4}]}, *shapes],
        "emitters": [*spots, *extra_emitters],
    }


SPOT = {"type": "spot", "position": [0.3, -0.2, 1.5], "direction": [0.1, 0.05, -1], "intensity": [6, 4, 2],
        "inner_angle": 15, "outer_angle": 35}


@pytest.mark.parametrize("falloff", ["smoothstep", "mitsuba"])
def test_spot_on_a_diffuse_wall_follows_the_inverse_square_law(falloff):
    """Direct light only: L = rho / pi * I f(theta) cos(theta_wall) / d^2 at the wall
    point a camera ray hits.  The expected image averages that formula (in float64)
    over the very film positions the render drew (the project's camera and its FILM
    stream), so the two agree to float32 rounding, pixel by pixel, cone edges
    included."""
    from jaxrt.camera import sample_primary_rays
    from jaxrt.sampling.rng import base_key

    spot = dict(SPOT, falloff=falloff)
    size, spp = 24, 8
    cs = jaxrt.load_scene(_wall([spot], spp=spp, size=size))
    r = jaxrt.render(cs, seed=1, progress=False)
    pixels = jnp.arange(size * size, dtype=jnp.int32)
    axis = np.asarray(spot["direction"], float) / np.linalg.norm(spot["direction"])
    law = SMOOTHSTEP if falloff == "smoothstep" else MITSUBA
    expected = np.zeros((size * size, 3))
    # Jitted, as inside the render (op by op it compiled a hundred small programs).
    primary_rays = jax.jit(sample_primary_rays, static_argnums=(1, 2))
    for sample in range(spp):
        o, d, _ = (np.asarray(a, np.float64) for a in primary_rays(cs.scene.camera, cs.spec.camera, size, base_key(1), sample, pixels))
        p = o - (o[:, 2] / d[:, 2])[:, None] * d  # the wall z = 0
        to_p = p - np.asarray(spot["position"])
        dist2 = np.sum(to_p**2, axis=-1)
        cos_t = (to_p @ axis) / np.sqrt(dist2)
        f = _falloff(np.degrees(np.arccos(np.clip(cos_t, -1, 1))), 15, 35, law)
        cos_wall = -to_p[:, 2] / np.sqrt(dist2)
        expected += 0.5 / math.pi * np.asarray(spot["intensity"])[None] * (f * cos_wall / dist2)[:, None]
    expected = (expected / spp).reshape(size, size, 3)
    np.testing.assert_allclose(r.image, expected, rtol=2e-4, atol=1e-7)
    lit = expected[..., 0] > 0
    assert 50 < lit.sum() < size * size - 50  # the beam's edge is inside the view


def test_selection_never_picks_a_spot_whose_cone_misses_the_point():
    away = {"type": "spot", "position": [0, 0, 1], "direction": [0, 0, 1], "intensity": 50,
            "inner_angle": 20, "outer_angle": 40}
    cs = jaxrt.load_scene(_wall([SPOT, away], extra_emitters=[{"type": "point", "position": [0, 1, 1], "intensity": 1}]))
    table, emitters = cs.scene.lights, cs.scene.emitters
    assert table.n_spot == 2
    n = 200_000
    x = jnp.broadcast_to(jnp.asarray([0.3, -0.2, 0.0], jnp.float32), (n, 3))  # on the wall, under SPOT
    u = jnp.asarray(np.random.default_rng(0).random(n), jnp.float32)
    slot, pmf = jax.jit(select_light_at)(table, emitters, x, u)
    slot, pmf = np.asarray(slot), np.asarray(pmf)
    kinds = np.asarray(table.kind)[slot]
    idx = np.asarray(table.index)[slot]
    assert not np.any((kinds == SPOT) & (idx == 1))  # the spot facing away: never
    # The reported pmf is the frequency of each slot, and sums to 1 over the slots used.
    used, counts = np.unique(slot, return_counts=True)
    p = np.array([pmf[slot == s][0] for s in used], np.float64)
    np.testing.assert_allclose(p.sum(), 1.0, rtol=1e-5)
    assert scipy.stats.chisquare(counts, p / p.sum() * n).pvalue > 1e-3
    scale = float(selection_scale(table, emitters, x[:1])[0])
    np.testing.assert_allclose(p[np.asarray(table.kind)[used] != SPOT], np.asarray(table.pmf)[used[np.asarray(table.kind)[used] != SPOT]] * scale, rtol=1e-5)


def test_a_spot_facing_away_changes_nothing():
    """Never chosen on the wall, so the render is the single-spot render, sample for
    sample (the same random numbers make the same choices)."""
    away = {"type": "spot", "position": [0, 0, 1], "direction": [0, 0, 1], "intensity": 50,
            "inner_angle": 20, "outer_angle": 40}
    one = jaxrt.render(jaxrt.load_scene(_wall([SPOT])), seed=2, progress=False)
    two = jaxrt.render(jaxrt.load_scene(_wall([SPOT, away])), seed=2, progress=False)
    np.testing.assert_allclose(two.image, one.image, rtol=1e-5, atol=1e-7)


def test_mis_with_an_area_light_stays_unbiased_under_spot_aware_selection():
    """A spot lights part of the wall and an area light all of it.  Off the spot's
    cone the area light's selection probability is pmf / W(x), here 8.5 times its
    table pmf, and BSDF-sampled rays must use that same probability in their MIS
    weights.  Every heuristic must then give the same mean as BSDF sampling alone
    (which uses no light selection for the area light; the spot, a delta light, is
    always NEE's).  The comparison is over the pixels the spot does not reach, where
    a wrong weight shows most: with the scale left out, the balance heuristic comes
    out 38% high there, about 13 standard errors (at 16 x 16 pixels; the film is
    24 x 24 here, the size of the spot tests above, so that the spot-only render of
    the cone's mask reuses their program: 2.25 times the pixels, smaller errors)."""
    # A large area light beside the view, facing +x across the wall, so that BSDF
    # sampling finds it often and its MIS weights matter; a strong spot, so that
    # W(x) is far from 1 off its cone.
    area = {"type": "rectangle", "material": "m", "emitter": {"type": "area", "radiance": 1},
            "transform": [{"scale": 1.5}, {"rotate": {"axis": [0, 1, 0], "angle": 90}}, {"translate": [-2.2, 0, 1.0]}]}
    spot = dict(SPOT, intensity=[400, 300, 200])
    off_cone = jaxrt.render(jaxrt.load_scene(_wall([spot], spp=4, size=24)), seed=3, progress=False).image[..., 0] == 0
    assert off_cone.sum() > 225
    means = {}
    for mis in ("bsdf", "nee", "balance", "power"):
        r = jaxrt.render(jaxrt.load_scene(_wall([spot], shapes=[area], mis=mis, spp=64, size=24)), seed=3, progress=False)
        for region, mask in (("all", np.ones_like(off_cone)), ("off cone", off_cone)):
            n = mask.sum()
            means[mis, region] = (r.image[mask].mean(axis=0), np.sqrt(r.variance[mask].sum(axis=0)) / n)
    for mis in ("nee", "balance", "power"):
        for region in ("all", "off cone"):
            diff = means[mis, region][0] - means["bsdf", region][0]
            se = np.hypot(means[mis, region][1], means["bsdf", region][1])
            assert np.all(np.abs(diff) <= 4.5 * se), (mis, region, diff, se)
