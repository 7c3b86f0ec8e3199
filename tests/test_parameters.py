"""Named scene parameters (jaxrt.scene.parameters): names for YAML and Mitsuba XML
scenes, values put into the scene pytree under jit, derivatives against central
differences, and unbiased renders when the host-built tables are stale.

Derivatives: every parameter kind's derivative of a projected image, in forward mode
(``jax.jacfwd``, what a fit uses; reverse mode through the render is checked in
tests/test_gradients.py), against central differences of renders at a fixed key, taken in float64 from float32 renders as in
tests/test_gradients.py.  The scene has no occluder, so no shadow edge moves with a
light (the derivative holds visibility fixed), and the spot's cone covers the whole
visible floor, so no pixel crosses its edge.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.errors import JaxrtInputError
from jaxrt.progressive import render_image
from jaxrt.sampling.rng import base_key
from jaxrt.scene.parameters import parameter_table, parameters, with_parameters

SCENE = {
    "camera": {"fov": 50, "look_at": {"origin": [0, 1.5, 2.5], "target": [0, 0, 0], "up": [0, 1, 0]}},
    "film": {"width": 8, "height": 8, "spp": 1},
    # NEE only, at depth 2: no contribution depends on a BSDF-sampled direction, so the
    # estimator at fixed random numbers is smooth in the roughness too (a sampled
    # direction moves with the roughness, and AD holds it fixed).
    "integrator": {"type": "path", "max_depth": 2, "rr": "off", "mis": "nee"},
    "materials": {
        "floor": {"type": "diffuse", "reflectance": [0.6, 0.5, 0.4]},
        "metal": {"type": "conductor", "material": "Au", "roughness": 0.3},
    },
    "shapes": [
        {"type": "rectangle", "material": "floor", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 2}]},
        {"type": "rectangle", "material": "metal",
         "transform": [{"scale": 0.5}, {"rotate": {"axis": [1, 0, 0], "angle": -60}}, {"translate": [0.6, 0.02, -0.4]}]},
        {"type": "rectangle", "material": "floor", "emitter": {"type": "area", "radiance": [1.5, 1.2, 1.0]},
         "transform": [{"scale": 0.3}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [-0.5, 1.6, 0]}]},
    ],
    "emitters": [
        {"type": "point", "position": [0.3, 1.0, 0.4], "intensity": [2.0, 1.8, 1.5]},
        {"type": "spot", "position": [-0.2, 1.8, 0.3], "direction": [0.1, -1, 0.05], "intensity": [4, 3, 2],
         "inner_angle": 20, "outer_angle": 75},
        {"type": "directional", "direction": [0.3, -1, -0.2], "irradiance": [0.5, 0.6, 0.7]},
        {"type": "constant", "radiance": [0.1, 0.12, 0.15]},
    ],
}
NAMES = [
    "emitters[0].position", "emitters[0].intensity",
    "emitters[1].position", "emitters[1].direction", "emitters[1].intensity",
    "emitters[1].outer_angle", "emitters[1].inner_angle",
    "emitters[2].direction", "emitters[2].irradiance",
    "emitters[3].radiance",
    "shapes[2].emitter.radiance",
    "materials.floor.reflectance", "materials.metal.roughness",
]
SPP = 2

XML = """<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0, 1, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
    <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
  </sensor>
  <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf>
  <shape type="rectangle"><ref id="white"/></shape>
  <shape type="rectangle" id="light">
    <transform name="to_world"><translate value="0, 2, 0"/></transform>
    <emitter type="area" id="lamp"><rgb name="radiance" value="3, 3, 3"/></emitter>
  </shape>
  <emitter type="point" id="bulb"><point name="position" value="0, 1, 1"/><rgb name="intensity" value="2, 2, 2"/></emitter>
  <emitter type="spot" id="spot"><float name="cutoff_angle" value="30"/><rgb name="intensity" value="5, 5, 5"/>
    <transform name="to_world"><lookat origin="0, 2, 0" target="0, 0, 0" up="0, 0, 1"/></transform></emitter>
  <emitter type="constant" id="sky"><rgb name="radiance" value="0.1, 0.1, 0.1"/></emitter>
</scene>
"""


@pytest.fixture(scope="module")
def scene():
    return jaxrt.load_scene(SCENE)


def test_yaml_scene_names_every_parameter_kind_by_its_key_path(scene):
    assert list(parameter_table(scene)) == NAMES


def test_xml_scene_names_parameters_by_id_and_accepts_mitsuba_traverse_names(tmp_path):
    path = tmp_path / "scene.xml"
    path.write_text(XML)
    table = parameter_table(jaxrt.load_scene(path))
    names = set(table)
    assert {"bulb.position", "bulb.intensity", "lamp.radiance", "spot.cutoff_angle", "spot.beam_width",
            "sky.radiance", "white.reflectance"} <= names
    aliases = {a: p.name for p in table.values() for a in p.aliases}
    assert aliases["bulb.intensity.value"] == "bulb.intensity"
    assert aliases["light.emitter.radiance.value"] == "lamp.radiance"
    assert aliases["emitters[0].position"] == "bulb.position"
    cs = jaxrt.load_scene(path)
    scene = with_parameters(cs, {"light.emitter.radiance.value": [1.0, 2.0, 3.0], "spot.cutoff_angle": 40.0})
    np.testing.assert_allclose(scene.emitters.area_radiance[-1], [1, 2, 3])
    np.testing.assert_allclose(scene.emitters.spot_cos_outer[0], math.cos(math.radians(40)), rtol=1e-6)


def test_unknown_parameter_name_is_refused_listing_the_scene_names(scene):
    with pytest.raises(JaxrtInputError, match=r"unknown scene parameter 'emitters\[0\].power'.*emitters\[0\].intensity"):
        with_parameters(scene, {"emitters[0].power": 1.0})


def test_wrong_shape_is_refused_naming_the_parameter(scene):
    with pytest.raises(JaxrtInputError, match=r"expected shape \(3,\) for emitters\[0\].position"):
        with_parameters(scene, {"emitters[0].position": [1.0, 2.0]})


def test_parameters_round_trip_and_derived_arrays_follow(scene):
    values = parameters(scene)
    back = with_parameters(scene, values)
    for a, b in zip(jax.tree_util.tree_leaves(scene.scene), jax.tree_util.tree_leaves(back)):
        np.testing.assert_allclose(np.asarray(a, np.float64), np.asarray(b, np.float64), rtol=2e-6, atol=1e-7)
    np.testing.assert_allclose(values["emitters[1].outer_angle"], 75.0, rtol=1e-6)
    new = with_parameters(scene, {"emitters[1].outer_angle": 50.0, "emitters[1].direction": [0.0, -2.0, 0.0],
                                  "emitters[2].direction": [0.0, -3.0, 4.0]})
    em = new.emitters
    np.testing.assert_allclose(em.spot_outer[0], math.radians(50), rtol=1e-6)
    np.testing.assert_allclose(em.spot_cos_outer[0], math.cos(math.radians(50)), rtol=1e-6)
    np.testing.assert_allclose(em.spot_direction[0], [0, -1, 0], atol=1e-7)
    np.testing.assert_allclose(em.directional_direction[0], [0, -0.6, 0.8], atol=1e-7)
    # The light-selection table is host-built and stays as it was.
    assert new.lights is scene.scene.lights


def _flat(values: dict) -> tuple[jax.Array, list]:
    parts = [(n, np.shape(v)) for n, v in values.items()]
    return jnp.concatenate([jnp.ravel(jnp.asarray(v, jnp.float32)) for v in values.values()]), parts


def _unflat(x, parts) -> dict:
    out, i = {}, 0
    for n, shape in parts:
        size = int(np.prod(shape, dtype=int))
        out[n] = x[i:i + size].reshape(shape)
        i += size
    return out


def _derivatives_of(scene, names=None):
    """(x0, parts, forward-mode Jacobian of a projected image, the projected image),
    over the parameters `names` (default: all)."""
    values = parameters(scene)
    x0, parts = _flat({n: values[n] for n in (names or values)})
    key = base_key(3)
    weights = jnp.asarray(WEIGHTS)

    def projected(x, s):
        image = render_image(with_parameters(scene, _unflat(x, parts), s), scene.spec, key, SPP)
        return jnp.sum(image * weights)

    forward = jax.jit(jax.jacfwd(projected))(x0, scene.scene)
    primal = jax.jit(projected)
    return x0, parts, forward, primal


def _check_against_central_differences(scene, derivatives, name):
    x0, parts, forward, primal = derivatives
    start = 0
    for n, shape in parts:
        size = int(np.prod(shape, dtype=int))
        if n == name:
            break
        start += size
    x = np.asarray(x0, np.float64)
    for i in range(start, start + size):
        # Steps of 1e-2 of the value's scale: truncation O(h^2) stays below the float32
        # rounding of the projected sum (~1e-6 relative) divided by h.
        h = 1e-2 * max(abs(x[i]), 0.1)
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        fd = (float(primal(jnp.asarray(up, jnp.float32), scene.scene)) - float(primal(jnp.asarray(down, jnp.float32), scene.scene))) / (2 * h)
        assert float(forward[i]) == pytest.approx(fd, rel=5e-3, abs=2e-4), (name, i - start)


@pytest.fixture(scope="module")
def derivatives(scene):
    return _derivatives_of(scene)


@pytest.mark.parametrize("name", NAMES)
def test_derivative_matches_central_differences(scene, derivatives, name):
    _check_against_central_differences(scene, derivatives, name)


LIGHTS = Path(__file__).resolve().parents[1] / "scenes" / "lights"
# Profiled and textured lights, a skybox and a rough plastic, NEE only at depth 2 (as
# SCENE).  The IES lights and the projector aim at the floor, inside their profiles
# (the profiled spot's cone covers the visible floor, as SCENE's spot).
SCENE_PROFILED = {
    **SCENE,
    "materials": {"coat": {"type": "plastic", "reflectance": [0.5, 0.4, 0.3], "roughness": 0.25}},
    "shapes": [SCENE["shapes"][0] | {"material": "coat"}],
    "emitters": [
        {"type": "point", "position": [0.2, 1.2, 0.1], "intensity": 0.004, "direction": [0, -1, 0],
         "ies": str(LIGHTS / "ies" / "arnoldusd_bega_50804K3.ies")},
        {"type": "projector", "position": [0, 1.6, 1.2], "direction": [0, -1, -0.6], "up": [0, 0, -1], "fov": 70,
         "intensity": 3, "image": str(LIGHTS / "gobo" / "rprsdk_textest.png")},
        {"type": "skybox", "folder": str(LIGHTS / "cubemap"), "scale": [0.3, 0.25, 0.2]},
        {"type": "spot", "position": [-0.2, 1.8, 0.3], "direction": [0.1, -1, 0.05], "intensity": [0.003, 0.002, 0.002],
         "inner_angle": 20, "outer_angle": 75, "ies": str(LIGHTS / "ies" / "arnoldusd_bega_50804K3.ies"),
         "ies_rotation": 20},
    ],
}
NAMES_PROFILED = ["emitters[0].position", "emitters[0].intensity", "emitters[1].intensity", "emitters[2].scale",
                  "emitters[3].position", "emitters[3].direction", "emitters[3].intensity", "emitters[3].outer_angle",
                  "emitters[3].inner_angle", "materials.coat.reflectance", "materials.coat.roughness"]
NAMES_ENVMAP = ["emitters[0].scale", "emitters[0].rotation", "emitters[0].texels"]
WEIGHTS = np.random.default_rng(0).uniform(0.5, 1.5, (8, 8, 3)).astype(np.float32)


@pytest.fixture(scope="module")
def profiled():
    scene = jaxrt.load_scene(SCENE_PROFILED)
    return scene, _derivatives_of(scene)


@pytest.fixture(scope="module")
def envmap(tmp_path_factory):
    """A smooth 64 x 32 map under BSDF sampling only: a sampled direction does not move
    with the map's rotation (NEE's would, in world space, and AD holds it fixed), and
    texels of 5.6 degrees keep the bilinear lookup's kinks out of the FD steps."""
    from jaxrt.image_io import write_image

    v, u = np.meshgrid(np.linspace(0, 1, 32), np.linspace(0, 1, 64), indexing="ij")
    image = np.stack([1 + 0.8 * np.sin(2 * np.pi * u) * np.sin(np.pi * v), 0.7 + 0.3 * np.cos(2 * np.pi * u),
                      0.5 + 0.4 * v], axis=-1).astype(np.float32)
    path = tmp_path_factory.mktemp("env") / "smooth.exr"
    write_image(path, image)
    scene = jaxrt.load_scene({
        **SCENE, "integrator": {"type": "path", "max_depth": 2, "rr": "off", "mis": "bsdf"},
        "shapes": SCENE["shapes"][:1],
        "emitters": [{"type": "envmap", "file": str(path), "scale": [1.0, 0.9, 0.8],
                      "transform": [{"rotate": {"axis": [0, 1, 0], "angle": 30}}]}],
    })
    return scene, _derivatives_of(scene, NAMES_ENVMAP[:2])


def test_profiled_and_environment_scenes_name_their_parameters(profiled, envmap):
    assert list(parameter_table(profiled[0])) == NAMES_PROFILED
    assert [n for n in parameter_table(envmap[0]) if n.startswith("emitters")] == NAMES_ENVMAP


@pytest.mark.parametrize("name", NAMES_PROFILED[1:])
def test_profiled_light_skybox_and_plastic_derivatives_match_central_differences(profiled, name):
    _check_against_central_differences(*profiled, name)


@pytest.mark.parametrize("name", NAMES_ENVMAP[:2])
def test_environment_map_derivatives_match_central_differences(envmap, name):
    _check_against_central_differences(*envmap, name)


def test_reverse_mode_matches_forward_mode_and_texel_central_differences(envmap):
    """render_image_vjp (adjoint passes, a traced spp) on the map's scale, rotation and
    2048 x 3 texels: the first two as forward mode has them, the texels that matter
    most against central differences."""
    from jaxrt.progressive import render_image_vjp

    scene, (x0, parts, forward, primal) = envmap
    values = {n: v for n, v in parameters(scene).items()}
    key = base_key(3)

    @jax.jit
    def reverse(vals, s, spp):
        return render_image_vjp(lambda v: with_parameters(scene, v, s), vals, scene.spec, key, spp, jnp.asarray(WEIGHTS))

    grads = reverse(values, scene.scene, jnp.int32(SPP))
    fwd = _unflat(forward, parts)
    for name in NAMES_ENVMAP[:2]:
        np.testing.assert_allclose(np.asarray(grads[name]), np.asarray(fwd[name]), rtol=2e-4, atol=1e-5)

    texels = np.asarray(values["emitters[0].texels"], np.float64)

    @jax.jit
    def projected(t, s):
        v = dict(values, **{"emitters[0].texels": t})
        return jnp.sum(render_image(with_parameters(scene, v, s), scene.spec, key, SPP) * WEIGHTS)

    g = np.asarray(grads["emitters[0].texels"])
    assert np.count_nonzero(g) > 100  # the floor and the sky see many texels
    for flat in np.argsort(-np.abs(g).reshape(-1))[:4]:
        i = np.unravel_index(flat, g.shape)
        h = 1e-2 * texels[i]
        up, down = texels.copy(), texels.copy()
        up[i] += h
        down[i] -= h
        fd = (float(projected(jnp.asarray(up, jnp.float32), scene.scene))
              - float(projected(jnp.asarray(down, jnp.float32), scene.scene))) / (2 * h)
        assert float(g[i]) == pytest.approx(fd, rel=5e-3, abs=2e-4), i


def test_changing_values_reuses_the_compiled_program(scene, derivatives):
    x0, _, _, primal = derivatives
    a = primal(x0, scene.scene)
    b = primal(x0 * 1.5, scene.scene)  # every parameter changed: still the one program
    assert primal._cache_size() == 1 and float(a) != float(b)


def test_stale_light_selection_table_keeps_the_estimate_unbiased():
    """Two point lights: the table built for intensities (1, 40) selects the second
    40x as often; the lights are then swapped to (40, 1) without rebuilding it.  The
    render must still estimate the swapped scene (loaded fresh, with its own table):
    the image means agree within their standard errors."""
    base = {**SCENE, "shapes": SCENE["shapes"][:1],
            "emitters": [{"type": "point", "position": [0.5, 1.0, 0.3], "intensity": 1.0},
                         {"type": "point", "position": [-0.5, 1.2, -0.2], "intensity": 40.0}]}
    stale = jaxrt.load_scene(base)
    swapped = dataclasses.replace(
        stale, scene=with_parameters(stale, {"emitters[0].intensity": 40.0, "emitters[1].intensity": 1.0}))
    fresh = jaxrt.load_scene({**base, "emitters": [{**base["emitters"][0], "intensity": 40.0},
                                                   {**base["emitters"][1], "intensity": 1.0}]})
    assert float(stale.scene.lights.pmf[1]) > 0.9 and float(fresh.scene.lights.pmf[0]) > 0.9
    a = jaxrt.render(swapped, spp=256, seed=1, progress=False)
    b = jaxrt.render(fresh, spp=256, seed=2, progress=False)
    mean_a, mean_b = a.image.mean(), b.image.mean()
    se = math.sqrt(a.variance.sum() + b.variance.sum()) / a.image.size
    assert abs(mean_a - mean_b) < 4 * se, (mean_a, mean_b, se)
    # The stale table is the worse estimator: its variance is larger.
    assert a.variance.sum() > b.variance.sum()


def test_area_rows_skip_the_placeholder_of_a_scene_of_analytic_shapes():
    """A scene of analytic shapes only gets one placeholder triangle at primitive 0."""
    cs = jaxrt.load_scene({
        "camera": {"fov": 40, "look_at": {"origin": [0, 0, 4], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": 4, "height": 4, "spp": 1},
        "integrator": {"type": "path", "max_depth": 2},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
        "shapes": [{"type": "sphere", "material": "m", "analytic": True},
                   {"type": "sphere", "material": "m", "analytic": True, "center": [2, 0, 0], "radius": 0.5,
                    "emitter": {"type": "area", "radiance": [1, 2, 3]}}],
    })
    assert cs.scene.emitters.area_radiance.shape[0] == 3  # placeholder, sphere, sphere
    np.testing.assert_allclose(parameters(cs)["shapes[1].emitter.radiance"], [1, 2, 3])
    scene = with_parameters(cs, {"shapes[1].emitter.radiance": [4.0, 5.0, 6.0]})
    np.testing.assert_allclose(scene.emitters.area_radiance, [[0, 0, 0], [0, 0, 0], [4, 5, 6]])
