"""The ``jaxrt render`` command line: what it writes, and how it refuses bad input.

Everything runs in-process through :func:`jaxrt.cli.main`, except one subprocess test
of the installed ``jaxrt`` console script.  Bad input must exit with status 2 and one
line on stderr naming the file, the key path and what was expected, never a traceback.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from jaxrt.cli import main
from jaxrt.image_io import read_exr

SCENES = Path(__file__).resolve().parent.parent / "scenes"

# A tiny valid scene; every bad scene below is this with one thing broken.  Line
# numbers matter for the YAML syntax test: `fov` is on line 3.
BASE = """\
camera:
  type: pinhole
  fov: 40
  look_at: {origin: [0, 0, 3], target: [0, 0, 0], up: [0, 1, 0]}
film: {width: 8, height: 8, spp: 2}
materials:
  grey: {type: diffuse, reflectance: 0.5}
shapes:
  - {type: rectangle, material: grey}
"""
RECTANGLE = "  - {type: rectangle, material: grey}\n"


def write_scene(tmp_path: Path, text: str = BASE, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def mesh_scene(tmp_path: Path, mesh_file: str) -> Path:
    return write_scene(tmp_path, BASE.replace(RECTANGLE, f"  - {{type: mesh, file: {mesh_file}, material: grey}}\n"))


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """``main(["render", *argv])`` -> (exit status, stdout, stderr); argparse's
    SystemExit becomes its status."""
    try:
        code = main(["render", *argv])
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_input_error(capsys, argv, *fragments: str) -> str:
    """Exit status 2, exactly one line on stderr (``jaxrt: error: ...``) that contains
    every fragment, nothing on stdout, no traceback, no image written."""
    cwd_before = set(os.listdir("."))
    code, out, err = run(capsys, *argv, "--quiet")
    assert "Traceback" not in out + err, err
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("jaxrt: error: "), line
    for fragment in fragments:
        assert fragment in line, f"{fragment!r} not in {line!r}"
    assert set(os.listdir(".")) == cwd_before  # no image left behind
    return line


def assert_usage_error(capsys, argv, *fragments: str) -> str:
    """An argparse error: status 2, one ``error:`` line pointing at --help, no usage
    block, no traceback."""
    code, out, err = run(capsys, *argv, "--quiet")
    assert "Traceback" not in out + err, err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jaxrt render: error: "), err
    assert lines[0].endswith("(see jaxrt render --help)"), err
    for fragment in fragments:
        assert fragment in lines[-1], f"{fragment!r} not in {lines[-1]!r}"
    return lines[-1]


@pytest.fixture(autouse=True)
def in_tmp_path(tmp_path, monkeypatch):
    """Run every test from an empty working directory."""
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)


# --------------------------------------------------------------------------------------
# the happy path


def test_render_writes_exr_with_metadata(tmp_path, capsys):
    scene = write_scene(tmp_path)
    out = tmp_path / "image.exr"
    code, stdout, err = run(capsys, str(scene), "--out", str(out), "--seed", "3", "--quiet")
    assert code == 0, err
    assert "Traceback" not in stdout + err
    assert f"wrote {out}" in err
    rgb, meta = read_exr(out)
    assert rgb.shape == (8, 8, 3) and rgb.dtype == np.float32
    assert np.all(np.isfinite(rgb)) and rgb.max() > 0
    assert meta["spp"] == 2
    assert meta["seed"] == 3
    assert isinstance(meta["render_time_s"], float) and meta["render_time_s"] >= 0
    assert meta["scene"] == str(scene)
    # The variance of the estimate travels as a second layer (as Mitsuba's moment
    # integrator's does), equal to the API's for the same seed.
    import jaxrt
    from jaxrt.image_io import read_exr_channels

    expected = jaxrt.render(jaxrt.load_scene(scene), seed=3, progress=False)
    variance = read_exr_channels(out)["variance"]
    assert variance.shape == (8, 8, 3) and variance.max() > 0
    np.testing.assert_array_equal(variance, expected.variance.astype(np.float32))


def test_render_writes_png(tmp_path, capsys):
    scene = write_scene(tmp_path)
    out = tmp_path / "image.png"
    code, _, err = run(capsys, str(scene), "--out", str(out), "--quiet")
    assert code == 0, err
    with Image.open(out) as image:
        assert image.format == "PNG"
        assert image.size == (8, 8)
        assert image.mode == "RGB"
        assert np.asarray(image).max() > 0


def test_default_output_is_the_scene_stem_in_the_working_directory(tmp_path, capsys):
    (tmp_path / "scenes").mkdir()
    scene = write_scene(tmp_path / "scenes", name="little-room.yaml")
    code, _, err = run(capsys, str(scene), "--quiet")
    assert code == 0, err
    assert os.listdir(".") == ["little-room.exr"]
    assert not (tmp_path / "scenes" / "little-room.exr").exists()
    rgb, meta = read_exr("little-room.exr")
    assert rgb.shape == (8, 8, 3) and meta["spp"] == 2


def test_width_height_spp_override_the_film(tmp_path, capsys):
    scene = write_scene(tmp_path)
    code, _, err = run(
        capsys, str(scene), "--width", "6", "--height", "4", "--spp", "3", "--out", "o.exr", "--quiet"
    )
    assert code == 0, err
    rgb, meta = read_exr("o.exr")
    assert rgb.shape == (4, 6, 3)
    assert meta["spp"] == 3
    assert "6x4, 3 spp" in err


def test_set_overrides_a_scene_key(tmp_path, capsys):
    scene = write_scene(tmp_path)
    code, _, err = run(capsys, str(scene), "--out", "grey.exr", "--quiet")
    assert code == 0, err
    code, _, err = run(capsys, str(scene), "--set", "materials.grey.reflectance=0", "--out", "black.exr", "--quiet")
    assert code == 0, err
    grey, _ = read_exr("grey.exr")
    black, _ = read_exr("black.exr")
    assert grey.max() > 0
    np.testing.assert_array_equal(black, 0.0)  # AO of a zero-albedo surface, no environment


def test_console_script_renders_the_cornell_box(tmp_path):
    """The installed entry point, as a user runs it; run again, it loads the compiled
    render pass the first run filed (jaxrt/xla/program_cache.py) without tracing,
    lowering or compiling it, and writes the same image."""
    script = Path(sys.executable).parent / "jaxrt"
    assert script.is_file(), f"no console script at {script}; is jaxrt installed (pip install -e .)?"
    cache = tmp_path / "cache"
    images = []
    for run_index in range(2):
        out = tmp_path / f"tmp{run_index}.png"
        # JAX_LOG_COMPILES makes JAX log each trace and compile as a warning.
        env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
        env.update(JAXRT_CACHE_DIR=str(cache), JAX_LOG_COMPILES="1" if run_index else "0")
        proc = subprocess.run(
            [str(script), "render", str(SCENES / "cornell-box.yaml"), "--width", "16", "--height", "16",
             "--spp", "1", "--out", str(out), "--quiet"],
            capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        assert "Traceback" not in proc.stdout + proc.stderr
        assert f"wrote {out}: 16x16, 1 spp" in proc.stderr
        with Image.open(out) as image:
            assert image.size == (16, 16)
            images.append(np.asarray(image))
        programs = sorted((cache / "jaxrt-programs").glob("*.pkl"))
        if run_index == 0:
            assert len(programs) == 1, sorted(p.name for p in cache.rglob("*"))
            filed = programs[0].stat().st_mtime_ns
        else:
            assert "Compiling" in proc.stderr, proc.stderr[-2000:]  # JAX logs (the small programs)
            assert "_refill_pass" not in proc.stderr, proc.stderr[-2000:]  # neither traced nor compiled
            assert [p.stat().st_mtime_ns for p in programs] == [filed]  # read, not rewritten
    assert images[0].max() > 0
    np.testing.assert_array_equal(images[1], images[0])


# --------------------------------------------------------------------------------------
# bad scenes


def test_unknown_top_level_key_suggests_the_closest(tmp_path, capsys):
    scene = write_scene(tmp_path, BASE + "shapez: []\n")
    assert_input_error(
        capsys, [str(scene)], str(scene), "shapez", "unknown key", "did you mean 'shapes'?", "allowed keys"
    )


def test_unknown_nested_key(tmp_path, capsys):
    scene = write_scene(tmp_path, BASE.replace("  fov: 40\n", "  fov: 40\n  fvo: 3\n"))
    assert_input_error(capsys, [str(scene)], str(scene), "camera.fvo", "unknown key", "did you mean 'fov'?")


def test_string_fov_is_a_type_error(tmp_path, capsys):
    scene = write_scene(tmp_path, BASE.replace("fov: 40", "fov: wide"))
    assert_input_error(capsys, [str(scene)], str(scene), "camera.fov", "expected a number", "'wide'")


def test_yaml_syntax_error_names_the_line(tmp_path, capsys):
    scene = write_scene(tmp_path, BASE.replace("fov: 40", "fov: 40: 41"))
    assert_input_error(capsys, [str(scene)], str(scene), "line 3", "YAML syntax error")


def test_missing_mesh_names_the_mesh_and_the_key(tmp_path, capsys):
    scene = mesh_scene(tmp_path, "meshes/missing.obj")
    assert_input_error(
        capsys, [str(scene)], str(scene), "shapes[0].file", str(tmp_path / "meshes" / "missing.obj"), "does not exist"
    )


@pytest.mark.parametrize(
    "name, content",
    [
        ("noise.obj", bytes(range(256)) * 8),  # binary garbage under a text extension
        ("words.obj", b"hello world\nthis is not a mesh\nf a b c\n"),
        ("truncated.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nend_header\n\x00"),
    ],
)
def test_unreadable_mesh_names_the_mesh_and_the_key(tmp_path, capsys, name, content):
    (tmp_path / name).write_bytes(content)
    scene = mesh_scene(tmp_path, name)
    assert_input_error(capsys, [str(scene)], str(scene), "shapes[0].file", str(tmp_path / name))


def test_mesh_with_nan_vertices(tmp_path, capsys):
    (tmp_path / "nan.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = mesh_scene(tmp_path, "nan.obj")
    assert_input_error(capsys, [str(scene)], str(scene), "shapes[0].file", str(tmp_path / "nan.obj"), "NaN", "1 vertex")


def test_mesh_whose_triangles_are_all_degenerate(tmp_path, capsys):
    # A collinear triangle and one with a repeated index.
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n")
    scene = mesh_scene(tmp_path, "flat.obj")
    assert_input_error(
        capsys, [str(scene)], str(scene), "shapes[0].file", str(tmp_path / "flat.obj"), "degenerate", "all 2"
    )


def test_empty_shape_list(tmp_path, capsys):
    scene = write_scene(tmp_path, BASE.replace("shapes:\n" + RECTANGLE, "shapes: []\n"))
    assert_input_error(capsys, [str(scene)], str(scene), "shapes", "no shapes", "at least one")


def test_scene_without_shapes_key(tmp_path, capsys):
    scene = write_scene(tmp_path, BASE.replace("shapes:\n" + RECTANGLE, ""))
    assert_input_error(capsys, [str(scene)], str(scene), "shapes", "missing required key 'shapes'")


def test_nonexistent_scene_file(tmp_path, capsys):
    missing = tmp_path / "nowhere.yaml"
    assert_input_error(capsys, [str(missing)], str(missing), "does not exist")


def test_unknown_material_name(tmp_path, capsys):
    scene = write_scene(tmp_path, BASE.replace("material: grey}", "material: gray}"))
    assert_input_error(
        capsys, [str(scene)], str(scene), "shapes[0].material", "unknown material 'gray'", "did you mean 'grey'?"
    )


# --------------------------------------------------------------------------------------
# bad options


def test_set_value_of_the_wrong_type(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert_input_error(capsys, [str(scene), "--set", "camera.fov=abc"], str(scene), "camera.fov", "expected a number")


def test_set_path_that_does_not_exist(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert_input_error(
        capsys, [str(scene), "--set", "shapes[3].material=grey"], str(scene), "shapes[3].material", "does not exist"
    )


def test_set_without_equals_sign(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert_usage_error(capsys, [str(scene), "--set", "camera.fov"], "--set", "expected KEY=VALUE", "'camera.fov'")


def test_set_value_that_is_not_yaml(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert_usage_error(capsys, [str(scene), "--set", "camera.fov=[1"], "--set", "camera.fov")


def test_unsupported_output_extension(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert_input_error(capsys, [str(scene), "--out", "image.bmp"], "--out", "'.bmp'", ".exr or .png")


def test_zero_spp_is_a_usage_error(tmp_path, capsys):
    scene = write_scene(tmp_path)
    assert_usage_error(capsys, [str(scene), "--spp", "0"], "--spp", "expected a positive integer, got 0")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_exposure_is_a_usage_error(tmp_path, capsys, value):
    scene = write_scene(tmp_path)
    assert_usage_error(capsys, [str(scene), f"--exposure={value}", "--out", "x.png"], "--exposure", "finite")


def test_unwritable_output_is_refused_before_rendering(tmp_path, capsys):
    # Checked before the scene is even read: a missing scene file is not reported.
    missing = str(tmp_path / "no-such-scene.yaml")
    (tmp_path / "folder.exr").mkdir()
    assert_input_error(capsys, [missing, "--out", str(tmp_path / "folder.exr")], "--out", "is a folder")
    assert_input_error(capsys, [missing, "--out", str(tmp_path / "nope" / "x.exr")], "--out", "does not exist")
    assert_input_error(capsys, [missing, "--out", "/proc/x.exr"], "--out", "cannot write to /proc")


def test_unknown_mitsuba_parameter_is_refused_with_a_suggestion(capsys):
    line = assert_input_error(capsys, [str(SCENES / "mitsuba" / "cornell-box.xml"), "--set", "$sp=4"],
                              "cornell-box.xml", "$sp is not used by this scene", "did you mean $spp?")
    assert "$res" in line  # the scene's parameters are listed


def test_xml_declared_latin_1_is_read_in_its_encoding(tmp_path):
    from jaxrt.scene.mitsuba_xml import parse_scene_xml

    text = ('<?xml version="1.0" encoding="iso-8859-1"?>\n<!-- caf\u00e9 -->\n'
            '<scene version="3.0.0"><shape type="sphere" id="caf\u00e9"/></scene>\n')
    (tmp_path / "latin.xml").write_bytes(text.encode("latin-1"))
    (obj,) = parse_scene_xml(tmp_path / "latin.xml")
    assert obj.id == "caf\u00e9"


@pytest.mark.parametrize("argv, fragment", [
    (["--seed", "1" * 23], "--seed"),
    (["--spp", "1" * 30], "--spp"),
    (["--width", "99999999999999999999"], "--width"),
])
def test_huge_counts_and_seeds_on_the_command_line_are_usage_errors(tmp_path, capsys, argv, fragment):
    assert_usage_error(capsys, [str(write_scene(tmp_path)), *argv], fragment, "expected")


@pytest.mark.parametrize("change, fragments", [
    ("integrator={type: path, rr_depth: 99999999999}", ("integrator.rr_depth", "in [1, 2147483647]")),
    ("film.width=99999999999999999999", ("film.width",)),
    ("film.spp=100000000000000000000000000000", ("film.spp",)),
    ("film={width: 100000, height: 100000}", ("film", "more than 2147483647 pixels")),
])
def test_huge_counts_in_a_scene_are_refused_in_one_line(tmp_path, capsys, change, fragments):
    assert_input_error(capsys, [str(write_scene(tmp_path)), "--set", change], *fragments)


def test_a_value_beyond_float32_is_refused_naming_the_key(tmp_path, capsys):
    scene = write_scene(tmp_path, BASE + "emitters: [{type: point, position: [0, 1, 0], intensity: 1.0e+300}]\n")
    assert_input_error(capsys, [str(scene)], "emitters[0].intensity", "float32")


def test_a_shape_that_collapses_in_float32_is_refused_naming_it(tmp_path, capsys):
    far = BASE.replace("  - {type: rectangle, material: grey}\n",
                       "  - {type: rectangle, material: grey}\n"
                       "  - {type: rectangle, material: grey, transform: [{scale: 0.23}, {translate: [1.0e+7, 0, 0]}]}\n")
    assert_input_error(capsys, [str(write_scene(tmp_path, far))], "shapes[1]", "collapse", "float32")


def test_a_film_larger_than_the_memory_is_refused_before_rendering(tmp_path, capsys, monkeypatch):
    """Issue 28 (item 7): 100000 x 100000 once failed in XLA's allocator with a
    traceback; the message gives the film's need against what the machine has."""
    import jaxrt
    from jaxrt.film import memory

    scene = write_scene(tmp_path)
    spec = jaxrt.load_scene(scene).spec.camera
    need = memory.film_bytes(spec)
    assert need == memory.FILM_COPIES * 4 * (3 + 3) * 8 * 8
    monkeypatch.setattr(memory, "available_bytes", lambda: need - 1)
    out = tmp_path / "big.exr"
    assert_input_error(capsys, [str(scene), "--out", str(out)], "scene.yaml: film: a 8 x 8 film needs about", "available")
    assert not out.exists()
    monkeypatch.setattr(memory, "available_bytes", lambda: need)
    assert run(capsys, str(scene), "--out", str(out), "--quiet")[0] == 0
