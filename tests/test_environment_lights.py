"""HDR environment maps and skyboxes as lights of the path tracer: a diffuse plane
under a uniform map renders albedo x radiance with every NEE strategy, BSDF-only,
NEE-only and MIS renders agree in mean on a real map, a skybox depends on the ray
direction alone, and bad environment input fails with the key named."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

import jaxrt
from jaxrt.image_io.exr import write_exr
from jaxrt.image_io.rgbe import write_hdr
from jaxrt.progressive import lower_pass
from jaxrt.scene.fields import SceneError

DATA = pathlib.Path(__file__).resolve().parents[1] / "scenes" / "lights"
STUDIO = DATA / "env" / "studio_small_05_1k.hdr"
SKYBOX = DATA / "cubemap"


def _plane_scene(emitter, mis="power", env_sampling="auto", spp=16, size=12):
    return {
        "camera": {"fov": 30, "look_at": {"origin": [0, 3, 0.01], "target": [0, 0, 0], "up": [0, 0, -1]}},
        "film": {"width": size, "height": size, "spp": spp},
        "integrator": {"type": "path", "max_depth": 2, "mis": mis, "rr": "off", "env_sampling": env_sampling},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.4}},
        # A large plane seen from above: it sees exactly the upper hemisphere.
        "shapes": [{"type": "rectangle", "material": "m", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 50}]}],
        "emitters": [emitter],
    }


def _with_glossy_sphere(scene):
    """`scene` plus a rough copper sphere (a tessellated one) on the plane, and one
    more bounce: the scene of test_techniques_agree_in_mean_on_a_real_map."""
    scene["materials"]["g"] = {"type": "conductor", "material": "Cu", "roughness": 0.25}
    scene["shapes"].append({"type": "sphere", "center": [0, 0.5, 0], "radius": 0.5, "material": "g"})
    scene["integrator"]["max_depth"] = 3
    return scene


@pytest.fixture(scope="module")
def uniform_map(tmp_path_factory):
    # EXR stores float32 exactly (RGBE would round to 8-bit mantissas).  The studio
    # map's size (512 x 1024): its sampling tables then have the studio map's shapes,
    # so the test below compiles the programs the real-map test reuses.
    path = tmp_path_factory.mktemp("env") / "uniform.exr"
    image = np.broadcast_to(np.asarray([0.5, 1.0, 2.0], np.float32), (512, 1024, 3))
    write_exr(path, np.ascontiguousarray(image))
    return path


@pytest.mark.parametrize("env_sampling", ["importance", "tessellated", "uniform"])
def test_diffuse_plane_under_a_uniform_map_renders_albedo_times_radiance(uniform_map, env_sampling):
    """E = pi L over the upper hemisphere, so L_out = rho L for every strategy and
    heuristic.

    With importance and tessellated sampling the scene is the real-map test's below
    (its glossy sphere, film and depth), so one compiled program per strategy serves
    both tests; the camera looks at the plane 40 units from the sphere.  The sphere
    there covers a view factor (r / d)^2 cos = 0.5^2 * 0.5 / 39.2^3 < 3e-6 of a
    pixel's hemisphere, and reflects some sky in what it hides: the answer moves by
    less than 3e-6 of itself, against the 2e-3 allowed.  The extra depth changes
    nothing (the plane never sees itself)."""
    emitter = {"type": "envmap", "file": str(uniform_map)}
    for mis in ("bsdf", "nee", "power"):
        if env_sampling == "uniform":  # no real-map test to share a program with
            scene = _plane_scene(emitter, mis, env_sampling)
        else:
            scene = _with_glossy_sphere(_plane_scene(emitter, mis, env_sampling, size=16))
            scene["camera"]["look_at"].update(origin=[40, 3, 0.01], target=[40, 0, 0])
        r = jaxrt.render(jaxrt.load_scene(scene), seed=1, progress=False)
        n = r.image.shape[0] * r.image.shape[1]
        mean, se = r.image.mean(axis=(0, 1)), np.sqrt(r.variance.sum(axis=(0, 1))) / n
        expected = 0.4 * np.asarray([0.5, 1.0, 2.0])
        assert np.all(np.abs(mean - expected) <= 4.5 * se + 2e-3 * expected), (env_sampling, mis, mean, se)


@pytest.mark.parametrize("env_sampling", ["importance", "compensated", "tessellated"])
def test_techniques_agree_in_mean_on_a_real_map(env_sampling):
    """The studio map (peak ~86, no tiny sun) under a glossy and a diffuse surface:
    BSDF sampling alone uses no environment density at all, so it checks NEE's
    samplers and both MIS weights independently.  With MIS compensation the NEE
    density is 0 over most of the map, so "nee" there relies on the BSDF samples'
    weight of 1 where NEE cannot reach: a missing weight would darken it."""
    scene = _plane_scene({"type": "envmap", "file": str(STUDIO), "transform": [{"rotate": {"axis": [0, 1, 0], "angle": 40}}]},
                         spp=64, size=16)
    scene = _with_glossy_sphere(scene)
    means = {}
    for mis in ("bsdf", "nee", "power"):
        scene["integrator"]["mis"] = mis
        scene["integrator"]["env_sampling"] = env_sampling
        r = jaxrt.render(jaxrt.load_scene(scene), seed=2, progress=False)
        n = r.image.shape[0] * r.image.shape[1]
        means[mis] = (r.image.mean(axis=(0, 1)), np.sqrt(r.variance.sum(axis=(0, 1))) / n, r.variance.mean())
    for mis in ("nee", "power"):
        diff = means[mis][0] - means["bsdf"][0]
        se = np.hypot(means[mis][1], means["bsdf"][1])
        assert np.all(np.abs(diff) <= 4.5 * se), (mis, diff, se)
    assert means["power"][2] < means["bsdf"][2]  # MIS does better than BSDF sampling alone


def test_skybox_depends_on_the_direction_alone():
    """Two cameras at different positions looking the same way at an empty scene
    (a tiny object far behind them) see the same sky, pixel for pixel."""
    def scene(origin):
        return {
            "camera": {"fov": 60, "look_at": {"origin": origin, "target": list(np.add(origin, [0.3, 0.2, 1.0])), "up": [0, 1, 0]}},
            "film": {"width": 16, "height": 12, "spp": 2},
            "integrator": {"type": "path", "max_depth": 1},
            "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
            "shapes": [{"type": "cube", "material": "m", "transform": [{"scale": 0.01}, {"translate": [0, 0, -100]}]}],
            "emitters": [{"type": "skybox", "folder": str(SKYBOX), "flip_sides": True}],
        }
    a = jaxrt.render(jaxrt.load_scene(scene([0, 0, 0])), seed=3, progress=False)
    b = jaxrt.render(jaxrt.load_scene(scene([5, -2, 7])), seed=3, progress=False)
    np.testing.assert_allclose(a.image, b.image, rtol=1e-5, atol=1e-6)
    assert a.image.max() > 0.05


def test_compensation_changes_only_the_sampling_table():
    """Compensated and plain importance sampling run one program (an experiment
    comparing them compiles once), and compensation concentrates the table."""
    plain = jaxrt.load_scene(_plane_scene({"type": "envmap", "file": str(STUDIO)}, env_sampling="importance"))
    comp = jaxrt.load_scene(_plane_scene({"type": "envmap", "file": str(STUDIO)}, env_sampling="compensated"))
    assert comp.spec == plain.spec
    assert lower_pass(comp).as_text() == lower_pass(plain).as_text()
    zero = lambda s: float(np.mean(np.asarray(s.scene.emitters.envmap.dist.values) == 0))  # noqa: E731
    assert zero(plain) == 0 and zero(comp) > 0.3


def test_compensation_input_is_checked():
    emitter = {"type": "envmap", "file": str(STUDIO)}
    scene = _plane_scene(emitter, env_sampling="importance")
    scene["integrator"]["env_compensation"] = 0.5
    with pytest.raises(SceneError, match="integrator.env_compensation: applies only with env_sampling: compensated"):
        jaxrt.load_scene(scene)
    scene["integrator"].update(env_sampling="compensated", env_compensation=0)
    with pytest.raises(SceneError, match="integrator.env_compensation"):
        jaxrt.load_scene(scene)
    with pytest.raises(SceneError, match="compensated needs an envmap"):
        jaxrt.load_scene(_plane_scene({"type": "constant", "radiance": 1}, env_sampling="compensated"))


def test_compensating_a_constant_map_is_refused(uniform_map):
    scene = _plane_scene({"type": "envmap", "file": str(uniform_map)}, env_sampling="compensated")
    with pytest.raises(SceneError, match=r"integrator.env_compensation: .*nothing to sample.*lower env_compensation"):
        jaxrt.load_scene(scene)


def test_programs_hold_only_their_environment():
    uniform = jaxrt.load_scene(_plane_scene({"type": "constant", "radiance": 1}))
    studio = jaxrt.load_scene(_plane_scene({"type": "envmap", "file": str(STUDIO)}))
    text_u = lower_pass(uniform).as_text(debug_info=True)
    text_s = lower_pass(studio).as_text(debug_info=True)
    assert "emitter.envmap" in text_s and "emitter.envmap" not in text_u
    assert "emitter.constant" in text_u and "emitter.constant" not in text_s


@pytest.mark.parametrize(
    "change, key, words",
    [
        ({"file": "missing.hdr"}, "emitters[0].file", "missing.hdr"),
        ({"file": "image.png"}, "emitters[0].file", ".hdr or .exr"),
        ({"transform": [{"scale": 2}]}, "emitters[0].transform", "rotations only"),
        ({"convention": "blender"}, "emitters[0].convention", "mitsuba"),
    ],
)
def test_bad_environment_input_names_the_key(tmp_path, change, key, words):
    emitter = {"type": "envmap", "file": str(STUDIO), **change}
    if change.get("file") == "image.png":
        emitter["file"] = str(tmp_path / "image.png")
    with pytest.raises(SceneError) as err:
        jaxrt.load_scene(_plane_scene(emitter))
    assert key in str(err.value) and words in str(err.value), str(err.value)


def test_non_two_to_one_maps_and_importance_on_a_skybox_are_rejected(tmp_path):
    square = tmp_path / "square.hdr"
    write_hdr(square, np.ones((16, 16, 3), np.float32))
    with pytest.raises(SceneError, match="2:1"):
        jaxrt.load_scene(_plane_scene({"type": "envmap", "file": str(square)}))
    with pytest.raises(SceneError, match="importance needs an envmap"):
        jaxrt.load_scene(_plane_scene({"type": "skybox", "folder": str(SKYBOX)}, env_sampling="importance"))
    scene = _plane_scene({"type": "constant", "radiance": 1})
    scene["emitters"].append({"type": "envmap", "file": str(STUDIO)})
    with pytest.raises(SceneError, match="at most one environment"):
        jaxrt.load_scene(scene)


def test_tessellated_average_refuses_environment_parameters():
    """Its NEE light is computed at load, so a fitted sky scale would reach only the
    BSDF samples: refused, not silently half-applied."""
    from jaxrt.errors import JaxrtInputError

    scene = jaxrt.load_scene(_plane_scene({"type": "envmap", "file": str(STUDIO)}, env_sampling="tessellated_average"))
    with pytest.raises(JaxrtInputError, match="cannot change under env_sampling: tessellated_average"):
        jaxrt.with_parameters(scene, {"emitters[0].scale": np.full(3, 2.0, np.float32)})
    plain = jaxrt.load_scene(_plane_scene({"type": "envmap", "file": str(STUDIO)}, env_sampling="tessellated"))
    jaxrt.with_parameters(plain, {"emitters[0].scale": np.full(3, 2.0, np.float32)})
