"""The Mitsuba 3 XML importer: syntax, the plugin subset, semantics and errors.

Rendering checks against Mitsuba's own images are in tests/test_mitsuba_references.py;
these tests need no render (except the CLI one) and run in seconds.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from jaxrt.errors import SceneError
from jaxrt.scene import load_description
from jaxrt.scene.mitsuba_import import D65_RGB, UNLIMITED_DEPTH, mitsuba_to_mapping

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes" / "mitsuba"

SENSOR = """
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <film type="hdrfilm">
            <integer name="width" value="32"/>
            <integer name="height" value="16"/>
            <rfilter type="box"/>
        </film>
    </sensor>
"""


def write(tmp_path: Path, body: str, sensor: str = SENSOR, name: str = "scene.xml") -> Path:
    path = tmp_path / name
    path.write_text(f'<?xml version="1.0"?>\n<scene version="3.0.0">\n{sensor}\n{textwrap.dedent(body)}\n</scene>\n')
    return path


def error_of(path: Path, **kw) -> SceneError:
    with pytest.raises(SceneError) as info:
        load_description(path, **kw)
    return info.value


def line_of(path: Path, needle: str) -> int:
    for i, text in enumerate(path.read_text().splitlines(), 1):
        if needle in text:
            return i
    raise AssertionError(needle)


RECT = '<shape type="rectangle"><bsdf type="diffuse"/></shape>'


# ---- every bundled scene converts and validates ---------------------------------------


@pytest.mark.parametrize("xml", sorted(SCENES.glob("*.xml")), ids=lambda p: p.stem)
def test_bundled_scenes_load(xml):
    desc = load_description(xml)
    assert desc.meshes and desc.film.width == 128


# ---- syntax ---------------------------------------------------------------------------


def test_defaults_parameters_and_refs(tmp_path):
    path = write(
        tmp_path,
        """
        <default name="albedo" value="0.25"/>
        <default name="r" value="2"/>
        <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="$albedo, $albedo, 0.5"/></bsdf>
        <shape type="sphere"><float name="radius" value="$r"/><ref id="grey"/></shape>
        <shape type="rectangle"><ref name="bsdf" id="grey"/></shape>
        """,
    )
    mapping, _, _ = mitsuba_to_mapping(path)
    assert mapping["materials"]["grey"] == {"type": "diffuse", "reflectance": [0.25, 0.25, 0.5]}
    assert [s["material"] for s in mapping["shapes"]] == ["grey", "grey"]
    assert mapping["shapes"][0]["radius"] == 2.0
    # parameters passed in override the file's defaults (as Mitsuba's load_file(**params))
    mapping, _, _ = mitsuba_to_mapping(path, {"albedo": 0.75})
    assert mapping["materials"]["grey"]["reflectance"] == [0.75, 0.75, 0.5]
    desc = load_description(path, overrides={"$r": 3, "film.spp": 7})
    assert desc.film.spp == 7
    assert np.allclose(np.linalg.norm(desc.meshes[0].vertices, axis=1), 3.0, atol=1e-5)


def test_transform_operations_compose_like_mitsuba(tmp_path):
    # Each operation left-multiplies: scale, then rotate +90 deg about y, then translate.
    path = write(
        tmp_path,
        """
        <shape type="rectangle">
            <transform name="to_world">
                <scale x="2" y="1" z="1"/>
                <rotate y="1" angle="90"/>
                <translate x="10" y="0" z="0"/>
            </transform>
            <bsdf type="diffuse"/>
        </shape>
        <shape type="rectangle">
            <transform name="to_world">
                <matrix value="1 0 0 5  0 0 -1 0  0 1 0 0  0 0 0 1"/>
            </transform>
            <bsdf type="diffuse"/>
        </shape>
        """,
    )
    desc = load_description(path)
    # rectangle corner (1, 1, 0) -> scale (2, 1, 0) -> rot_y(90): (x, z) -> (z, -x): (0, 1, -2) -> (10, 1, -2)
    v = desc.meshes[0].vertices
    assert np.isclose(v, [10, 1, -2], atol=1e-6).all(axis=1).any()
    assert np.allclose(v[:, 0], 10.0, atol=1e-6)  # the plane x = 10
    # row-major matrix: (x, y, z) -> (x + 5, -z, y); the rectangle goes to the plane y = 0... z = y
    v = desc.meshes[1].vertices
    assert np.allclose(v[:, 1], 0.0, atol=1e-6) and np.isclose(v, [6, 0, 1], atol=1e-6).all(axis=1).any()


def test_lookat_camera_and_fov_axes(tmp_path):
    body = RECT
    for axis, expect in [
        ("x", ("x", 45.0)),
        ("y", ("y", 45.0)),
        ("smaller", ("y", 45.0)),  # 32 x 16: y is the smaller side
        ("larger", ("x", 45.0)),
        ("diagonal", ("x", math.degrees(2 * math.atan(math.tan(math.radians(22.5)) * 32 / math.hypot(32, 16))))),
    ]:
        sensor = SENSOR.replace('<float name="fov" value="45"/>', f'<float name="fov" value="45"/><string name="fov_axis" value="{axis}"/>')
        desc = load_description(write(tmp_path, body, sensor))
        assert (desc.camera.fov_axis, pytest.approx(desc.camera.fov)) == (expect[0], pytest.approx(expect[1])), axis
    sensor = SENSOR.replace(
        '<float name="fov" value="45"/>',
        '<float name="fov" value="45"/><transform name="to_world"><lookat origin="1, 2, 3" target="1, 2, 2" up="0, 1, 0"/></transform>',
    )
    m = load_description(write(tmp_path, body, sensor)).camera.world_from_camera
    assert np.allclose(m[:3, 3], [1, 2, 3]) and np.allclose(m[:3, 2], [0, 0, -1])  # +z looks at the target
    assert np.allclose(m[:3, 0], [-1, 0, 0])  # camera +x = cross(up, dir): the image's left


def test_mitsuba_defaults(tmp_path):
    sensor = '<sensor type="perspective"><float name="fov" value="30"/></sensor>'
    mapping, _, _ = mitsuba_to_mapping(write(tmp_path, RECT, sensor))
    assert mapping["film"] == {"width": 768, "height": 576, "filter": "gaussian", "filter_method": "splat", "spp": 4}
    assert mapping["camera"]["near_clip"] == 1e-2 and mapping["camera"]["far_clip"] == 1e4
    assert mapping["integrator"] == {
        "type": "path", "max_depth": UNLIMITED_DEPTH, "rr_depth": 5, "mis": "power", "rr": "mitsuba",
        "light_selection": "uniform_emitter",
    }
    path = write(
        tmp_path,
        """
        <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
        <shape type="rectangle"><bsdf type="roughconductor"/></shape>
        <shape type="rectangle"><bsdf type="roughplastic"/></shape>
        <shape type="rectangle"><bsdf type="dielectric"/></shape>
        <shape type="rectangle"/>
        """,
    )
    mapping, _, _ = mitsuba_to_mapping(path)
    assert mapping["integrator"]["max_depth"] == UNLIMITED_DEPTH
    mats = [mapping["materials"][s["material"]] for s in mapping["shapes"]]
    assert mats[0] == {
        "type": "conductor", "material": "none", "specular_reflectance": [1.0] * 3,
        "roughness": 0.1, "distribution": "beckmann", "shadowing": "separable",
    }
    assert mats[1]["distribution"] == "beckmann" and mats[1]["roughness"] == 0.1 and mats[1]["model"] == "mitsuba"
    assert mats[1]["int_ior"] == "polypropylene" and mats[1]["reflectance"] == [0.5] * 3
    assert mats[2] == {"type": "dielectric", "int_ior": "bk7", "ext_ior": "air"}
    assert mats[3] == {"type": "diffuse", "reflectance": 0.5}
    desc = load_description(path)
    assert desc.materials[mapping["shapes"][2]["material"]].params["ext_ior"] == pytest.approx(1.000277)


def test_emitter_spectra_are_d65_and_frames(tmp_path):
    path = write(
        tmp_path,
        """
        <emitter type="point"><spectrum name="intensity" value="2"/><point name="position" x="0" y="3" z="0"/></emitter>
        <emitter type="point"><rgb name="intensity" value="2"/><transform name="to_world"><translate x="1" y="2" z="3"/></transform></emitter>
        <emitter type="spot">
            <float name="intensity" value="5"/><float name="cutoff_angle" value="40"/>
            <transform name="to_world"><lookat origin="0, 4, 0" target="0, 0, 0" up="0, 0, 1"/></transform>
        </emitter>
        <emitter type="directional"><vector name="direction" x="0" y="-2" z="0"/><spectrum name="irradiance" value="1"/></emitter>
        <shape type="rectangle"><bsdf type="diffuse"><spectrum name="reflectance" value="0.5"/></bsdf></shape>
        """,
    )
    mapping, _, _ = mitsuba_to_mapping(path)
    point, point2, spot, sun = mapping["emitters"]
    assert np.allclose(point["intensity"], 2 * np.array(D65_RGB))
    assert point2["intensity"] == [2.0] * 3 and np.allclose(point2["position"], [1, 2, 3])
    assert np.allclose(spot["position"], [0, 4, 0]) and np.allclose(spot["direction"], [0, -1, 0])
    # Mitsuba's defaults: beam_width = 3/4 of the cutoff; the falloff is linear in angle
    assert (spot["inner_angle"], spot["outer_angle"], spot["falloff"]) == (30.0, 40.0, "mitsuba")
    assert np.allclose(sun["irradiance"], D65_RGB)
    # a uniform spectrum on a BSDF is plain grey
    assert mapping["materials"][mapping["shapes"][0]["material"]]["reflectance"] == [0.5] * 3


def test_twosided_and_textures(tmp_path):
    (tmp_path / "t.png").write_bytes((ROOT / "scenes" / "mitsuba" / "assets" / "checker.png").read_bytes())
    path = write(
        tmp_path,
        """
        <texture type="bitmap" id="tex"><string name="filename" value="t.png"/><boolean name="raw" value="true"/></texture>
        <shape type="rectangle">
            <bsdf type="twosided"><bsdf type="plastic"><ref name="diffuse_reflectance" id="tex"/></bsdf></bsdf>
        </shape>
        """,
    )
    mapping, _, _ = mitsuba_to_mapping(path)
    mat = mapping["materials"][mapping["shapes"][0]["material"]]
    assert mat["two_sided"] is True and mat["reflectance"] == {"texture": "t.png", "filter": "bilinear", "encoding": "linear"}
    load_description(path)


# ---- errors name the file and line -----------------------------------------------------


@pytest.mark.parametrize(
    "body, needle, message",
    [
        ('<shape type="rectangle"><bsdf type="roughdielectric"/></shape>', "roughdielectric", "'roughdielectric' is not supported"),
        ('<shape type="rectangle"><bsdf type="diffuse"><float name="roughness" value="1"/></bsdf></shape>', "roughness", "property 'roughness'"),
        ('<shape type="serialized"><string name="filename" value="a.serialized"/></shape>', "serialized", "'serialized' is not supported"),
        ('<emitter type="area"><rgb name="radiance" value="1"/></emitter>' + RECT, 'emitter type="area"', "must be nested in a <shape>"),
        ('<shape type="rectangle"><ref id="nothing"/></shape>', "nothing", "no object with this id"),
        ('<shape type="sphere"><float name="radius" value="$missing"/></shape>', "$missing", "$missing has no value"),
        ('<shape type="sphere"><float name="radius" value="big"/></shape>', "big", "expected a number"),
        ('<shape type="rectangle"><bsdf type="diffuse"><spectrum name="reflectance" value="400:0.1, 700:0.5"/></bsdf></shape>', "400:", "wavelength"),
        ('<shape type="rectangle"><bsdf type="roughconductor"><float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.2"/></bsdf></shape>', "alpha_u", "anisotropic"),
        ('<shape type="rectangle"><bsdf type="roughconductor"><string name="distribution" value="phong"/></bsdf></shape>', "phong", "beckmann or ggx"),
        ('<integrator type="volpath"/>' + RECT, "volpath", "'volpath' is not supported"),
        ('<integrator type="path"><boolean name="hide_emitters" value="true"/></integrator>' + RECT, "hide_emitters", "hide_emitters"),
        ('<shape type="rectangle"><bsdf type="diffuse"/><bsdf type="diffuse"/></shape>', "</shape>", "more than one <bsdf>"),
        ('<include filename="other.xml"/>' + RECT, "include", "<include> is not supported"),
        ('<shape type="rectangle"><bsdf type="diffuse"></shape>', "</shape>", "malformed XML"),
        ('<shape type="sphere"><transform name="to_world"><scale x="1" y="2" z="1"/></transform></shape>', "to_world", "uniformly"),
    ],
)
def test_unsupported_or_malformed_input_names_the_line(tmp_path, body, needle, message):
    path = write(tmp_path, body)
    err = error_of(path)
    assert err.file == str(path)
    assert err.key is not None and err.key.startswith(f"line {line_of(path, needle)}"), (err.key, str(err))
    assert message in str(err)


def test_errors_found_after_conversion_keep_the_line(tmp_path):
    path = write(tmp_path, '<shape type="obj">\n<string name="filename" value="missing.obj"/>\n</shape>')
    err = error_of(path)
    assert err.key.startswith(f"line {line_of(path, 'missing.obj')}") and "missing.obj" in str(err)
    sensor = SENSOR.replace('<float name="fov" value="45"/>', '<float name="fov" value="45"/><transform name="to_world"><scale value="2"/></transform>')
    path = write(tmp_path, RECT, sensor)
    err = error_of(path)
    assert err.key.startswith(f"line {line_of(path, 'to_world')}") and "rigid" in str(err)


def test_version_and_structure_errors(tmp_path):
    path = tmp_path / "old.xml"
    path.write_text('<scene version="0.6.0">' + SENSOR + RECT + "</scene>")
    assert "version" in str(error_of(path))
    path.write_text('<scene version="3.0.0">' + RECT + "</scene>")
    assert "no <sensor>" in str(error_of(path))
    path.write_text('<scene version="3.0.0">' + SENSOR + "</scene>")
    assert "no <shape>" in str(error_of(path))
    assert "does not exist" in str(error_of(tmp_path / "absent.xml"))


def test_cli_reports_xml_errors_on_one_line(tmp_path):
    path = write(tmp_path, '<shape type="rectangle">\n<bsdf type="hair"/>\n</shape>')
    proc = subprocess.run(
        [sys.executable, "-m", "jaxrt.cli", "render", str(path), "--out", str(tmp_path / "x.exr")],
        capture_output=True, text=True,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{path}: line {line_of(path, 'hair')}" in lines[0] and "Traceback" not in proc.stderr


def test_nearest_and_bilinear_texture_lookup():
    # A 2 x 2 texture: lookups inside one texel are that texel with `nearest` and a
    # blend of the four with `bilinear` (Mitsuba's `filter_type`).  (Until this
    # test, `filter: nearest` was accepted but looked up bilinearly.)
    import jax.numpy as jnp

    from jaxrt.materials import TextureAtlas, lookup_texture

    texels = np.array([[0.0] * 3, [1.0] * 3, [2.0] * 3, [3.0] * 3], np.float32)  # rows top to bottom
    atlas = lambda near: TextureAtlas(  # noqa: E731
        texels=jnp.asarray(texels), offset=jnp.asarray([0]), size=jnp.asarray([[2, 2]]), nearest=jnp.asarray([near])
    )
    uv = jnp.asarray([[0.3, 0.7], [0.7, 0.7], [0.3, 0.3], [0.74, 0.26]], jnp.float32)  # v = 0 is the bottom row
    tex = jnp.zeros(4, jnp.int32)
    near = np.asarray(lookup_texture(atlas(True), tex, uv))[:, 0]
    np.testing.assert_allclose(near, [0.0, 1.0, 2.0, 3.0])
    bil = np.asarray(lookup_texture(atlas(False), tex, uv))[:, 0]
    # (0.3, 0.7): x = 0.1, y = 0.1 from texel 0's centre -> 0.1 * 1 + 0.1 * 2 = 0.3
    np.testing.assert_allclose(bil[0], 0.3, atol=1e-6)
    assert not np.allclose(bil, near)


def test_rgbe_decode_choices(tmp_path):
    # Radiance decodes a mantissa m at its bin centre, (m + 1/2) 2^(e - 136); Mitsuba,
    # pbrt-v4 and stb_image use m 2^(e - 136).  The importer asks for Mitsuba's.
    from jaxrt.image_io import write_image
    from jaxrt.image_io.rgbe import read_hdr

    img = np.full((4, 8, 3), 0.75, np.float32)
    write_image(tmp_path / "m.hdr", img)
    centre, floor = read_hdr(tmp_path / "m.hdr"), read_hdr(tmp_path / "m.hdr", bin_centre=False)
    # 0.75 = 192 / 256: stored as mantissa 192, exponent 128
    np.testing.assert_allclose(floor, 0.75)
    np.testing.assert_allclose(centre, 192.5 / 256)
    path = write(tmp_path, RECT + '<emitter type="envmap"><string name="filename" value="m.hdr"/></emitter>')
    mapping, _, _ = mitsuba_to_mapping(path)
    assert mapping["emitters"][0]["rgbe_decode"] == "mitsuba"
    desc = load_description(path)
    np.testing.assert_allclose(desc.emitters[0].params["image"], 0.75)


def test_mesh_normals_uv_flip_and_emitter_default_bsdf(tmp_path):
    import trimesh

    quad = trimesh.Trimesh(
        [[-1, -1, 0], [1, -1, 0], [1, 1, 0.5], [-1, 1, 0.5]], [[0, 1, 2], [0, 2, 3]], process=False,
        visual=trimesh.visual.TextureVisuals(uv=[[0, 0], [1, 0], [1, 1], [0, 1]]),
    )
    (tmp_path / "q.ply").write_bytes(trimesh.exchange.ply.export_ply(quad, vertex_normal=False, include_attributes=True))
    (tmp_path / "t.png").write_bytes((ROOT / "scenes" / "mitsuba" / "assets" / "checker.png").read_bytes())
    tex = '<bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="t.png"/></texture></bsdf>'
    path = write(
        tmp_path,
        f"""
        <shape type="ply"><string name="filename" value="q.ply"/>{tex}</shape>
        <shape type="ply"><string name="filename" value="q.ply"/><boolean name="face_normals" value="true"/>{tex}</shape>
        <shape type="rectangle"><emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>
        """,
    )
    desc = load_description(path)
    smooth, flat, light = desc.meshes
    # Mitsuba computes angle-weighted vertex normals for a mesh stored without them
    assert smooth.normals is not None and flat.normals is None
    n = np.cross([2, 0, 0], [0, 2, 0.5]) / np.linalg.norm(np.cross([2, 0, 0], [0, 2, 0.5]))
    np.testing.assert_allclose(smooth.normals, np.broadcast_to(n, (4, 3)), atol=1e-6)  # a planar quad
    # PLY (and built-in) v is flipped: Mitsuba's bitmaps have v = 0 at the top row
    np.testing.assert_allclose(smooth.uvs[:, 1], [1, 1, 0, 0])
    # an emitter without a BSDF is black, as in Mitsuba (not the usual diffuse 0.5)
    assert desc.materials[light.material].params["reflectance"] == pytest.approx([0.0] * 3)


def test_rotation_about_a_non_unit_axis_scales_as_in_mitsuba(tmp_path):
    # Mitsuba's Transform4f.rotate([1, 1, 0], 25) (3.9, printed): it does not
    # normalise the axis, so the matrix is not orthogonal.
    mitsuba = np.array([[1.0, 0.09369, 0.42262], [0.09369, 1.0, -0.42262], [-0.42262, 0.42262, 0.90631]])
    path = write(
        tmp_path,
        '<shape type="rectangle"><transform name="to_world"><rotate x="1" y="1" angle="25"/></transform><bsdf type="diffuse"/></shape>'
        '<shape type="rectangle"><transform name="to_world"><rotate x="1" angle="25"/></transform><bsdf type="diffuse"/></shape>',
    )
    desc = load_description(path)
    corners = np.array([[-1.0, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    np.testing.assert_allclose(desc.meshes[0].vertices, corners @ mitsuba.T, atol=1e-5)
    # a unit axis stays a rotation
    np.testing.assert_allclose(np.linalg.norm(desc.meshes[1].vertices, axis=1), np.sqrt(2), atol=1e-9)
