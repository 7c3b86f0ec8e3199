"""Property-based tests (hypothesis) of the three host-side parsers of user files: the
scene loader (a mapping or a YAML file), IES LM-63 photometry and Radiance RGBE.

Bad input must give the parser's own error (`SceneError` / `JaxrtInputError`), in one
line, naming the file and the key path or line; never another exception and never a
silently wrong value.  Valid input must read back as written.  Every test runs a fixed,
derandomised set of examples (no example database), so CI sees the same cases each run.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from jaxrt.errors import JaxrtInputError, SceneError
from jaxrt.image_io import read_hdr, write_hdr
from jaxrt.lights.ies import parse_ies
from jaxrt.limits import FLOAT32_MAX, MAX_INT32
from jaxrt.scene import SceneDescription, load_description

# numpy's overflow and invalid-value warnings would print a second line before the
# error (or beside a value that went wrong): they fail the test.
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

IES_FILE = Path(__file__).resolve().parents[1] / "scenes" / "lights" / "ies" / "mdl_example_modules.ies"


def _settings(examples: int):
    return settings(
        max_examples=examples,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """One folder for the whole module: hypothesis reruns a test body many times, and
    a function-scoped tmp_path would be shared by all of those runs anyway."""
    return tmp_path_factory.mktemp("parser-properties")


def _assert_one_line(err: Exception) -> str:
    text = str(err)
    assert text and text.splitlines() == [text], repr(text)
    return text


# --------------------------------------------------------------------------------------
# values that break parsers

_FLOATS = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300, 3.5e38, FLOAT32_MAX, -FLOAT32_MAX, 5e-324, 1e-45]
_INTS = [0, -1, 1, 2, 3, 7, 2**31 - 1, 2**31, -(2**31), 2**63, 10**30, 10**400, -(10**400)]
_STRINGS = [
    "", " ", "nan", "inf", "-inf", "1e400", "1e-4", "0x10", "yes", "thirty", "a\nb", "a\rb", "x\u2028y",
    "grey", "Au", "bk7", "gaussian", "path", "disc", "ngon", "area", "[1, 2, 3]", "\u00fcmlaut", "\x00",
]
_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.sampled_from(_INTS),
    st.floats(),
    st.sampled_from(_FLOATS),
    st.text(max_size=12),
    st.sampled_from(_STRINGS),
)
_keys = st.one_of(
    st.text(max_size=8), st.sampled_from(["type", "x", "a\nb", "file", "radiance"]), st.integers(-2, 2), st.none()
)
# Valid transform lists with extreme factors: each number is in range, their product
# need not be.
_extreme = st.sampled_from([0.5, 2.0, -1.0, 1e-30, 1e-200, 1e30, 1e200, 3e38, -3e38])
_transforms = st.lists(
    st.one_of(
        st.builds(lambda s: {"scale": s}, _extreme),
        st.builds(lambda t: {"translate": t}, st.lists(_extreme, min_size=3, max_size=3)),
        st.builds(
            lambda a, d: {"rotate": {"axis": a, "angle": d}}, st.lists(_extreme, min_size=3, max_size=3), _extreme
        ),
        st.builds(lambda m: {"matrix": m + [0, 0, 0, 1]}, st.lists(_extreme, min_size=12, max_size=12)),
    ),
    min_size=1,
    max_size=3,
)
junk = st.recursive(
    _scalars,
    lambda inner: st.one_of(
        _transforms,
        st.lists(inner, max_size=4),
        st.lists(st.one_of(st.floats(), st.integers(), st.sampled_from(_FLOATS)), min_size=3, max_size=3),
        st.lists(st.floats(-10, 10), min_size=16, max_size=16),
        st.dictionaries(_keys, inner, max_size=3),
    ),
    max_leaves=8,
)


# --------------------------------------------------------------------------------------
# scene loader


def _base_scene() -> dict:
    """A small valid scene that reaches every section parser but reads no mesh or
    image file (one IES profile from scenes/lights)."""
    return {
        "camera": {
            "type": "thinlens",
            "fov": 40,
            "fov_axis": "x",
            "near_clip": 0.01,
            "far_clip": 100.0,
            "look_at": {"origin": [0, 0, 5], "target": [0, 0, 0], "up": [0, 1, 0]},
            "aperture_radius": 0.1,
            "focus_distance": 5.0,
            "aperture": {"type": "ngon", "blades": 6, "rotation": 10.0},
        },
        "film": {"width": 16, "height": 12, "spp": 4, "filter": "gaussian", "filter_stddev": 0.5, "filter_method": "splat"},
        "integrator": {
            "type": "path", "max_depth": 4, "mis": "power", "mis_beta": 2.0, "rr": "mitsuba", "rr_p": 0.5,
            "rr_depth": 3, "light_selection": "power", "env_sampling": "auto",
        },
        "materials": {
            "grey": {"type": "diffuse", "reflectance": [0.5, 0.5, 0.5], "two_sided": True},
            "gold": {"type": "conductor", "material": "Au", "roughness": 0.1, "distribution": "ggx"},
            "metal": {"type": "conductor", "eta": [0.2, 0.9, 1.1], "k": 3.0, "specular_reflectance": 1.0},
            "glass": {"type": "dielectric", "int_ior": "bk7", "ext_ior": 1.0},
            "plastic": {"type": "plastic", "reflectance": 0.3, "int_ior": 1.5, "roughness": 0.2, "model": "jaxrt"},
        },
        "shapes": [
            {
                "type": "rectangle",
                "material": "grey",
                "transform": [{"scale": [2, 2, 1]}, {"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"translate": [0, -1, 0]}],
            },
            {"type": "sphere", "name": "ball", "material": "gold", "center": [0, 0, 0], "radius": 0.5, "subdivisions": 1},
            {"type": "sphere", "material": "glass", "analytic": True, "radius": 0.3, "transform": [{"translate": [1, 0, 0]}]},
            {"type": "disk", "material": "plastic", "segments": 8, "transform": [{"matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 2, 0, 0, 0, 1]}]},
            {
                "type": "cube",
                "material": {"type": "diffuse", "reflectance": 0.2},
                "flip_normals": False,
                "emitter": {"type": "area", "radiance": [1, 1, 1], "two_sided": False},
                "transform": [{"scale": 0.1}, {"translate": [0, 1.5, 0]}],
            },
            {"type": "sphere", "material": "metal", "radius": 0.2, "subdivisions": 0, "analytic": False},
        ],
        "emitters": [
            {"type": "point", "position": [0, 2, 0], "intensity": 10},
            {"type": "point", "position": [0, 2, 1], "intensity": 1, "ies": str(IES_FILE), "direction": [0, -1, 0], "ies_rotation": 15, "ies_flux": 100},
            {"type": "spot", "position": [0, 2, 0], "direction": [0, -1, 0], "intensity": [5, 5, 5], "inner_angle": 20, "outer_angle": 30, "falloff": "smoothstep"},
            {"type": "directional", "direction": [0, -1, 0], "irradiance": 1},
            {"type": "constant", "radiance": 0.1},
        ],
    }  # fmt: skip


def _paths(node, prefix=()):
    """Every key path inside `node` as a tuple of keys and list indices, root first."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _key_text(path) -> str:
    out = ""
    for tok in path:
        out += f"[{tok}]" if isinstance(tok, int) else (f".{tok}" if out else str(tok))
    return out


BASE_PATHS = [p for p in _paths(_base_scene()) if p]


def _node(scene, path):
    for tok in path:
        scene = scene[tok]
    return scene


@st.composite
def mutations(draw):
    """One edit of the base scene: ("replace", path, value), ("delete", path) or
    ("add", path, unknown key, value) on a mapping."""
    path = draw(st.sampled_from(BASE_PATHS))
    op = draw(st.sampled_from(["replace", "replace", "tweak", "delete", "add"]))
    if op == "tweak":  # a value of the right shape, of any magnitude
        old = _node(_base_scene(), path)
        if path[-1] == "transform":
            return ("replace", path, draw(_transforms))
        if isinstance(old, list) and all(isinstance(x, (int, float)) for x in old):
            return ("replace", path, draw(st.lists(_extreme, min_size=len(old), max_size=len(old))))
        if isinstance(old, (int, float)) and not isinstance(old, bool):
            return ("replace", path, draw(st.one_of(_extreme, st.integers(-(2**40), 2**40))))
        op = "replace"
    if op == "replace":
        return ("replace", path, draw(junk))
    if op == "delete":
        return ("delete", path)
    name = "zz_" + draw(st.text(st.characters(whitelist_categories=("Ll", "Nd")), max_size=6))
    return ("add", path, name, draw(junk))


def _apply(scene: dict, mutation) -> bool:
    """Apply `mutation` in place; False if its path no longer exists (an earlier edit
    removed or replaced it)."""
    op, path = mutation[0], mutation[1]
    try:
        parent, node = _node(scene, path[:-1]), _node(scene, path)
    except (KeyError, IndexError, TypeError):
        return False
    if op == "replace":
        parent[path[-1]] = mutation[2]
    elif op == "delete":
        del parent[path[-1]]
    elif isinstance(node, dict):
        node[mutation[2]] = mutation[3]
    else:
        return False
    return True


def _key_resolves(scene: dict, key: str) -> bool:
    """The key names a place in `scene`: an existing key path, or a key missing
    directly under an existing one (``missing required key``)."""
    existing = {_key_text(p) for p in _paths(scene)}
    if key in existing:
        return True
    return any(
        key.startswith(f"{p}.") and not re.search(r"[.\[]", key[len(p) + 1 :])
        for p in existing
        if p
    ) or not re.search(r"[.\[]", key)


def _assert_scene_error(err: SceneError, scene: dict, file: str | None = None) -> None:
    text = _assert_one_line(err)
    assert err.key or err.file, text
    if file is not None:
        assert err.file == file and text.startswith(f"{file}: "), text
    if err.key is not None and not err.key.startswith("line "):
        # (A key with a line break in it is shown escaped.)
        assert f"{err.key}: " in text or not err.key.isprintable(), text
        assert _key_resolves(scene, err.key), (err.key, text)


def _numbers(value):
    """The numeric arrays inside a description value (dicts, tuples, arrays, scalars)."""
    if isinstance(value, dict):
        for v in value.values():
            yield from _numbers(v)
    elif isinstance(value, (tuple, list)):
        for v in value:
            yield from _numbers(v)
    elif isinstance(value, (np.ndarray, float, int, np.number)) and not isinstance(value, bool):
        yield np.asarray(value, np.float64)


def _assert_values_fit_float32(desc: SceneDescription) -> None:
    """A loaded scene holds no number the device's float32 would make infinite or NaN
    (only the camera's far clip and the AO distance may be infinite, by design)."""
    camera = {f.name: getattr(desc.camera, f.name) for f in dataclasses.fields(desc.camera) if f.name != "far_clip"}
    parts = [camera, desc.film.filter_stddev, {k: v for k, v in desc.integrator.params.items() if k != "distance"}]
    for m in desc.meshes:
        parts += [m.vertices, m.normals, m.uvs, m.sphere, m.disk, None if m.emitter is None else m.emitter.params]
    parts += [e.params for e in desc.emitters] + [m.params for m in desc.materials.values()]
    for a in _numbers(parts):
        assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= FLOAT32_MAX), a


# The bugs this test found, kept as fixed examples (the random search need not meet
# them again): an unhashable emitter type, integers past float64 and past Python's
# 4300-digit repr, line breaks in keys, transforms that leave float32's range, a
# direction too short to normalise.
@_settings(400)
@given(st.lists(mutations(), min_size=1, max_size=3))
@example(edits=[("replace", ("shapes", 4, "emitter", "type"), [])])
@example(edits=[("replace", ("camera", "fov"), 10**400)])
@example(edits=[("replace", ("film", "spp"), 10**5000)])
@example(edits=[("replace", ("camera", "type"), 10**5000)])
@example(edits=[("replace", ("camera", "look_at"), {"a\rb": 1})])
@example(edits=[("replace", ("shapes", 0, "transform"), [{"scale": 1e30}, {"scale": 1e30}])])
@example(edits=[("replace", ("shapes", 0, "transform"), [{"scale": 3e38}] * 3)])
@example(edits=[("replace", ("shapes", 1, "center"), [3e38, 0, 0]), ("replace", ("shapes", 1, "radius"), 3e38)])
@example(edits=[("replace", ("emitters", 3, "direction", 1), 1e-200)])  # its length underflowed to 0
def test_scene_mutations_load_or_raise_a_located_scene_error(edits):
    scene = _base_scene()
    applied = [_apply(scene, e) for e in edits]
    assume(any(applied))
    try:
        desc = load_description(scene)
    except SceneError as err:
        _assert_scene_error(err, scene)
        return
    _assert_values_fit_float32(desc)
    # Every mapping is strict: an unknown key anywhere is refused (under `materials`
    # it names a new material).
    added = [p for p in _paths(scene) if p[:-1] != ("materials",) and str(p[-1] if p else "").startswith("zz_")]
    assert not added, added


_OPTIONAL_KEYS = (
    "fov", "fov_axis", "near_clip", "far_clip", "spp", "rr_p", "mis", "two_sided", "roughness", "subdivisions",
    "name", "flip_normals", "falloff", "ies_rotation", "transform", "emitters", "integrator", "film",
)  # fmt: skip
_OPTIONAL = [p for p in BASE_PATHS if p[-1] in _OPTIONAL_KEYS]


@_settings(60)
@given(st.sampled_from(_OPTIONAL))
def test_deleting_an_optional_key_still_loads(path):
    scene = _base_scene()
    assert _apply(scene, ("delete", path))
    load_description(scene)


# YAML plain scalars that PyYAML reads as something odd (a date, a huge integer, an
# infinite float, a tag it refuses) or that break the document's structure.
_YAML_TOKENS = [
    "2001-13-01", "2001-02-30", "2001-12-14t21:59:43.10-99:00", "1" * 5000, "0x" + "f" * 5000, "!!int abc",
    "!!float abc", "!!binary abc", "!!python/object:os.system", "1.0e+400", "-.inf", ".nan", "0x1F", "0o17",
    "1:30", "~", "[", "{a: 1", "'unterminated", "&a 1", "*undefined", "? [1, 2]", "- 1", "yes", "\t", "a: b: c",
    "\x00", "\ufeff", "\x85", "!!timestamp 2001-01-01", "!!set {a}", "!!omap [a: 1]", "<<: {}",
]  # fmt: skip


@_settings(250)
@given(
    st.sampled_from([p for p in _paths(_base_scene()) if not isinstance(_node(_base_scene(), p), (dict, list))]),
    st.one_of(st.sampled_from(_YAML_TOKENS), st.text(st.characters(blacklist_categories=("Cs",)), max_size=10)),
    st.one_of(st.none(), st.tuples(st.integers(0, 10**6), st.integers(0, 255))),
)
@example(path=("camera", "fov"), token="2001-13-01", byte_edit=None)  # PyYAML's ValueError for an impossible date
@example(path=("camera", "fov"), token="!!int abc", byte_edit=None)
@example(path=("film", "spp"), token="1" * 5000, byte_edit=None)  # past Python's 4300-digit int parsing
def test_yaml_scene_files_load_or_raise_a_located_scene_error(workdir, path, token, byte_edit):
    scene = _base_scene()
    _apply(scene, ("replace", path, "SENTINELXYZ"))
    data = yaml.safe_dump(scene, sort_keys=False).replace("SENTINELXYZ", token).encode("utf-8")
    if byte_edit is not None:
        at = byte_edit[0] % len(data)
        data = data[:at] + bytes([byte_edit[1]]) + data[at + 1 :]
    file = workdir / "scene.yaml"
    file.write_bytes(data)
    try:
        load_description(file)
    except SceneError as err:
        text = _assert_one_line(err)
        assert err.file == str(file) and text.startswith(f"{file}: "), text
        if err.key is not None and err.key.startswith("line "):
            assert re.fullmatch(r"line \d+, column \d+", err.key), err.key


_finite_positive = st.floats(min_value=1e-30, max_value=FLOAT32_MAX, allow_subnormal=False)


@_settings(120)
@given(
    st.integers(1, 8192),
    st.integers(1, 8192),
    st.integers(1, MAX_INT32),
    st.floats(0.0, 180.0, exclude_min=True, exclude_max=True),
    st.integers(1, 1024),
    st.floats(0.0, 1.0, exclude_min=True),
    st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3),
    _finite_positive,
    st.integers(3, 64),
    st.lists(st.floats(-1e30, 1e30), min_size=3, max_size=3),
    st.booleans(),
)
def test_values_in_their_documented_ranges_load_as_given(
    workdir, width, height, spp, fov, max_depth, rr_p, reflectance, radius, blades, position, via_yaml
):
    assume(width * height <= MAX_INT32)
    scene = _base_scene()
    scene["film"].update(width=width, height=height, spp=spp)
    scene["camera"]["fov"] = fov
    scene["camera"]["aperture"]["blades"] = blades
    scene["integrator"].update(max_depth=max_depth, rr_p=rr_p)
    scene["materials"]["grey"]["reflectance"] = reflectance
    scene["shapes"][5]["radius"] = radius
    scene["emitters"][0]["position"] = position
    if via_yaml:
        file = workdir / "ranges.yaml"
        file.write_text(yaml.safe_dump(scene, sort_keys=False))
        desc = load_description(file)
    else:
        desc = load_description(scene)
    assert (desc.film.width, desc.film.height, desc.film.spp) == (width, height, spp)
    assert desc.camera.fov == fov and desc.camera.blades == blades
    assert desc.integrator.params["max_depth"] == max_depth and desc.integrator.params["rr_p"] == rr_p
    assert desc.materials["grey"].params["reflectance"].tolist() == reflectance
    assert desc.emitters[0].params["position"].tolist() == position
    sphere = desc.meshes[5]
    distance = np.linalg.norm(sphere.vertices - np.asarray(sphere.sphere[0]), axis=1)
    np.testing.assert_allclose(distance, radius, rtol=1e-12)


_OVERRIDE_KEYS = [
    "film.spp", "camera.fov", "shapes[1].radius", "emitters[0].intensity", "shapes[9].material",
    "materials.grey.reflectance[0]", "film.spp.x", "camera[0]", "a..b", "integrator.type",
]  # fmt: skip


@_settings(150)
@given(st.sampled_from(_OVERRIDE_KEYS), junk)
@example(key="integrator.type", value=[])  # was a TypeError (unhashable) before validation
def test_overrides_load_or_raise_a_located_scene_error(key, value):
    scene = _base_scene()
    try:
        load_description(scene, overrides={key: value})
    except SceneError as err:
        text = _assert_one_line(err)
        assert err.key, text


# --------------------------------------------------------------------------------------
# IES LM-63

_IES_SYMMETRIES = ("rotational", "quadrant", "bilateral", "bilateral-90", "full")


def _angle_grid(draw, lo: int, hi: int, count: int, *, ends: bool) -> list[float]:
    """`count` increasing angles in tenths of a degree within [lo, hi] degrees; with
    `ends`, the first is lo and the last hi."""
    if ends:
        inner = draw(st.lists(st.integers(10 * lo + 1, 10 * hi - 1), min_size=count - 2, max_size=count - 2, unique=True))
        tenths = [10 * lo] + sorted(inner) + [10 * hi]
    else:
        tenths = sorted(draw(st.lists(st.integers(10 * lo, 10 * hi), min_size=count, max_size=count, unique=True)))
    return [t / 10 for t in tenths]


def _format(draw, x: float) -> str:
    style = draw(st.sampled_from(["repr", "g", "e", "E", "f3", "plus"]))
    text = {"repr": repr(float(x)), "g": f"{x:g}", "e": f"{x:e}", "E": f"{x:E}", "f3": f"{x:.3f}", "plus": f"+{x!r}"}[style]
    return text if math.copysign(1.0, x) > 0 or style != "plus" else repr(float(x))


_IES_VERSIONS = {"IESNA:LM-63-2002": "LM-63-2002", "IESNA:LM-63-1995": "LM-63-1995", "IESNA91": "LM-63-1991"}


@st.composite
def ies_files(draw):
    """(LM-63 text, what the parser should read from it)."""
    symmetry = draw(st.sampled_from(_IES_SYMMETRIES))
    n_v = draw(st.integers(1, 10))
    vertical = _angle_grid(draw, 0, 180, n_v, ends=False)
    if symmetry == "rotational":
        horizontal = [draw(st.integers(0, 3600)) / 10]
    elif symmetry == "quadrant":
        horizontal = _angle_grid(draw, 0, 90, draw(st.integers(2, 6)), ends=True)
    elif symmetry == "bilateral":
        horizontal = _angle_grid(draw, 0, 180, draw(st.integers(2, 6)), ends=True)
    elif symmetry == "bilateral-90":
        horizontal = _angle_grid(draw, 90, 270, draw(st.integers(2, 6)), ends=True)
    else:
        last = draw(st.integers(1801, 3600)) / 10
        horizontal = [0.0] + _angle_grid(draw, 1, math.floor(last) - 1, draw(st.integers(0, 4)), ends=False) + [last]
    n_h = len(horizontal)
    values = draw(st.lists(st.floats(0.0, 1e6), min_size=n_v * n_h, max_size=n_v * n_h))
    lamps = draw(st.integers(1, 4))
    lumens = draw(st.sampled_from([-1.0, 1000.0, 2.5e3]))
    multiplier = draw(st.sampled_from([1.0, 0.5, 2.0, 1e-3]))
    units = draw(st.sampled_from([1, 2]))
    sizes = draw(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3))
    ballast, watts = draw(st.floats(0.1, 2.0)), draw(st.floats(0.0, 500.0))

    header = draw(st.sampled_from([*_IES_VERSIONS, "free text of a 1986 file"]))
    keyword = draw(st.text(st.characters(whitelist_categories=("Lu", "Ll", "Nd", "Zs")), max_size=20)).strip()
    numbers = [str(lamps), _format(draw, lumens), _format(draw, multiplier), str(n_v), str(n_h), "1", str(units)]
    numbers += [_format(draw, s) for s in sizes] + [_format(draw, ballast), "1", _format(draw, watts)]
    numbers += [_format(draw, a) for a in vertical + horizontal] + [_format(draw, v) for v in values]
    separators = draw(st.lists(st.sampled_from([" ", "  ", "\t", "\n", " \n"]), min_size=len(numbers), max_size=len(numbers)))
    eol = draw(st.sampled_from(["\n", "\r\n"]))
    body = "".join(tok + sep for tok, sep in zip(numbers, separators))
    text = eol.join([header, f"[TEST] {keyword}", "[MANUFAC] jaxrt", "TILT=NONE", body.replace("\n", eol)])
    tokens = numbers
    expected = {
        "lamps": lamps,
        "lumens_per_lamp": float(tokens[1]),
        "multiplier": float(tokens[2]),
        "units_type": units,
        "sizes": [float(t) for t in tokens[7:10]],
        "ballast_factor": float(tokens[10]),
        "watts": float(tokens[12]),
        "vertical": [float(t) for t in tokens[13 : 13 + n_v]],
        "horizontal": [float(t) for t in tokens[13 + n_v : 13 + n_v + n_h]],
        "candela": np.array([float(t) for t in tokens[13 + n_v + n_h :]]).reshape(n_h, n_v) * float(tokens[2]),
        "symmetry": symmetry.split("-")[0],
        "keyword": keyword,
        "version": _IES_VERSIONS.get(header, "LM-63-1986"),
    }
    return text, expected


def _assert_ies_error(err: JaxrtInputError, file: Path, text: str) -> None:
    message = _assert_one_line(err)
    assert err.file == str(file) and message.startswith(f"{file}: line "), message
    line = int(re.fullmatch(r"line (\d+)", err.key).group(1))
    n_lines = len(text.replace("\r\n", "\n").replace("\r", "\n").split("\n"))
    assert 1 <= line <= n_lines, (line, n_lines, message)


@_settings(150)
@given(ies_files())
def test_ies_files_parse_to_the_values_written(workdir, case):
    text, expected = case
    file = workdir / "valid.ies"
    file.write_bytes(text.encode("utf-8"))
    p = parse_ies(file)
    assert (p.lamps, p.lumens_per_lamp, p.multiplier, p.units_type) == (
        expected["lamps"], expected["lumens_per_lamp"], expected["multiplier"], expected["units_type"]
    )
    assert [p.width, p.length, p.height] == expected["sizes"]
    assert (p.ballast_factor, p.watts) == (expected["ballast_factor"], expected["watts"])
    assert p.vertical.tolist() == expected["vertical"] and p.horizontal.tolist() == expected["horizontal"]
    np.testing.assert_array_equal(p.candela, expected["candela"])
    assert p.symmetry == expected["symmetry"] and p.version == expected["version"]
    assert p.keywords["TEST"] == expected["keyword"] and p.keywords["MANUFAC"] == "jaxrt"
    h, _ = p.expanded()
    assert h[0] == 0.0 and h[-1] == 360.0 and np.all(np.diff(h) > 0)


def test_bilateral_90_270_file_without_a_180_plane_expands_over_0_to_360(workdir):
    # Mirrored about the 90-270 plane, C and 180 - C see the same intensity: C = 0 is
    # C = 180, halfway between the measured 90 and 270 planes.
    file = workdir / "bilateral-90.ies"
    file.write_text("IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 2 2 1 2 0 0 0 1 1 10\n0 90\n90 270\n10 20 30 40\n")
    h, cd = parse_ies(file).expanded()
    assert h[0] == 0.0 and h[-1] == 360.0 and np.all(np.diff(h) > 0)
    np.testing.assert_allclose(cd[0], [20.0, 30.0])
    # The lookup is linear in C between rows: mirror-symmetric, C and 180 - C alike.
    c = np.array([10.0, 45.0, 80.0, 100.0, 135.0, 170.0, 300.0])
    for k in range(cd.shape[1]):
        np.testing.assert_allclose(np.interp(c, h, cd[:, k]), np.interp(np.mod(180.0 - c, 360.0), h, cd[:, k]))


_IES_JUNK = [
    "nan", "NaN", "inf", "-inf", "1e999", "-1e999", "1e309", "abc", "1.2.3", "--1", "0x10", "1e", "-5", "1.5", "0",
    "1e300", "-0", "\u00e9", "TILT=NONE",
]  # fmt: skip
_IES_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")  # what LM-63 files spell numbers as
_word = st.text(st.characters(blacklist_categories=("Cs", "Zs", "Cc", "Zl", "Zp")), min_size=1, max_size=6)


@st.composite
def ies_corruptions(draw):
    """(corrupted text, True if it must be refused)."""
    text, expected = draw(ies_files())
    head, tilt, body = text.partition("TILT=NONE")
    tokens = body.split()
    kind = draw(st.sampled_from(["truncate", "replace", "count", "insert", "delete", "nonfinite"]))
    if kind == "truncate":
        at = draw(st.integers(0, len(text) - 1))
        cut = text[:at]
        # Refused unless the cut only dropped trailing blanks or the end of the last number.
        intact = cut.partition("TILT=NONE")[2].split() if "TILT=NONE" in cut else []
        whole = len(intact) == len(tokens) and tokens[-1].startswith(intact[-1]) and intact[:-1] == tokens[:-1]
        return cut, not whole
    i = draw(st.integers(0, len(tokens) - 1))
    if kind == "replace":
        tokens[i] = draw(st.one_of(st.sampled_from(_IES_JUNK), _word))
        must = not _IES_NUMBER.fullmatch(tokens[i]) or not math.isfinite(float(tokens[i]))
    elif kind == "nonfinite":
        tokens[i] = draw(st.sampled_from(["1e999", "-1e999", "1e309", "nan", "inf"]))
        must = True
    elif kind == "count":
        i = draw(st.sampled_from([3, 4]))  # nV or nH
        tokens[i] = str(draw(st.integers(0, 40).filter(lambda n: n != int(tokens[i]))))
        must = True
    elif kind == "insert":
        tokens.insert(i, draw(st.sampled_from(["0", "1", "90", "1e3"])))
        must = False
    else:
        del tokens[i]
        must = False
    return head + tilt + "\n" + "\n".join(" ".join(tokens[k : k + 7]) for k in range(0, len(tokens), 7)), must


_IES_HEAD = "IESNA:LM-63-2002\nTILT=NONE\n"


@_settings(400)
@given(ies_corruptions())
@example(case=(_IES_HEAD + "1 -1 1 1e999 1 1 2 0 0 0 1 1 10\n0\n0\n100\n", True))  # was an OverflowError
@example(case=(_IES_HEAD + "1 1e999 1 1 1 1 2 0 0 0 1 1 10\n0\n0\n100\n", True))  # was read as inf lumens
def test_corrupt_ies_files_raise_a_one_line_error_naming_the_line(workdir, case):
    text, must_fail = case
    file = workdir / "corrupt.ies"
    file.write_bytes(text.encode("utf-8"))
    try:
        p = parse_ies(file)
    except JaxrtInputError as err:
        _assert_ies_error(err, file, text)
        return
    assert not must_fail, text
    for a in (p.vertical, p.horizontal, p.candela):
        assert np.all(np.isfinite(a))
    for x in (p.lumens_per_lamp, p.multiplier, p.watts, p.ballast_factor, p.width, p.length, p.height):
        assert math.isfinite(x)


# --------------------------------------------------------------------------------------
# Radiance RGBE


@st.composite
def hdr_images(draw):
    """(H, W, 3) float64 images, built from a seed: a few exponents' worth of range,
    zeros, runs along x (to reach the RLE coder's runs and 128-byte literals), and the
    odd negative or NaN value (written as 0)."""
    height, width = draw(st.integers(1, 5)), draw(st.sampled_from([1, 3, 7, 8, 9, 40, 130, 300]))
    lo = draw(st.integers(-110, 100))
    span = draw(st.integers(0, 20))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    rgb = rng.uniform(0.0, 1.0, (height, width, 3)) * np.exp2(rng.integers(lo, lo + span + 1, (height, width, 1)))
    if draw(st.booleans()):  # runs
        run = draw(st.integers(2, 200))
        rgb = np.repeat(rgb[:, ::run], run, axis=1)[:, :width]
    special = rng.uniform(size=rgb.shape[:2])
    rgb[special < 0.05] = 0.0
    if draw(st.booleans()):
        rgb[(special > 0.05) & (special < 0.08), 0] = -1.0
        rgb[(special > 0.08) & (special < 0.1), 1] = np.nan
    return rgb


@_settings(120)
@given(hdr_images(), st.booleans(), st.booleans())
def test_hdr_round_trip_is_within_rgbe_precision(workdir, rgb, rle, bin_centre):
    file = workdir / "round-trip.hdr"
    write_hdr(file, rgb, rle=rle)
    back = read_hdr(file, bin_centre=bin_centre)
    assert back.shape == rgb.shape and back.dtype == np.float32
    want = np.nan_to_num(np.maximum(rgb, 0.0), nan=0.0)
    peak = want.max(axis=-1, keepdims=True)
    error = back - want
    # A pixel's exponent is its largest channel's: every channel is quantised in steps
    # of at most 2^-7 of that channel (floor), and read at the bin centre, within 2^-8.
    step = peak * (2.0**-8 if bin_centre else 2.0**-7) * (1 + 1e-6)
    assert np.all(np.abs(error) <= step), float(np.max(np.abs(error) / np.maximum(peak, 1e-300)))
    if not bin_centre:
        assert np.all(error <= peak * 1e-6)
    if not rle or rgb.shape[1] < 8:
        # A flat file is the pixels' RGBE bytes after the header: decode them here.
        data = file.read_bytes()
        rgbe = np.frombuffer(data[len(data) - rgb.size // 3 * 4 :], np.uint8).reshape(*rgb.shape[:2], 4)
        e = rgbe[..., 3:].astype(np.int64)
        mine = np.where(e > 0, (rgbe[..., :3] + (0.5 if bin_centre else 0.0)) * np.exp2(e - 136.0), 0.0)
        np.testing.assert_array_equal(back, mine.astype(np.float32))


@st.composite
def hdr_corruptions(draw):
    """(image, RLE or flat, extra header lines, 1-3 byte edits (what, where, bytes))."""
    rgb = draw(hdr_images())
    rle = draw(st.booleans())
    header = draw(st.sampled_from(["", "EXPOSURE=2\n", "COLORCORR=1 0.5 2\n", "GAMMA=1\n"]))
    edit = st.tuples(
        st.sampled_from(["truncate", "set", "insert", "delete", "header"]), st.integers(0, 2**20), st.binary(min_size=1, max_size=6)
    )
    return rgb, rle, header, draw(st.lists(edit, min_size=1, max_size=3))


def _write_valid_hdr(file: Path, rgb, rle: bool, header: str) -> bytes:
    write_hdr(file, rgb, rle=rle)
    data = file.read_bytes()
    return data.replace(b"FORMAT=", header.encode() + b"FORMAT=", 1)


@_settings(400)
@given(hdr_corruptions())
def test_corrupt_hdr_files_read_or_raise_a_one_line_error(workdir, case):
    rgb, rle, header, edits = case
    file = workdir / "corrupt.hdr"
    data = _write_valid_hdr(file, rgb, rle, header)
    header_end = data.index(b"\n\n") + 2
    for op, at, junk_bytes in edits:
        at %= len(data) + 1
        if op == "truncate":
            data = data[: min(at, len(data) - 1)]
        elif op == "set":
            data = data[:at] + junk_bytes + data[at + len(junk_bytes) :]
        elif op == "insert":
            data = data[:at] + junk_bytes + data[at:]
        elif op == "delete":
            data = data[:at] + data[at + len(junk_bytes) :]
        else:  # a byte of the text header or the resolution line
            at %= header_end + 12
            data = data[:at] + junk_bytes[:1] + data[at + 1 :]
    file.write_bytes(data)
    only_truncated = all(op == "truncate" for op, _, _ in edits)
    try:
        back = read_hdr(file)
    except JaxrtInputError as err:
        message = _assert_one_line(err)
        assert err.file == str(file) and message.startswith(f"{file}: "), message
        return
    assert not only_truncated, "a truncated file was read"
    assert back.ndim == 3 and back.shape[2] == 3 and back.dtype == np.float32
    assert np.all(np.isfinite(back)) and np.all(back >= 0)


@_settings(150)
@given(
    st.one_of(st.floats(), st.sampled_from([1e-300, 1e-40, 1e-38, 5e-324, 1e300, 0.0, -1.0])),
    st.lists(st.one_of(st.floats(), st.sampled_from([1e-300, 1e-40])), min_size=1, max_size=4),
    st.integers(100, 127),
)
@example(exposure=1e-300, colorcorr=[1.0, 1.0, 1.0], exponent=120)  # was read as infinite pixels
def test_hdr_exposure_and_colorcorr_never_give_infinite_pixels(workdir, exposure, colorcorr, exponent):
    file = workdir / "exposure.hdr"
    rgb = np.full((2, 9, 3), 0.75 * 2.0**exponent)
    header = f"EXPOSURE={exposure!r}\nCOLORCORR={' '.join(map(repr, colorcorr))}\n"
    file.write_bytes(_write_valid_hdr(file, rgb, True, header))
    try:
        back = read_hdr(file)
    except JaxrtInputError as err:
        message = _assert_one_line(err)
        assert err.file == str(file), message
        return
    divisor = exposure * np.asarray(colorcorr, np.float64)
    assert np.all(np.isfinite(back)) and np.all(back >= 0)
    # (Within RGBE's precision, or float32's where the values are subnormal.)
    np.testing.assert_allclose(back, np.broadcast_to(rgb / divisor, back.shape), rtol=2**-8, atol=1e-44)
