"""IES profiles on point lights in the path tracer: the wall a profiled light faces
renders at rho / pi x I(direction) x cos / d^2 with the profile's own intensity in
each direction (its frame and rotation included), the uniform test profile equals an
isotropic light, light selection follows the profile's flux, and a malformed file
fails with the key and the line named."""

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
from jaxrt.sampling.rng import base_key
from jaxrt.scene.fields import SceneError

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
