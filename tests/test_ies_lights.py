"""IES profiles on point lights and spots in the path tracer: the wall a profiled
light faces renders at rho / pi x I(direction) x cos / d^2 with the profile's own
intensity in each direction (its frame and rotation included; a spot's cone falloff
times it), the uniform test profile equals an isotropic light (a plain spot), light
selection follows the profile's flux (over a spot's cone), a spot's named direction
turns its profile, and a malformed file or a misplaced key fails with the key named."""

from __future__ import annotations

import math
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.camera import sample_primary_rays
from jaxrt.lights.ies import candela_local, ies_flux, ies_table, parse_ies
from jaxrt.lights.power import light_power
from jaxrt.lights.spot import spot_falloff
from jaxrt.sampling.rng import base_key
from jaxrt.scene.fields import SceneError
from jaxrt.scene.parameters import parameters, with_parameters

IES = pathlib.Path(__file__).resolve().parents[1] / "scenes" / "lights" / "ies"
BEGA = IES / "arnoldusd_bega_50804K3.ies"  # bilateral, varies with C and gamma
UNIFORM = IES / "iesviewer360_test_uniform.ies"


def _wall(light, spp=4, size=20):
    return {
        "camera": {"fov": 70, "look_at": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": size, "height": size, "spp": spp},
        "integrator": {"type": "path", "max_depth": 2, "rr": "off"},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
        "shapes": [{"type": "rectangle", "material": "m", "transform": [{"scale": 4}]}],
        "emitters": [light],
    }


def test_profiled_light_on_a_wall_matches_the_profile_sample_by_sample():
    """The expected image evaluates the profile (in float64 from the parsed file) at
    the wall points of the very film positions the render drew."""
    light = {"type": "point", "position": [0.2, 0.1, 1.2], "intensity": [2.0, 1.5, 1.0], "ies": str(BEGA),
             "direction": [0.1, 0, -1], "ies_rotation": 30, "ies_flux": 1000}
    size, spp = 20, 4
    cs = jaxrt.load_scene(_wall(light, spp, size))
    r = jaxrt.render(cs, seed=1, progress=False)
    profile = parse_ies(BEGA)
    scale = 1000 / ies_flux(profile)
    table = ies_table(profile, scale)
    frame = np.asarray(cs.scene.emitters.point_ies_frame[0], np.float64)
    # The frame: z is the nadir, x is C = 0 turned by 30 degrees about z.
    z = np.array([0.1, 0, -1]) / np.linalg.norm([0.1, 0, -1])
    np.testing.assert_allclose(frame[2], z, atol=1e-6)
    np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-6)
    pixels = jnp.arange(size * size, dtype=jnp.int32)
    expected = np.zeros((size * size, 3))
    # Jitted, as inside the render (op by op it compiled a hundred small programs).
    primary_rays = jax.jit(sample_primary_rays, static_argnums=(1, 2))
    for sample in range(spp):
        o, d, _ = (np.asarray(a, np.float64) for a in primary_rays(cs.scene.camera, cs.spec.camera, size, base_key(1), sample, pixels))
        p = o - (o[:, 2] / d[:, 2])[:, None] * d
        to_p = p - np.asarray(light["position"])
        dist2 = np.sum(to_p**2, axis=-1)
        w = to_p / np.sqrt(dist2)[:, None]
        cd = np.asarray(candela_local(table, jnp.asarray(w @ frame.T, jnp.float32)), np.float64)
        cos_wall = -w[:, 2]
        expected += 0.5 / math.pi * np.asarray(light["intensity"])[None] * (cd * cos_wall / dist2)[:, None]
    expected = (expected / spp).reshape(size, size, 3)
    np.testing.assert_allclose(r.image, expected, rtol=2e-4, atol=1e-6)
    assert expected.max() > 10 * expected[expected > 0].min()  # the profile does vary over the wall


def test_uniform_profile_equals_an_isotropic_light():
    iso = {"type": "point", "position": [0.2, 0.1, 1.2], "intensity": 3.0}
    prof = dict(iso, ies=str(UNIFORM), direction=[0.3, -1, 0.2], ies_rotation=77)
    a = jaxrt.render(jaxrt.load_scene(_wall(iso)), seed=2, progress=False)
    b = jaxrt.render(jaxrt.load_scene(_wall(prof)), seed=2, progress=False)
    np.testing.assert_allclose(b.image, a.image, rtol=1e-5, atol=1e-7)


def test_light_selection_follows_the_profile_flux():
    lights = [
        {"type": "point", "position": [0, 0, 1], "intensity": 1.0, "ies": str(BEGA), "ies_flux": 8 * math.pi},
        {"type": "point", "position": [0, 0, 1], "intensity": 1.0},  # 4 pi lm
    ]
    scene = _wall(lights[0])
    scene["emitters"] = lights
    table = jaxrt.load_scene(scene).scene.lights
    np.testing.assert_allclose(np.asarray(table.pmf), [2 / 3, 1 / 3], rtol=1e-4)


def test_malformed_profile_names_the_key_and_the_line(tmp_path):
    bad = tmp_path / "bad.ies"
    bad.write_text("IESNA:LM-63-2002\nTILT=NONE\n1 1000 1 3 1 1 2 0 0 0\n1 1 100\n0 45 abc\n0\n1 2 3\n")
    with pytest.raises(SceneError) as err:
        jaxrt.load_scene(_wall({"type": "point", "position": [0, 0, 1], "intensity": 1, "ies": str(bad)}))
    message = str(err.value)
    assert "emitters[0].ies" in message and "bad.ies" in message and "line 5" in message, message
    with pytest.raises(SceneError, match="only a point light with an 'ies' profile"):
        jaxrt.load_scene(_wall({"type": "point", "position": [0, 0, 1], "intensity": 1, "direction": [0, 0, -1]}))


# Two profiled spots whose cones overlap in the middle of the wall: where one cone
# alone covers a point, selection can only choose that spot (pmf 1), and the render
# equals profile x falloff / d^2 sample by sample; where both do, it is a random
# choice by power, and the render's mean must still be that sum.
SPOT_BEGA = {"type": "spot", "position": [-0.55, 0.1, 1.2], "direction": [0.1, 0, -1], "intensity": [2.0, 1.5, 1.0],
             "inner_angle": 10, "outer_angle": 35, "ies": str(BEGA), "ies_rotation": 30, "ies_flux": 1000}
SPOT_UNIFORM = {"type": "spot", "position": [0.6, -0.1, 1.2], "direction": [-0.1, 0.05, -1], "intensity": [30, 40, 50],
                "inner_angle": 15, "outer_angle": 30, "falloff": "mitsuba", "ies": str(UNIFORM), "ies_rotation": 77}
SPOT_SPP = 16
# Cosine margin around a cone's edge: inside it float32 and float64 may disagree on
# whether a point is covered.
EDGE = 1e-4
# One jit per function, as inside the render (op by op they compile many programs).
_candela = jax.jit(candela_local)
_spot_falloff = jax.jit(spot_falloff)


def _falloff64(cos_t, spot):
    """A spot's falloff in float64, from the formulas of jaxrt.lights.spot."""
    inner, outer = math.radians(spot["inner_angle"]), math.radians(spot["outer_angle"])
    if spot.get("falloff", "smoothstep") == "smoothstep":
        t = np.clip((cos_t - math.cos(outer)) / (math.cos(inner) - math.cos(outer)), 0, 1)
        return t * t * (3 - 2 * t)
    return np.clip((outer - np.arccos(np.clip(cos_t, -1, 1))) / (outer - inner), 0, 1)


@pytest.fixture(scope="module")
def spots():
    """The two-spot wall, rendered once; the expected image per sample (float64), and
    which pixels only ever see one cone (or none)."""
    size = 20
    cs = jaxrt.load_scene(_wall(SPOT_BEGA, SPOT_SPP, size) | {"emitters": [SPOT_BEGA, SPOT_UNIFORM]})
    r = jaxrt.render(cs, seed=1, progress=False)
    table = ies_table(parse_ies(BEGA), 1000 / ies_flux(parse_ies(BEGA)))
    frame = np.asarray(cs.scene.emitters.spot_ies_frame[0], np.float64)
    pixels = jnp.arange(size * size, dtype=jnp.int32)
    expected = np.zeros((size * size, 3))
    both = np.zeros(size * size, bool)
    primary_rays = jax.jit(sample_primary_rays, static_argnums=(1, 2))
    for sample in range(SPOT_SPP):
        o, d, _ = (np.asarray(a, np.float64) for a in primary_rays(cs.scene.camera, cs.spec.camera, size, base_key(1), sample, pixels))
        p = o - (o[:, 2] / d[:, 2])[:, None] * d
        covered = []
        for spot in (SPOT_BEGA, SPOT_UNIFORM):
            to_p = p - np.asarray(spot["position"])
            dist2 = np.sum(to_p**2, axis=-1)
            w = to_p / np.sqrt(dist2)[:, None]
            axis = np.asarray(spot["direction"]) / np.linalg.norm(spot["direction"])
            cos_t = w @ axis
            covered.append(cos_t > math.cos(math.radians(spot["outer_angle"])) - EDGE)
            # The uniform profile (1 cd everywhere) is the plain spot: no lookup for it.
            cd = 1.0
            if spot is SPOT_BEGA:
                cd = np.asarray(_candela(table, jnp.asarray(w @ frame.T, jnp.float32)), np.float64)
            expected += 0.5 / math.pi * np.asarray(spot["intensity"])[None] * (cd * _falloff64(cos_t, spot) * -w[:, 2] / dist2)[:, None]
        both |= covered[0] & covered[1]
    expected = (expected / SPOT_SPP).reshape(size, size, 3)
    return cs, r, expected, ~both.reshape(size, size)


def test_profiled_spots_on_a_wall_match_profile_times_falloff_sample_by_sample(spots):
    cs, r, expected, one_cone = spots
    frame = np.asarray(cs.scene.emitters.spot_ies_frame[0], np.float64)
    z = np.array([0.1, 0, -1]) / np.linalg.norm([0.1, 0, -1])
    np.testing.assert_allclose(frame[2], z, atol=1e-6)  # the profile's nadir is the spot's axis
    x0, a = np.array([0.0, 1.0, 0.0]), math.radians(30)  # the world axis least aligned with it
    np.testing.assert_allclose(frame[0], math.cos(a) * x0 + math.sin(a) * np.cross(z, x0), atol=1e-6)  # C = 0
    np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-6)
    np.testing.assert_allclose(r.image[one_cone], expected[one_cone], rtol=2e-4, atol=1e-6)
    alone = (expected[..., 0] > 0) & one_cone
    left = np.arange(expected.shape[1]) < expected.shape[1] // 2  # the profiled spot's side
    assert alone[:, left].sum() > 20 and alone[:, ~left].sum() > 20  # each spot lights pixels alone
    beam = expected[:, left][alone[:, left], 0]
    assert beam.max() > 10 * beam.min()  # the profile and the cone do vary over the wall


def test_where_the_cones_overlap_the_profiled_spots_render_without_bias(spots):
    """Selection chooses either spot there, by power; each sample's estimate is one
    spot's light over its pmf, so only the mean agrees with the sum of the two."""
    _, r, expected, one_cone = spots
    overlap = ~one_cone
    assert overlap.sum() > 20
    residual = (r.image[overlap] - expected[overlap]).sum(axis=0)
    se = np.sqrt(r.variance[overlap].sum(axis=0))
    assert np.all(np.abs(residual) <= 4.5 * se), (residual, se)
    assert np.all(np.abs(r.image[overlap] - expected[overlap]).max(axis=0) > 1e-3)  # a random choice, really


def test_light_selection_follows_the_profile_flux_over_the_cone(spots):
    """Selection's power against a midpoint rule over the sphere (0.25 x 0.5 degree
    cells, in the spot's frame) of the device's profile lookup times its falloff
    (the uniform profile as 1 cd: a plain spot's power)."""
    cs = spots[0]
    em = cs.scene.emitters
    n_t, n_p = 720, 720
    theta = (np.arange(n_t) + 0.5) * math.pi / n_t
    phi = (np.arange(n_p) + 0.5) * 2 * math.pi / n_p
    t, p = np.meshgrid(theta, phi, indexing="ij")
    local = jnp.asarray(np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3), jnp.float32)
    power = []
    for i, spot in enumerate((SPOT_BEGA, SPOT_UNIFORM)):
        cd = np.asarray(_candela(em.spot_ies[0], local), np.float64) if spot is SPOT_BEGA else 1.0
        f = np.asarray(_spot_falloff(local[:, 2], em.spot_cos_inner[i], em.spot_cos_outer[i], em.spot_inner[i],
                                     em.spot_outer[i], em.spot_falloff[i]), np.float64)
        y = float(np.dot([0.2126, 0.7152, 0.0722], spot["intensity"]))
        power.append(y * np.sum(cd * f * np.sin(t).ravel()) * (math.pi / n_t) * (2 * math.pi / n_p))
    _, selection_power = light_power(em, cs.scene.geometry)["spot"]
    np.testing.assert_allclose(selection_power, power, rtol=2e-4)
    pmf = np.asarray(cs.scene.lights.pmf)
    np.testing.assert_allclose(pmf, np.asarray(power) / sum(power), rtol=2e-4)


def test_a_spots_named_direction_turns_its_profile(spots):
    cs = spots[0]
    values = parameters(cs)
    assert {"emitters[0].intensity", "emitters[0].direction", "emitters[1].intensity"} <= set(values)
    loaded = np.asarray(cs.scene.emitters.spot_ies_frame)

    @jax.jit
    def frames(direction, scene):
        em = with_parameters(cs, {"emitters[0].direction": direction}, scene).emitters
        return em.spot_ies_frame, em.spot_direction

    same, _ = frames(values["emitters[0].direction"] * 3, cs.scene)
    np.testing.assert_allclose(np.asarray(same), loaded, atol=1e-6)
    turned, axis = (np.asarray(a, np.float64) for a in frames(jnp.asarray([0.3, -0.2, -1.0]), cs.scene))
    np.testing.assert_allclose(turned[0, 2], axis[0], atol=1e-6)  # the nadir follows the axis
    np.testing.assert_allclose(turned[0] @ turned[0].T, np.eye(3), atol=1e-6)
    np.testing.assert_allclose(turned[1], loaded[1])  # the other spot stays


def test_malformed_profile_or_misplaced_key_on_a_spot_names_the_key(tmp_path):
    bad = tmp_path / "bad.ies"
    bad.write_text("IESNA:LM-63-2002\nTILT=NONE\n1 1000 1 3 1 1 2 0 0 0\n1 1 100\n0 45 abc\n0\n1 2 3\n")
    plain = {k: v for k, v in SPOT_BEGA.items() if not k.startswith("ies")}
    cases = [
        (dict(plain, ies=str(bad)), ("emitters[0].ies", "bad.ies", "line 5")),
        (dict(plain, ies=str(tmp_path / "none.ies")), ("emitters[0].ies", "not found")),
        (dict(plain, ies_rotation=30), ("emitters[0].ies_rotation", "only a spot with an 'ies' profile")),
        (dict(plain, ies_flux=100), ("emitters[0].ies_flux", "only a spot with an 'ies' profile")),
        (dict(SPOT_BEGA, ies_scale=2), ("emitters[0]", "unknown key 'ies_scale'")),
    ]
    for light, words in cases:
        with pytest.raises(SceneError) as err:
            jaxrt.load_scene(_wall(light))
        message = str(err.value)
        assert all(w in message for w in words) and "\n" not in message, message
