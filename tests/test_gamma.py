"""Gamma as a choice (the lecture's gamma-correction section): PNG output encoded by
the sRGB curve, a pure power or nothing; 8-bit textures and slides decoded likewise;
a linear ramp survives encode -> decode through a file for every choice."""

from __future__ import annotations

import numpy as np
import pytest

import jaxrt
from jaxrt.image_io import read_image, write_image
from jaxrt.image_io.transfer import decode_srgb


@pytest.mark.parametrize("transfer, gamma", [("srgb", 2.2), ("gamma", 2.2), ("gamma", 1.8), ("linear", 1.0)])
def test_linear_ramp_survives_encode_decode_through_a_png(tmp_path, transfer, gamma):
    ramp = np.broadcast_to(np.linspace(0, 1, 256, dtype=np.float32)[None, :, None], (4, 256, 3)).copy()
    path = tmp_path / "ramp.png"
    write_image(path, ramp, transfer=transfer, gamma=gamma)
    back = read_image(path, transfer=transfer, gamma=gamma)
    # One 8-bit step of the encoded value, mapped back through the curve's slope.
    encoded = np.linspace(0, 1, 256)
    if transfer == "gamma":
        slope = gamma * np.maximum(encoded, 1 / 255) ** (gamma - 1)
    elif transfer == "srgb":
        slope = np.gradient(np.asarray(decode_srgb(encoded)), encoded)
    else:
        slope = np.ones_like(encoded)
    tolerance = 0.5 / 255 * slope.max() + 1e-6
    assert np.max(np.abs(back - ramp)) <= tolerance
    # Different curves store different bytes for the same ramp (the choice matters).
    if transfer != "linear":
        linear = tmp_path / "linear.png"
        write_image(linear, ramp, transfer="linear")
        assert not np.array_equal(read_image(linear, transfer="linear"), read_image(path, transfer="linear"))


def test_cli_writes_the_chosen_encoding(tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text(
        "camera: {fov: 20, look_at: {origin: [0, 0, 3], target: [0, 0, 0], up: [0, 1, 0]}}\n"
        "film: {width: 16, height: 2, spp: 1}\n"
        "integrator: {type: path, max_depth: 1}\n"
        "materials: {m: {type: diffuse, reflectance: 0.5}}\n"
        "shapes: [{type: rectangle, material: m, emitter: {type: area, radiance: 0.25}}]\n"
    )
    from jaxrt.cli import main

    values = {}
    # In-process, so the three renders share one compiled program (a subprocess each
    # compiled it again: 35 s of the suite); the console script itself is run as a
    # subprocess in tests/test_cli.py.  The film is 16 x 2 with the default box
    # filter, the structure of tests/test_film_filter.py's box render, whose program
    # this reuses (the rectangle fills the 20 degree view, so every pixel sees it).
    for transfer in ("srgb", "gamma", "linear"):
        out = tmp_path / f"{transfer}.png"
        assert main(["render", str(scene), "--out", str(out), "--quiet", "--transfer", transfer, "--gamma", "2.0"]) == 0
        values[transfer] = read_image(out, transfer="linear")[1, 8, 0] * 255
    # The emitter is seen directly: linear 0.25 everywhere.
    assert round(values["linear"]) == round(0.25 * 255)
    assert round(values["gamma"]) == round(0.5 * 255)  # 0.25 ** (1 / 2)
    assert round(values["srgb"]) == round(1.055 * 0.25 ** (1 / 2.4) * 255 - 0.055 * 255)


def test_texture_encoding_decodes_the_same_file_three_ways(tmp_path):
    from jaxrt.image_io.ldr import write_png

    tex = tmp_path / "grey.png"
    write_png(tex, np.full((2, 2, 3), 0.5, np.float32), transfer="linear")  # byte 128 (0.502)
    def scene(texture):
        return {
            "camera": {"fov": 20, "look_at": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}},
            "film": {"width": 4, "height": 4, "spp": 1},
            "integrator": {"type": "ao"},
            "materials": {"m": {"type": "diffuse", "reflectance": texture}},
            "shapes": [{"type": "rectangle", "material": "m"}],
        }
    byte = 128 / 255
    cases = {"srgb": float(decode_srgb(np.float64(byte))), "gamma": byte**2.0, "linear": byte}
    for encoding, expected in cases.items():
        texture = {"texture": str(tex), "encoding": encoding}
        if encoding == "gamma":
            texture["gamma"] = 2.0
        cs = jaxrt.load_scene(scene(texture))
        texels = np.asarray(cs.scene.textures.texels)
        np.testing.assert_allclose(texels, expected, rtol=1e-5)
    with pytest.raises(jaxrt.SceneError, match="only .encoding: gamma."):
        jaxrt.load_scene(scene({"texture": str(tex), "gamma": 2.0}))
