"""The projective spotlight: a marked slide lands on a wall the right way up and not
mirrored for a viewer behind the projector, at the intensity the inverse-square law
gives, and nothing lands outside the frustum; the bundled gobo loads."""

from __future__ import annotations

import math
import pathlib

import jax.numpy as jnp
import numpy as np

import jaxrt
from jaxrt.image_io.exr import write_exr
from jaxrt.lights.projector import projector, projector_intensity

GOBO = pathlib.Path(__file__).resolve().parents[1] / "scenes" / "lights" / "gobo" / "rprsdk_textest.png"

# Quadrants of the slide (rows top to bottom, columns left to right).
RED, GREEN, BLUE, WHITE = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 1.0, 1.0)


def _slide(tmp_path) -> pathlib.Path:
    image = np.zeros((6, 8, 3), np.float32)
    image[:3, :4], image[:3, 4:], image[3:, :4], image[3:, 4:] = RED, GREEN, BLUE, WHITE
    path = tmp_path / "marked.exr"
    write_exr(path, image)
    return path


def _scene(slide, size=40):
    return {
        # The camera stands behind the projector and looks the same way.
        "camera": {"fov": 60, "look_at": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": size, "height": size, "spp": 4},
        "integrator": {"type": "path", "max_depth": 2, "rr": "off"},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
        "shapes": [{"type": "rectangle", "material": "m", "transform": [{"scale": 4}]}],
        "emitters": [{"type": "projector", "position": [0, 0, 2], "direction": [0, 0, -1], "up": [0, 1, 0],
                      "fov": 40, "intensity": 8, "image": str(slide)}],
    }


def test_slide_appears_the_right_way_up_and_not_mirrored(tmp_path):
    size = 40
    r = jaxrt.render(jaxrt.load_scene(_scene(_slide(tmp_path), size)), seed=1, progress=False)
    img = r.image
    # The beam: 40 degrees wide (tan 20 deg * 2 = 0.73 at the wall), 6/8 of that tall;
    # the view: 60 degrees at distance 3 (3.46 wide).  Sample well inside each quadrant.
    beam_half_x = 2 * math.tan(math.radians(20))
    view_half = 3 * math.tan(math.radians(30))
    def pixel(x, y):  # world point on the wall -> image pixel (image left is world -x)
        col = int((x / view_half + 1) / 2 * size)
        row = int((1 - y / view_half) / 2 * size)
        return img[row, col]
    qx, qy = beam_half_x / 2, beam_half_x * 6 / 8 / 2
    for (x, y), colour in (((-qx, qy), RED), ((qx, qy), GREEN), ((-qx, -qy), BLUE), ((qx, -qy), WHITE)):
        value = pixel(x, y)
        lit = np.asarray(colour) > 0
        assert np.all(value[lit] > 0.1) and np.all(value[~lit] == 0), (colour, value)
    # Outside the frustum: dark.
    assert np.all(pixel(1.6 * beam_half_x, 0) == 0) and np.all(pixel(0, 1.2 * beam_half_x) == 0)


def test_projected_intensity_follows_the_inverse_square_law(tmp_path):
    """rho / pi x I x pixel x cos / d^2 on the wall, compared at the projector's own
    direction function (the same nearest pixel)."""
    proj = projector([0, 0, 2], [0, 0, -1], [0, 1, 0], 8.0, np.ones((6, 8, 3), np.float32), 40)
    w = jnp.asarray([[0.0, 0.0, -1.0], [0.1, 0.05, -1.0]], jnp.float32)
    w = w / jnp.linalg.norm(w, axis=1, keepdims=True)
    np.testing.assert_allclose(np.asarray(projector_intensity(proj, w)), 8.0)
    np.testing.assert_allclose(np.asarray(projector_intensity(proj, -w)), 0.0)  # behind it
    size = 40
    scene = _scene(_slide(tmp_path), size)
    scene["emitters"][0]["image"] = str(tmp_path / "white.exr")
    write_exr(tmp_path / "white.exr", np.ones((6, 8, 3), np.float32))
    scene["camera"]["fov"] = 2  # a narrow view around the axis: d ~ 2, cos ~ 1
    r = jaxrt.render(jaxrt.load_scene(scene), seed=2, progress=False)
    np.testing.assert_allclose(r.image.mean(), 0.5 / math.pi * 8.0 / 4.0, rtol=1e-3)


def test_bundled_gobo_loads_as_a_slide():
    scene = _scene(GOBO)
    cs = jaxrt.load_scene(scene)
    image = np.asarray(cs.scene.emitters.projectors[0].image)
    assert image.shape == (1024, 1024, 3) and 0 <= image.min() and image.max() <= 1.0
    assert cs.scene.lights.n_projector == 1


def test_each_light_kind_compiles_only_into_scenes_that_have_it(tmp_path):
    """Every light kind's code runs under jax.named_scope("emitter.<kind>"): a scene
    lowers to a program holding only the scopes of the kinds it has."""
    from jaxrt.progressive import lower_pass

    ies = str(pathlib.Path(__file__).resolve().parents[1] / "scenes" / "lights" / "ies" / "iesviewer360_test_uniform.ies")
    kinds = {
        "spot": {"type": "spot", "position": [0, 0, 2], "direction": [0, 0, -1], "intensity": 1, "inner_angle": 10, "outer_angle": 20},
        "projector": _scene(_slide(tmp_path))["emitters"][0],
        "ies": {"type": "point", "position": [0, 0, 2], "intensity": 1, "ies": ies},
        "point": {"type": "point", "position": [0, 0, 2], "intensity": 1},
    }
    for kind, emitter in kinds.items():
        scene = _scene(_slide(tmp_path), size=8)
        scene["emitters"] = [emitter]
        text = lower_pass(jaxrt.load_scene(scene)).as_text(debug_info=True)
        for other in ("spot", "projector", "ies", "environment", "sphere"):
            assert (f"emitter.{other}" in text) == (other == kind), (kind, other)
