"""A standing campaign of malformed and extreme inputs, one table for every class of
input the command line reads: scene YAML, Mitsuba XML, IES files, environment maps,
command-line flags, experiment and fit configs, and numerical extremes.

Each :class:`Case` is a set of files written into an empty folder and a command
line run there in-process (:func:`jaxrt.cli.main`).  It holds when the command
exits with the expected status (2 for bad input) and prints exactly one line on
stderr that starts ``jaxrt: error:`` (``jaxrt render: error:`` for a usage error)
and contains every fragment (the file, the key
path or line, and a word of what was expected), with nothing on stdout, no
traceback and no image left behind.  ``tests/test_robustness.py`` runs the table;
``experiments/robustness.py`` reports the pass rate per class.  No case compiles a
render: each is refused before, so the whole table runs in seconds.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import re
import traceback
from pathlib import Path

__all__ = ["Case", "CASES", "Outcome", "run_case"]

REPO = Path(__file__).resolve().parent.parent.parent
IES_FILE = REPO / "scenes" / "lights" / "ies" / "arnoldusd_bega_50804K3.ies"
HDR_FILE = REPO / "scenes" / "lights" / "env" / "hilly_terrain_01_1k.hdr"

SCENE = """\
camera:
  fov: 40
  look_at: {origin: [0, 0, 3], target: [0, 0, 0], up: [0, 1, 0]}
film: {width: 8, height: 8, spp: 2}
integrator: {type: path, max_depth: 3}
materials:
  grey: {type: diffuse, reflectance: 0.5}
shapes:
  - {type: rectangle, material: grey}
"""

XML = """\
<?xml version="1.0" encoding="utf-8"?>
<scene version="3.0.0">
    <default name="spp" value="4"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
    </sensor>
    <shape type="rectangle"><bsdf type="diffuse"/></shape>
</scene>
"""

IES = """\
IESNA:LM-63-2002
[TEST] robustness
TILT=NONE
1 1000 1 3 1 1 2 0.1 0.1 0.0
1.0 1.0 100
0 45 90
0
100 80 20
"""

EXPERIMENT = """\
name: bad
scene: scene.yaml
spp: [1, 2]
repetitions: 1
reference: {spp: 4}
strategies:
  - {name: power, mis: power}
  - {name: balance, mis: balance}
"""

FIT = """\
name: bad
scene: scene.yaml
target: target.exr
spp: 2
parameters:
  emitters[0].intensity: {init: 2.0}
"""


@dataclasses.dataclass(frozen=True)
class Case:
    """One hostile input: `files` (name -> text or bytes) written into an empty
    folder, `argv` run there, and the `fragments` its one error line must hold."""

    cls: str
    name: str
    argv: tuple[str, ...]
    fragments: tuple[str, ...]
    files: tuple[tuple[str, str | bytes], ...] = ()
    code: int = 2


@dataclasses.dataclass(frozen=True)
class Outcome:
    case: Case
    code: int | None
    stdout: str
    stderr: str
    problems: tuple[str, ...]

    @property
    def held(self) -> bool:
        return not self.problems


def _scene(text: str = SCENE, *, cls: str, name: str, fragments, argv=(), extra=(), code=2, out="o.exr"):
    files = (("scene.yaml", text), *extra)
    return Case(cls, name, ("render", "scene.yaml", "--out", out, "--quiet", *argv), tuple(fragments), files, code)


def _replace(old: str, new: str, text: str = SCENE) -> str:
    assert old in text, old
    return text.replace(old, new)


def _with_emitter(emitter: str) -> str:
    return SCENE + f"emitters:\n  - {emitter}\n"


def _yaml_cases() -> list[Case]:
    c = "scene YAML"
    S = lambda name, text, *fragments, **kw: _scene(text, cls=c, name=name, fragments=fragments, **kw)  # noqa: E731
    return [
        S("unknown top-level key", SCENE + "lights: []\n", "scene.yaml", "lights", "unknown key"),
        S("string fov", _replace("fov: 40", "fov: wide"), "scene.yaml", "camera.fov", "expected a number"),
        S("YAML syntax error", _replace("fov: 40", "fov: [40"), "scene.yaml", "line"),
        S("tab indentation", _replace("  fov: 40", "\tfov: 40"), "scene.yaml", "line"),
        S("top level a list", "- camera\n- shapes\n", "scene.yaml", "mapping"),
        S("empty file", "", "scene.yaml", "mapping"),
        S("missing camera", _replace("camera:\n  fov: 40\n  look_at: {origin: [0, 0, 3], target: [0, 0, 0], up: [0, 1, 0]}\n", ""),
          "scene.yaml", "camera", "missing"),
        S("no shapes", _replace("shapes:\n  - {type: rectangle, material: grey}\n", "shapes: []\n"), "scene.yaml", "shapes"),
        S("unknown material", _replace("material: grey}", "material: gold}"), "scene.yaml", "shapes[0].material", "grey"),
        S("unknown shape type", _replace("type: rectangle", "type: torus"), "scene.yaml", "shapes[0].type", "torus"),
        S("negative sphere radius", _replace("{type: rectangle, material: grey}", "{type: sphere, radius: -1, material: grey}"),
          "scene.yaml", "shapes[0].radius"),
        S("reflectance above 1", _replace("reflectance: 0.5", "reflectance: 1.5"), "scene.yaml", "materials.grey.reflectance"),
        S("reflectance of 2 components", _replace("reflectance: 0.5", "reflectance: [0.5, 0.5]"),
          "scene.yaml", "materials.grey.reflectance"),
        S("NaN reflectance", _replace("reflectance: 0.5", "reflectance: .nan"), "scene.yaml", "materials.grey.reflectance"),
        S("unknown integrator", _replace("type: path, max_depth: 3", "type: bdpt"), "scene.yaml", "integrator.type", "bdpt"),
        S("max_depth 0", _replace("max_depth: 3", "max_depth: 0"), "scene.yaml", "integrator.max_depth"),
        S("rr_p above 1", _replace("max_depth: 3", "max_depth: 3, rr: fixed, rr_p: 1.5"), "scene.yaml", "integrator.rr_p"),
        S("negative mis_beta", _replace("max_depth: 3", "max_depth: 3, mis_beta: -2"), "scene.yaml", "integrator.mis_beta"),
        S("a key of another integrator", _replace("max_depth: 3", "max_depth: 3, distance: 2"),
          "scene.yaml", "integrator.distance", "for type 'path'"),
        S("rotation about a zero axis", _replace("material: grey}", "material: grey, transform: [{rotate: {axis: [0, 0, 0], angle: 30}}]}"),
          "scene.yaml", "shapes[0].transform[0].rotate"),
        S("scale by zero", _replace("material: grey}", "material: grey, transform: [{scale: 0}]}"),
          "scene.yaml", "shapes[0].transform"),
        S("duplicate shape names", _replace("  - {type: rectangle, material: grey}\n",
                                            "  - {name: a, type: rectangle, material: grey}\n  - {name: a, type: cube, material: grey}\n"),
          "scene.yaml", "shapes[1].name", "already used"),
        S("two environments", SCENE + "emitters:\n  - {type: constant, radiance: 1}\n  - {type: constant, radiance: 2}\n",
          "scene.yaml", "emitters[1]", "at most one environment"),
        S("spot inner above outer", _with_emitter("{type: spot, position: [0, 1, 2], direction: [0, 0, -1], intensity: 1, "
                                                  "inner_angle: 40, outer_angle: 20}"), "scene.yaml", "emitters[0]"),
        S("point light without a position", _with_emitter("{type: point, intensity: 1}"), "scene.yaml", "emitters[0].position"),
        S("negative area radiance", _replace("material: grey}", "material: grey, emitter: {type: area, radiance: -1}}"),
          "scene.yaml", "shapes[0].emitter.radiance"),
        S("missing mesh", _replace("{type: rectangle, material: grey}", "{type: mesh, file: nope.obj, material: grey}"),
          "scene.yaml", "shapes[0].file", "nope.obj", "does not exist"),
        S("junk PLY mesh", _replace("{type: rectangle, material: grey}", "{type: mesh, file: junk.ply, material: grey}"),
          "scene.yaml", "shapes[0].file", "junk.ply", extra=(("junk.ply", b"\x00garbage\xff" * 20),)),
        S("OBJ face index past the vertices", _replace("{type: rectangle, material: grey}", "{type: mesh, file: bad.obj, material: grey}"),
          "scene.yaml", "shapes[0].file", "bad.obj", "line 4", extra=(("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n"),)),
        S("OBJ with NaN vertices", _replace("{type: rectangle, material: grey}", "{type: mesh, file: nan.obj, material: grey}"),
          "scene.yaml", "shapes[0].file", "nan.obj", extra=(("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"),)),
        S("missing texture", _replace("reflectance: 0.5", "reflectance: {texture: nope.png}"),
          "scene.yaml", "materials.grey.reflectance", "nope.png"),
        S("splat filter too wide", _replace("spp: 2}", "spp: 2, filter: gaussian, filter_method: splat, filter_stddev: 1000}"),
          "scene.yaml", "film.filter_stddev", "at most 4"),
        S("stddev with the box filter", _replace("spp: 2}", "spp: 2, filter_stddev: 1}"), "scene.yaml", "film.filter_stddev"),
        S("camera looking along its up vector", _replace("up: [0, 1, 0]", "up: [0, 0, 1]"), "scene.yaml", "camera"),
        S("camera origin at its target", _replace("origin: [0, 0, 3]", "origin: [0, 0, 0]"), "scene.yaml", "camera"),
    ]


def _xml(text: str) -> tuple[tuple[str, str | bytes], ...]:
    return (("scene.xml", text),)


def _xml_cases() -> list[Case]:
    c = "Mitsuba XML"

    def X(name, text, *fragments, argv=()):
        return Case(c, name, ("render", "scene.xml", "--out", "o.exr", "--quiet", *argv), fragments, _xml(text))

    return [
        X("not well-formed", XML.replace("</scene>", ""), "scene.xml", "line"),
        X("unknown shape plugin", XML.replace('shape type="rectangle"', 'shape type="teapot"'), "scene.xml", "teapot"),
        X("unknown BSDF plugin", XML.replace('bsdf type="diffuse"', 'bsdf type="hair"'), "scene.xml", "hair"),
        X("unsupported integrator", XML.replace('integrator type="path"', 'integrator type="volpath"'), "scene.xml", "volpath"),
        X("float that is not a number", XML.replace('value="40"', 'value="forty"'), "scene.xml", "fov"),
        X("parameter without a default", XML.replace('<default name="spp" value="4"/>', ""), "scene.xml", "$spp"),
        X("unused parameter on the command line", XML, "$nosuch", argv=("--set", "$nosuch=3")),
        X("reference to an unknown id", XML.replace('<bsdf type="diffuse"/>', '<ref id="nothing"/>'), "scene.xml", "nothing"),
        X("huge resolution", XML.replace('name="width" value="8"', 'name="width" value="99999999999999999999"'),
          "scene.xml", "width"),
        X("undeclared binary junk", "\x00\x01<scene>", "scene.xml"),
    ]


def _ies_case(name: str, text: str | bytes, *fragments) -> Case:
    scene = _with_emitter("{type: point, position: [0, 1, 2], intensity: 1, ies: lamp.ies}")
    return _scene(scene, cls="IES file", name=name, fragments=("lamp.ies", *fragments), extra=(("lamp.ies", text),))


def _ies_cases() -> list[Case]:
    return [
        _scene(_with_emitter("{type: point, position: [0, 1, 2], intensity: 1, ies: nope.ies}"),
               cls="IES file", name="missing file", fragments=("nope.ies", "emitters[0].ies")),
        _ies_case("empty file", "", "line"),
        _ies_case("no TILT line", IES.replace("TILT=NONE\n", ""), "TILT"),
        _ies_case("truncated candela values", IES.replace("100 80 20\n", "100 80\n"), "line"),
        _ies_case("a word among the numbers", IES.replace("100 80 20", "100 eighty 20"), "line"),
        _ies_case("vertical angles decreasing", IES.replace("0 45 90", "0 90 45"), "line", "vertical"),
        _ies_case("more vertical angles than declared", IES.replace("0 45 90\n", "0 45 90 120\n"), "line"),
        _ies_case("negative candela", IES.replace("100 80 20", "100 -80 20"), "line"),
        _ies_case("unknown photometric type", IES.replace("1 1 2 0.1", "1 7 2 0.1"), "line", "photometric"),
        _ies_case("multiplier of 1e300", IES.replace("1 1000 1 3", "1 1000 1e300 3"), "line"),
        _ies_case("binary junk", b"\x89PNG\x00\x00\xff\xfe", ""),
    ]


def _env_case(name: str, data: str | bytes, filename: str, *fragments) -> Case:
    scene = _with_emitter(f"{{type: envmap, file: {filename}}}")
    return _scene(scene, cls="environment map", name=name, fragments=(filename, *fragments),
                  extra=(() if data is None else ((filename, data),)))


def _env_cases() -> list[Case]:
    hdr = HDR_FILE.read_bytes()
    header_end = hdr.index(b"\n\n") + 2
    return [
        _env_case("missing file", None, "nope.hdr", "emitters[0].file"),
        _env_case("junk .hdr", b"\x00garbage\xff" * 20, "junk.hdr", "emitters[0].file"),
        _env_case("truncated .hdr pixels", hdr[: header_end + 5000], "cut.hdr", "emitters[0].file"),
        _env_case("header only", hdr[:header_end], "head.hdr", "emitters[0].file"),
        _env_case("resolution line of junk", hdr[:header_end] + b"-Y lots +X many\n", "res.hdr", "emitters[0].file"),
        _env_case("unsupported extension", b"P6 1 1 255\n\x00\x00\x00", "sky.ppm", "emitters[0].file"),
        _env_case("junk .exr", b"\x76\x2f\x31\x01garbage" * 10, "junk.exr", "emitters[0].file"),
        _scene(_with_emitter("{type: skybox, folder: nowhere}"), cls="environment map", name="missing cube-map folder",
               fragments=("nowhere", "emitters[0].folder")),
        _scene(_with_emitter("{type: envmap, file: " + str(HDR_FILE) + ", scale: -1}"), cls="environment map",
               name="negative scale", fragments=("emitters[0].scale",)),
    ]


def _cli_cases() -> list[Case]:
    c = "command-line flags"

    def R(name, argv, *fragments, code=2, scene=SCENE, usage=False):
        return Case(c, name, ("render", "scene.yaml", *argv), fragments, (("scene.yaml", scene),), code)

    return [
        R("--spp 0", ("--spp", "0", "--quiet"), "--spp"),
        R("--spp -1", ("--spp", "-1", "--quiet"), "--spp"),
        R("--spp abc", ("--spp", "abc", "--quiet"), "--spp"),
        R("--spp 1e29", ("--spp", "1e29", "--quiet"), "--spp"),
        R("--width 0", ("--width", "0", "--quiet"), "--width"),
        R("--seed of 23 digits", ("--seed", "1" * 23, "--quiet"), "--seed"),
        R("--exposure nan", ("--exposure", "nan", "--quiet"), "--exposure"),
        R("--exposure inf", ("--exposure", "inf", "--quiet"), "--exposure"),
        R("--gamma 0", ("--gamma", "0", "--quiet"), "--gamma"),
        R("--transfer unknown", ("--transfer", "log", "--quiet"), "--transfer"),
        R("--out .jpg", ("--out", "o.jpg", "--quiet"), "--out", ".jpg"),
        R("--out a folder", ("--out", ".", "--quiet"), "--out", "folder"),
        R("--out in a missing folder", ("--out", "nowhere/o.exr", "--quiet"), "--out", "does not exist"),
        R("--out under /proc", ("--out", "/proc/x.exr", "--quiet"), "--out", "/proc"),
        R("--set without =", ("--set", "film.spp", "--quiet"), "--set", "KEY=VALUE"),
        R("--set unparsable value", ("--set", "film.spp=[", "--quiet"), "--set", "film.spp"),
        R("--set missing list item", ("--set", "shapes[5].material=grey", "--quiet"), "scene.yaml", "shapes[5].material"),
        R("--set null of nothing", ("--set", "film.nosuch=null", "--quiet"), "scene.yaml", "film.nosuch", "remove"),
        R("--set a wrong type", ("--set", "film.spp=many", "--quiet"), "scene.yaml", "film.spp"),
        R("unknown flag", ("--spppp", "3", "--quiet"), "--spppp"),
        Case(c, "scene file missing", ("render", "nope.yaml", "--quiet"), ("nope.yaml", "does not exist")),
        Case(c, "scene of an unknown format", ("render", "scene.txt", "--quiet"), ("scene.txt",), (("scene.txt", SCENE),)),
        Case(c, "unknown command", ("paint", "scene.yaml"), ("paint",)),
    ]


def _experiment_cases() -> list[Case]:
    c = "experiment config"

    def E(name, text, *fragments, argv=()):
        files = (("scene.yaml", SCENE), ("exp.yaml", text))
        return Case(c, name, ("experiment", "exp.yaml", *argv, "--out", "results", "--quiet"), fragments, files)

    return [
        Case(c, "config missing", ("experiment", "nope.yaml", "--quiet"), ("nope.yaml",)),
        E("unknown key", EXPERIMENT + "colour: red\n", "exp.yaml", "colour"),
        E("spp 0", EXPERIMENT.replace("spp: [1, 2]", "spp: [0, 2]"), "exp.yaml", "spp"),
        E("no strategies", EXPERIMENT.split("strategies:")[0] + "strategies: []\n", "exp.yaml", "strategies"),
        E("unknown MIS mode", EXPERIMENT.replace("mis: balance", "mis: optimal-ish"), "exp.yaml", "strategies[1].mis"),
        E("two strategies of one name", EXPERIMENT.replace("name: balance", "name: power"), "exp.yaml", "strategies[1].name"),
        E("scene missing", EXPERIMENT.replace("scene: scene.yaml", "scene: nope.yaml"), "nope.yaml"),
        E("repetitions 0", EXPERIMENT.replace("repetitions: 1", "repetitions: 0"), "exp.yaml", "repetitions"),
        E("a scene key the scene refuses", EXPERIMENT, "film.width", argv=("film.width=-4",)),
        E("override of an unknown key", EXPERIMENT, "nosuch", argv=("nosuch=3",)),
        E("YAML syntax error", EXPERIMENT.replace("spp: [1, 2]", "spp: [1, 2"), "exp.yaml", "line"),
    ]


def _fit_cases() -> list[Case]:
    c = "fit config"
    scene = _with_emitter("{type: point, position: [0, 1, 2], intensity: 1}")
    target_exr = _tiny_exr()

    def F(name, text, *fragments, target=True):
        files = [("scene.yaml", scene), ("fit.yaml", text)]
        if target:
            files.append(("target.exr", target_exr))
        return Case(c, name, ("fit", "fit.yaml", "--out", "results", "--quiet"), fragments, tuple(files))

    return [
        Case(c, "config missing", ("fit", "nope.yaml", "--quiet"), ("nope.yaml",)),
        F("unknown parameter", FIT.replace("emitters[0].intensity", "emitters[0].colour"), "fit.yaml", "emitters[0].colour"),
        F("target missing", FIT, "target.exr", target=False),
        F("unknown solver", FIT + "solver: simulated-annealing\n", "fit.yaml", "solver"),
        F("max_steps negative", FIT + "max_steps: -3\n", "fit.yaml", "max_steps"),
        F("init of the wrong shape", FIT.replace("{init: 2.0}", "{init: [1, 2]}"), "fit.yaml", "emitters[0].intensity"),
        F("no parameters", FIT.split("parameters:")[0] + "parameters: {}\n", "fit.yaml", "parameters"),
        F("unknown key", FIT + "colour: red\n", "fit.yaml", "colour"),
    ]


def _extreme_cases() -> list[Case]:
    c = "numerical extremes"
    S = lambda name, text, *fragments, **kw: _scene(text, cls=c, name=name, fragments=fragments, **kw)  # noqa: E731
    return [
        S("radiance 1e300", _replace("material: grey}", "material: grey, emitter: {type: area, radiance: 1e300}}"),
          "scene.yaml", "shapes[0].emitter.radiance"),
        S("point intensity 1e39", _with_emitter("{type: point, position: [0, 1, 2], intensity: 1e39}"),
          "scene.yaml", "emitters[0].intensity"),
        S("rr_depth 99999999999", _replace("max_depth: 3", "max_depth: 3, rr_depth: 99999999999"),
          "scene.yaml", "integrator.rr_depth"),
        S("width 99999999999999999999", _replace("width: 8", "width: 99999999999999999999"), "scene.yaml", "film.width"),
        S("spp 1e29 in the file", _replace("spp: 2", "spp: 100000000000000000000000000000"), "scene.yaml", "film.spp"),
        S("film of 1e10 pixels", _replace("width: 8, height: 8", "width: 100000, height: 100000"), "scene.yaml", "film"),
        S("fov 0", _replace("fov: 40", "fov: 0"), "scene.yaml", "camera.fov"),
        S("fov 180", _replace("fov: 40", "fov: 180"), "scene.yaml", "camera.fov"),
        S("a light collapsed 1e7 from the origin", _replace(
            "material: grey}", "material: grey, emitter: {type: area, radiance: 1}, "
            "transform: [{scale: 0.2}, {translate: [10000000, 0, 0]}]}"), "scene.yaml", "shapes[0]", "float32"),
        S("translation of 1e39", _replace("material: grey}", "material: grey, transform: [{translate: [1e39, 0, 0]}]}"),
          "scene.yaml", "shapes[0].transform"),
        S("IES profile scaled to a flux of 1e300 lm", _with_emitter(
            f"{{type: point, position: [0, 1, 2], intensity: 1, ies: {IES_FILE}, ies_flux: 1e300}}"),
          "scene.yaml", "emitters[0].ies_flux"),
        S("IES profile scaled to a flux of 1e30 lm", _with_emitter(
            f"{{type: point, position: [0, 1, 2], intensity: 1e10, ies: {IES_FILE}, ies_flux: 1e30}}"),
          "scene.yaml", "emitters[0]", "float32"),
    ]


def _tiny_exr() -> bytes:
    """A valid 8 x 8 EXR, as the fit configs' target."""
    import tempfile

    import numpy as np

    from jaxrt.image_io import write_exr

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "t.exr"
        write_exr(path, np.full((8, 8, 3), 0.25, np.float32))
        return path.read_bytes()


def _all_cases() -> list[Case]:
    return (_yaml_cases() + _xml_cases() + _ies_cases() + _env_cases() + _cli_cases() + _experiment_cases()
            + _fit_cases() + _extreme_cases())  # fmt: skip


CASES: list[Case] = _all_cases()


def run_case(case: Case, folder: Path) -> Outcome:
    """Write the case's files into the empty `folder`, run its command there, and
    say what, if anything, broke the promise (see the module docstring)."""
    from jaxrt.cli import main

    for name, data in case.files:
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, bytes):
            path.write_bytes(data)
        else:
            path.write_text(data)
    before = set(os.listdir(folder))
    cwd = os.getcwd()
    out, err = io.StringIO(), io.StringIO()
    code = None
    os.chdir(folder)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(case.argv))
            except SystemExit as e:
                code = e.code
            except BaseException:  # noqa: BLE001 - an escaping exception is the defect measured
                traceback.print_exc()
    finally:
        os.chdir(cwd)
    stdout, stderr = out.getvalue(), err.getvalue()
    problems = []
    if "Traceback" in stdout + stderr:
        problems.append("traceback")
    if code != case.code:
        problems.append(f"exit status {code}, expected {case.code}")
    lines = stderr.strip().splitlines()
    if len(lines) != 1:
        problems.append(f"{len(lines)} lines on stderr")
    elif not re.match(r"jaxrt( \w+)?: error: ", lines[0]):
        problems.append("the line does not start with 'jaxrt[ COMMAND]: error: '")
    for fragment in case.fragments:
        if fragment not in stderr:
            problems.append(f"{fragment!r} not named")
    if stdout:
        problems.append("output on stdout")
    left = set(os.listdir(folder)) - before
    if left:
        problems.append(f"left behind: {sorted(left)}")
    return Outcome(case, code, stdout, stderr, tuple(problems))
