"""Load a YAML scene file (or an already-parsed dict) into a :class:`SceneDescription`.

The format is documented in ``docs/scene-format.md``.  Validation is strict: every
problem raises :class:`~jaxrt.errors.SceneError` with the scene file and the key path
of the offending value (``shapes[2].transform[1].rotate.angle``), saying what was
expected and what was found.  Recoverable mesh problems (degenerate triangles, broken
vertex normals) are dropped with a :func:`warnings.warn` naming the file and count.
"""

from __future__ import annotations

import copy
import difflib
import math
import numbers
import re
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from jaxrt import transform as tf
from jaxrt.errors import JaxrtInputError, SceneError
from jaxrt.scene import shapes as sh
from jaxrt.scene.description import (
    CameraDesc,
    EmitterDesc,
    FilmDesc,
    IntegratorDesc,
    MaterialDesc,
    MeshDesc,
    SceneDescription,
    TextureDesc,
)

__all__ = ["load_description", "CONDUCTORS", "IOR_NAMES"]

# Approximate RGB fits of measured complex IORs (eta, k), as tabulated by Tungsten's
# ComplexIorData (fitted from the same spectral data Mitsuba ships). To be replaced by
# Mitsuba's spectral tables when the Mitsuba importer lands. "none" is Mitsuba's
# 100 % reflecting mirror.
CONDUCTORS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "none": ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)),
    "Au": ((0.1431, 0.3750, 1.4425), (3.9832, 2.3857, 1.6032)),
    "Ag": ((0.1553, 0.1167, 0.1384), (4.8283, 3.1222, 2.1470)),
    "Cu": ((0.2004, 0.9240, 1.1022), (3.9129, 2.4528, 2.1422)),
    "Al": ((1.6575, 0.8804, 0.5212), (9.2239, 6.2695, 4.8370)),
    "Cr": ((4.3697, 2.9167, 1.6547), (5.2064, 4.2314, 3.7549)),
}

# Mitsuba 3's named IORs (include/mitsuba/render/ior.h, ~589 nm), plus "glass" = 1.5.
IOR_NAMES: dict[str, float] = {
    "vacuum": 1.0, "helium": 1.000036, "hydrogen": 1.000132, "air": 1.000277,
    "carbon dioxide": 1.00045, "water": 1.3330, "acetone": 1.36, "ethanol": 1.361,
    "carbon tetrachloride": 1.461, "glycerol": 1.4729, "benzene": 1.501,
    "silicone oil": 1.52045, "bromine": 1.661, "water ice": 1.31, "fused quartz": 1.458,
    "pyrex": 1.470, "acrylic glass": 1.49, "polypropylene": 1.49, "bk7": 1.5046,
    "sodium chloride": 1.544, "amber": 1.55, "pet": 1.5750, "diamond": 2.419,
    "glass": 1.5,
}  # fmt: skip

TOP_KEYS = ("camera", "film", "integrator", "materials", "shapes", "emitters")
CAMERA_KEYS = ("type", "fov", "fov_axis", "near_clip", "transform", "look_at")
THINLENS_KEYS = ("aperture_radius", "focus_distance", "aperture")
TRANSFORM_OPS = ("translate", "rotate", "scale", "look_at", "matrix")
MATERIAL_KEYS = {
    "diffuse": ("type", "reflectance", "two_sided"),
    "conductor": ("type", "material", "eta", "k", "roughness", "specular_reflectance", "two_sided"),
    "dielectric": ("type", "int_ior", "ext_ior", "roughness", "two_sided"),
    "plastic": ("type", "reflectance", "int_ior", "ext_ior", "roughness", "two_sided"),
}
SHAPE_KEYS = ("type", "name", "material", "transform", "flip_normals", "emitter")
SHAPE_EXTRA_KEYS = {
    "mesh": ("file",),
    "rectangle": (),
    "cube": (),
    "sphere": ("center", "radius", "subdivisions"),
}
EMITTER_KEYS = {
    "point": ("type", "position", "intensity"),
    "directional": ("type", "direction", "irradiance"),
    "constant": ("type", "radiance"),
}
MAX_SPHERE_SUBDIVISIONS = 8


# --------------------------------------------------------------------------------------
# YAML


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys instead of silently keeping the last."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode) or key_node.tag.endswith(":merge"):
                    continue
                key = self.construct_object(key_node)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping",
                        node.start_mark,
                        f"found duplicate key {key!r}",
                        key_node.start_mark,
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _parse_yaml(text: str, file: str) -> Any:
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = None if mark is None else f"line {mark.line + 1}, column {mark.column + 1}"
        context, started = getattr(e, "context", None), getattr(e, "context_mark", None)
        if context and started is not None and (mark is None or started.line != mark.line):
            context = f"{context} (started at line {started.line + 1})"
        parts = [context, getattr(e, "problem", None)]
        what = "; ".join(p for p in parts if p) or str(e)
        raise SceneError(
            f"YAML syntax error: {' '.join(what.split())}", file=file, key=where
        ) from e


# --------------------------------------------------------------------------------------
# typed readers: each takes the raw value and its key path and returns a checked value


class _Ctx:
    def __init__(self, file: str | None, base_dir: Path):
        self.file = file
        self.base_dir = base_dir
        self.textures: dict[Path, TextureDesc] = {}
        self.meshes: dict[Path, sh.MeshArrays] = {}

    def error(self, key: str, message: str) -> SceneError:
        return SceneError(message, file=self.file, key=key or None)


def _join(key: str, sub: str) -> str:
    return f"{key}.{sub}" if key else sub


def _describe(v: Any) -> str:
    if v is None:
        return "null (an empty value)"
    if isinstance(v, (bool, np.bool_)):
        return f"a boolean ({'true' if v else 'false'})"
    if isinstance(v, str):
        return repr(v if len(v) <= 40 else v[:37] + "...")
    if isinstance(v, numbers.Number):
        return repr(v.item() if isinstance(v, np.generic) else v)
    if isinstance(v, Mapping):
        return (
            f"a mapping with keys {', '.join(map(str, list(v)[:6]))}" if v else "an empty mapping"
        )
    if isinstance(v, (list, tuple, np.ndarray)):
        text = repr(list(v) if not isinstance(v, np.ndarray) else v.tolist())
        return text if len(text) <= 60 else f"a list of {len(v)} items"
    return f"a {type(v).__name__}"


def _suggest(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _mapping(
    ctx: _Ctx,
    v: Any,
    key: str,
    allowed: Sequence[str],
    required: Sequence[str] = (),
    hint: str = "",
) -> Mapping:
    if not isinstance(v, Mapping):
        raise ctx.error(
            key, f"expected a mapping with keys from {', '.join(allowed)}, got {_describe(v)}"
        )
    for k in v:
        if not isinstance(k, str):
            raise ctx.error(key, f"keys must be strings, got {_describe(k)}")
        if k not in allowed:
            raise ctx.error(
                _join(key, k),
                f"unknown key '{k}'{_suggest(k, allowed)}; "
                f"allowed keys: {', '.join(allowed)}{hint}",
            )
    for k in required:
        if k not in v:
            raise ctx.error(_join(key, k), f"missing required key '{k}'")
    return v


def _number(
    ctx: _Ctx,
    v: Any,
    key: str,
    *,
    lo: float | None = None,
    lo_open: bool = False,
    hi: float | None = None,
    hi_open: bool = False,
    allow_inf: bool = False,
) -> float:
    if isinstance(v, (bool, np.bool_)):
        raise ctx.error(
            key,
            f"expected a number, got {_describe(v)}; YAML reads unquoted yes/no/on/off/true/false "
            "as booleans",
        )
    x = None
    if isinstance(v, numbers.Real):
        x = float(v)
    elif isinstance(v, str):
        # PyYAML (YAML 1.1) reads 1e-4 and inf as strings; accept numeric spellings.
        try:
            x = float(v.strip())
        except ValueError:
            x = None
    if x is None:
        raise ctx.error(key, f"expected a number, got {_describe(v)}")
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise ctx.error(key, f"expected a finite number, got {x}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise ctx.error(key, f"expected a number {'>' if lo_open else '>='} {lo:g}, got {x:g}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        raise ctx.error(key, f"expected a number {'<' if hi_open else '<='} {hi:g}, got {x:g}")
    return x


def _int(ctx: _Ctx, v: Any, key: str, *, lo: int, hi: int | None = None) -> int:
    what = (
        "a positive integer"
        if lo == 1 and hi is None
        else (f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]")
    )
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
        extra = "; YAML reads unquoted yes/no/on/off as booleans" if isinstance(v, bool) else ""
        raise ctx.error(key, f"expected {what}, got {_describe(v)}{extra}")
    if v < lo or (hi is not None and v > hi):
        raise ctx.error(key, f"expected {what}, got {int(v)}")
    return int(v)


def _bool(ctx: _Ctx, v: Any, key: str) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise ctx.error(key, f"expected true or false, got {_describe(v)}")
    return bool(v)


def _choice(ctx: _Ctx, v: Any, key: str, choices: Sequence[str]) -> str:
    if not isinstance(v, str) or v not in choices:
        shown = _describe(v)
        raise ctx.error(
            key, f"expected one of {', '.join(choices)}, got {shown}{_suggest(v, choices)}"
        )
    return v


def _list(ctx: _Ctx, v: Any, key: str, what: str) -> list:
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if not isinstance(v, (list, tuple)):
        raise ctx.error(key, f"expected {what}, got {_describe(v)}")
    return list(v)


def _vec3(ctx: _Ctx, v: Any, key: str, *, nonzero: bool = False) -> np.ndarray:
    items = _list(ctx, v, key, "a list of 3 numbers")
    if len(items) != 3:
        raise ctx.error(key, f"expected a list of 3 numbers, got {_describe(v)}")
    out = np.array([_number(ctx, x, f"{key}[{j}]") for j, x in enumerate(items)])
    if nonzero and not np.any(out):
        raise ctx.error(key, "expected a non-zero vector, got [0, 0, 0]")
    return out


def _rgb(ctx: _Ctx, v: Any, key: str) -> np.ndarray:
    """A scalar (grey) or a list of 3 non-negative finite numbers."""
    if isinstance(v, (numbers.Real, str)) and not isinstance(v, (bool, np.bool_)):
        return np.full(3, _number(ctx, v, key, lo=0.0))
    if isinstance(v, (bool, np.bool_)):
        _number(ctx, v, key)  # raises with the boolean hint
    items = _list(ctx, v, key, "an RGB value (a number or a list of 3 numbers)")
    if len(items) != 3:
        raise ctx.error(
            key, f"expected an RGB value (a number or a list of 3 numbers), got {_describe(v)}"
        )
    return np.array([_number(ctx, x, f"{key}[{j}]", lo=0.0) for j, x in enumerate(items)])


def _path(ctx: _Ctx, v: Any, key: str) -> Path:
    if not isinstance(v, str) or not v.strip():
        raise ctx.error(key, f"expected a file path (a string), got {_describe(v)}")
    p = Path(v).expanduser()
    return p if p.is_absolute() else ctx.base_dir / p


# --------------------------------------------------------------------------------------
# transforms


def _transform(ctx: _Ctx, v: Any, key: str) -> np.ndarray:
    """A list of single-key operations; each later one left-multiplies."""
    ops = _list(ctx, v, key, "a list of operations such as [{translate: [x, y, z]}]")
    matrices = []
    for i, op in enumerate(ops):
        op_key = f"{key}[{i}]"
        if not isinstance(op, Mapping) or len(op) != 1:
            raise ctx.error(
                op_key,
                f"expected a mapping with exactly one of {', '.join(TRANSFORM_OPS)}, "
                f"got {_describe(op)}",
            )
        ((name, arg),) = op.items()
        name_key = _join(op_key, str(name))
        if name not in TRANSFORM_OPS:
            raise ctx.error(
                name_key,
                f"unknown transform operation '{name}'{_suggest(name, TRANSFORM_OPS)}; "
                f"allowed: {', '.join(TRANSFORM_OPS)}",
            )
        matrices.append(_transform_op(ctx, name, arg, name_key))
    return tf.compose(matrices)


def _transform_op(ctx: _Ctx, name: str, arg: Any, key: str) -> np.ndarray:
    try:
        return _transform_op_unchecked(ctx, name, arg, key)
    except JaxrtInputError:
        raise
    except ValueError as e:  # degenerate input caught by jaxrt.transform
        raise ctx.error(key, str(e)) from e


def _transform_op_unchecked(ctx: _Ctx, name: str, arg: Any, key: str) -> np.ndarray:
    if name == "translate":
        return tf.translate(_vec3(ctx, arg, key))
    if name == "rotate":
        arg = _mapping(ctx, arg, key, ("axis", "angle"), ("axis", "angle"))
        axis = _vec3(ctx, arg["axis"], _join(key, "axis"), nonzero=True)
        return tf.rotate(axis, _number(ctx, arg["angle"], _join(key, "angle")))
    if name == "scale":
        if isinstance(arg, (list, tuple, np.ndarray)):
            s = _vec3(ctx, arg, key)
        else:
            s = np.full(3, _number(ctx, arg, key))
        if not np.all(s):
            raise ctx.error(key, f"scale factors must be non-zero, got {s.tolist()}")
        return tf.scale(s)
    if name == "look_at":
        arg = _mapping(ctx, arg, key, ("origin", "target", "up"), ("origin", "target", "up"))
        return tf.look_at(*(_vec3(ctx, arg[k], _join(key, k)) for k in ("origin", "target", "up")))
    # matrix: 16 numbers row-major, or 4 rows of 4
    rows = _list(ctx, arg, key, "16 numbers (row-major) or 4 lists of 4 numbers")
    if len(rows) == 4 and all(isinstance(r, (list, tuple, np.ndarray)) for r in rows):
        values = []
        for r, row in enumerate(rows):
            row = _list(ctx, row, f"{key}[{r}]", "a list of 4 numbers")
            if len(row) != 4:
                raise ctx.error(
                    f"{key}[{r}]", f"expected a list of 4 numbers, got {_describe(row)}"
                )
            values += [_number(ctx, x, f"{key}[{r}][{c}]") for c, x in enumerate(row)]
    elif len(rows) == 16:
        values = [_number(ctx, x, f"{key}[{j}]") for j, x in enumerate(rows)]
    else:
        raise ctx.error(
            key, f"expected 16 numbers (row-major) or 4 lists of 4 numbers, got {_describe(arg)}"
        )
    return tf.matrix(values)


def _shape_transform(ctx: _Ctx, v: Any, key: str) -> np.ndarray:
    m = _transform(ctx, v, key)
    linear = m[:3, :3]
    size = np.prod(np.linalg.norm(linear, axis=0))
    if size == 0.0 or abs(np.linalg.det(linear)) < 1e-9 * size:
        raise ctx.error(
            key, "transform is singular (it flattens the shape); expected an invertible transform"
        )
    return m


# --------------------------------------------------------------------------------------
# camera, film, integrator


def _camera(ctx: _Ctx, v: Any) -> CameraDesc:
    key = "camera"
    if not isinstance(v, Mapping):
        raise ctx.error(key, f"expected a mapping, got {_describe(v)}")
    kind = _choice(ctx, v.get("type", "pinhole"), "camera.type", ("pinhole", "thinlens"))
    allowed = CAMERA_KEYS + (THINLENS_KEYS if kind == "thinlens" else ())
    hint = "" if kind == "thinlens" else f" ({', '.join(THINLENS_KEYS)} need type: thinlens)"
    required = ("aperture_radius", "focus_distance") if kind == "thinlens" else ()
    v = _mapping(ctx, v, key, allowed, required, hint)
    if "transform" in v and "look_at" in v:
        raise ctx.error(
            "camera.look_at", "give either camera.transform or camera.look_at, not both"
        )
    if "look_at" in v:
        world_from_camera = _transform_op(ctx, "look_at", v["look_at"], "camera.look_at")
    elif "transform" in v:
        world_from_camera = _transform(ctx, v["transform"], "camera.transform")
    else:
        world_from_camera = np.eye(4)
    r = world_from_camera[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        which = "camera.look_at" if "look_at" in v else "camera.transform"
        raise ctx.error(
            which,
            "the camera transform must be rigid (rotations and translations only: "
            "no scale, shear or mirror)",
        )
    fields: dict[str, Any] = dict(
        kind=kind,
        world_from_camera=world_from_camera,
        fov=_number(
            ctx, v.get("fov", 40.0), "camera.fov", lo=0.0, lo_open=True, hi=180.0, hi_open=True
        ),
        fov_axis=_choice(ctx, v.get("fov_axis", "x"), "camera.fov_axis", ("x", "y")),
        near_clip=_number(ctx, v.get("near_clip", 1e-4), "camera.near_clip", lo=0.0, lo_open=True),
    )
    if kind == "thinlens":
        fields["aperture_radius"] = _number(
            ctx, v["aperture_radius"], "camera.aperture_radius", lo=0.0, lo_open=True
        )
        fields["focus_distance"] = _number(
            ctx, v["focus_distance"], "camera.focus_distance", lo=0.0, lo_open=True
        )
        ap = v.get("aperture", {"type": "disc"})
        ap_kind = _choice(
            ctx,
            ap.get("type") if isinstance(ap, Mapping) else ap,
            "camera.aperture.type",
            ("disc", "ngon"),
        )
        if ap_kind == "disc":
            _mapping(ctx, ap, "camera.aperture", ("type",))
        else:
            ap = _mapping(ctx, ap, "camera.aperture", ("type", "blades", "rotation"))
            fields["blades"] = _int(ctx, ap.get("blades", 6), "camera.aperture.blades", lo=3)
            fields["aperture_rotation"] = _number(
                ctx, ap.get("rotation", 0.0), "camera.aperture.rotation"
            )
        fields["aperture"] = ap_kind
    return CameraDesc(**fields)


def _film(ctx: _Ctx, v: Any) -> FilmDesc:
    v = _mapping(ctx, v, "film", ("width", "height", "spp", "filter"))
    return FilmDesc(
        width=_int(ctx, v.get("width", 256), "film.width", lo=1),
        height=_int(ctx, v.get("height", 256), "film.height", lo=1),
        spp=_int(ctx, v.get("spp", 16), "film.spp", lo=1),
        filter=_choice(ctx, v.get("filter", "box"), "film.filter", ("box",)),
    )


def _integrator(ctx: _Ctx, v: Any) -> IntegratorDesc:
    if not isinstance(v, Mapping):
        raise ctx.error("integrator", f"expected a mapping, got {_describe(v)}")
    kind = _choice(ctx, v.get("type", "ao"), "integrator.type", ("ao", "normals"))
    if kind == "ao":
        v = _mapping(ctx, v, "integrator", ("type", "distance"))
        distance = _number(
            ctx,
            v.get("distance", math.inf),
            "integrator.distance",
            lo=0.0,
            lo_open=True,
            allow_inf=True,
        )
        return IntegratorDesc("ao", {"distance": distance})
    _mapping(ctx, v, "integrator", ("type",))
    return IntegratorDesc("normals", {})


# --------------------------------------------------------------------------------------
# materials


def _texture(ctx: _Ctx, v: Mapping, key: str) -> TextureDesc:
    v = _mapping(ctx, v, key, ("texture", "filter"), ("texture",))
    path = _path(ctx, v["texture"], _join(key, "texture"))
    filt = _choice(ctx, v.get("filter", "bilinear"), _join(key, "filter"), ("bilinear", "nearest"))
    if not path.is_file():
        raise ctx.error(
            _join(key, "texture"), f"texture file {path} does not exist or is not a file"
        )
    if path not in ctx.textures:
        from jaxrt.image_io import read_image  # lazy: image decoding is only needed for textures

        try:
            pixels = np.asarray(read_image(path), dtype=np.float32)
        except (JaxrtInputError, OSError, ValueError) as e:
            msg = e.message if isinstance(e, JaxrtInputError) else str(e)
            raise ctx.error(
                _join(key, "texture"), f"cannot read texture {path}: {' '.join(msg.split())}"
            ) from e
        if pixels.ndim != 3 or pixels.shape[2] != 3:
            raise ctx.error(
                _join(key, "texture"),
                f"texture {path} decoded to shape {pixels.shape}, expected (H, W, 3)",
            )
        ctx.textures[path] = TextureDesc(str(path), pixels)
    tex = ctx.textures[path]
    return tex if tex.filter == filt else TextureDesc(tex.file, tex.pixels, filt)


def _reflectance(ctx: _Ctx, v: Any, key: str) -> np.ndarray | TextureDesc:
    return _texture(ctx, v, key) if isinstance(v, Mapping) else _rgb(ctx, v, key)


def _ior(ctx: _Ctx, v: Any, key: str) -> float:
    if isinstance(v, str):
        try:
            return _number(ctx, v, key, lo=0.0, lo_open=True)
        except SceneError:
            pass
        name = v.strip().lower()
        if name not in IOR_NAMES:
            raise ctx.error(
                key,
                f"unknown IOR name {v!r}{_suggest(name, list(IOR_NAMES))}; "
                f"known names: {', '.join(IOR_NAMES)}",
            )
        return IOR_NAMES[name]
    return _number(ctx, v, key, lo=0.0, lo_open=True)


def _material(ctx: _Ctx, name: str, v: Any, key: str) -> MaterialDesc:
    if not isinstance(v, Mapping):
        raise ctx.error(key, f"expected a material mapping with a type, got {_describe(v)}")
    if "type" not in v:
        raise ctx.error(
            _join(key, "type"), f"missing required key 'type' (one of {', '.join(MATERIAL_KEYS)})"
        )
    kind = _choice(ctx, v["type"], _join(key, "type"), tuple(MATERIAL_KEYS))
    v = _mapping(ctx, v, key, MATERIAL_KEYS[kind])
    k = lambda sub: _join(key, sub)  # noqa: E731
    roughness = lambda: _number(ctx, v.get("roughness", 0.0), k("roughness"), lo=0.0)  # noqa: E731
    if kind == "diffuse":
        params = {"reflectance": _reflectance(ctx, v.get("reflectance", 0.5), k("reflectance"))}
    elif kind == "conductor":
        if "material" in v and ("eta" in v or "k" in v):
            raise ctx.error(k("material"), "give either material or eta and k, not both")
        if ("eta" in v) != ("k" in v):
            missing = "k" if "eta" in v else "eta"
            raise ctx.error(k(missing), f"missing '{missing}': eta and k must be given together")
        if "eta" in v:
            eta, kk = _rgb(ctx, v["eta"], k("eta")), _rgb(ctx, v["k"], k("k"))
        else:
            names = {n.lower(): n for n in CONDUCTORS}
            metal = v.get("material", "none")
            if not isinstance(metal, str) or metal.lower() not in names:
                raise ctx.error(
                    k("material"),
                    f"expected one of {', '.join(CONDUCTORS)}, got "
                    f"{_describe(metal)}{_suggest(metal, list(CONDUCTORS))}",
                )
            eta, kk = (np.array(c) for c in CONDUCTORS[names[metal.lower()]])
        params = {
            "eta": eta,
            "k": kk,
            "roughness": roughness(),
            "specular_reflectance": _rgb(
                ctx, v.get("specular_reflectance", 1.0), k("specular_reflectance")
            ),
        }
    elif kind == "dielectric":
        params = {
            "int_ior": _ior(ctx, v.get("int_ior", "bk7"), k("int_ior")),
            "ext_ior": _ior(ctx, v.get("ext_ior", "air"), k("ext_ior")),
            "roughness": roughness(),
        }
    else:  # plastic
        params = {
            "reflectance": _reflectance(ctx, v.get("reflectance", 0.5), k("reflectance")),
            "int_ior": _ior(ctx, v.get("int_ior", "polypropylene"), k("int_ior")),
            "ext_ior": _ior(ctx, v.get("ext_ior", "air"), k("ext_ior")),
            "roughness": roughness(),
        }
    two_sided = _bool(ctx, v.get("two_sided", False), k("two_sided"))
    return MaterialDesc(name=name, kind=kind, params=params, two_sided=two_sided, key=key)


def _materials(ctx: _Ctx, v: Any) -> dict[str, MaterialDesc]:
    if not isinstance(v, Mapping):
        raise ctx.error(
            "materials", f"expected a mapping from material names to materials, got {_describe(v)}"
        )
    out = {}
    for name, m in v.items():
        if not isinstance(name, str) or not name:
            raise ctx.error(
                "materials", f"material names must be non-empty strings, got {_describe(name)}"
            )
        out[name] = _material(ctx, name, m, f"materials.{name}")
    return out


# --------------------------------------------------------------------------------------
# shapes and emitters


def _object_mesh(ctx: _Ctx, kind: str, v: Mapping, key: str) -> tuple[sh.MeshArrays, str]:
    if kind == "rectangle":
        return sh.rectangle(), ""
    if kind == "cube":
        return sh.cube(), ""
    if kind == "sphere":
        center = _vec3(ctx, v.get("center", [0.0, 0.0, 0.0]), _join(key, "center"))
        radius = _number(ctx, v.get("radius", 1.0), _join(key, "radius"), lo=0.0, lo_open=True)
        subdivisions = _int(
            ctx,
            v.get("subdivisions", 4),
            _join(key, "subdivisions"),
            lo=0,
            hi=MAX_SPHERE_SUBDIVISIONS,
        )
        return sh.sphere(center, radius, subdivisions), ""
    path = _path(ctx, v["file"], _join(key, "file"))
    if path not in ctx.meshes:
        try:
            ctx.meshes[path] = sh.read_mesh_file(path)
        except sh.MeshFileError as e:
            raise ctx.error(_join(key, "file"), str(e)) from e
    return ctx.meshes[path], str(path)


def _shape(ctx: _Ctx, v: Any, key: str, materials: dict[str, MaterialDesc]) -> MeshDesc:
    if not isinstance(v, Mapping):
        raise ctx.error(key, f"expected a shape mapping with a type, got {_describe(v)}")
    if "type" not in v:
        raise ctx.error(
            _join(key, "type"),
            f"missing required key 'type' (one of {', '.join(SHAPE_EXTRA_KEYS)})",
        )
    kind = _choice(ctx, v["type"], _join(key, "type"), tuple(SHAPE_EXTRA_KEYS))
    required = ("type", "material") + (("file",) if kind == "mesh" else ())
    v = _mapping(ctx, v, key, SHAPE_KEYS + SHAPE_EXTRA_KEYS[kind], required)
    name = key
    if "name" in v:
        if not isinstance(v["name"], str) or not v["name"]:
            raise ctx.error(
                _join(key, "name"), f"expected a non-empty string, got {_describe(v['name'])}"
            )
        name = v["name"]

    mat = v["material"]
    mat_key = _join(key, "material")
    if isinstance(mat, Mapping):
        material = _material(ctx, mat_key, mat, mat_key)
        materials[mat_key] = material
    elif isinstance(mat, str):
        if mat not in materials:
            defined = ", ".join(n for n in materials if "." not in n) or "(none)"
            raise ctx.error(
                mat_key,
                f"unknown material '{mat}'{_suggest(mat, list(materials))}; "
                f"defined materials: {defined}",
            )
        material = materials[mat]
    else:
        raise ctx.error(
            mat_key, f"expected a material name or an inline material mapping, got {_describe(mat)}"
        )

    world_from_object = _shape_transform(ctx, v.get("transform", []), _join(key, "transform"))
    flip = _bool(ctx, v.get("flip_normals", False), _join(key, "flip_normals"))
    emitter = None
    if "emitter" in v:
        e_key = _join(key, "emitter")
        e = v["emitter"]
        if isinstance(e, Mapping) and e.get("type") in EMITTER_KEYS:
            raise ctx.error(
                _join(e_key, "type"),
                f"only area emitters attach to shapes; put a "
                f"{e['type']} emitter in the top-level emitters list",
            )
        e = _mapping(ctx, e, e_key, ("type", "radiance", "two_sided"), ("type", "radiance"))
        _choice(ctx, e["type"], _join(e_key, "type"), ("area",))
        emitter = EmitterDesc(
            kind="area",
            params={"radiance": _rgb(ctx, e["radiance"], _join(e_key, "radiance"))},
            two_sided=_bool(ctx, e.get("two_sided", False), _join(e_key, "two_sided")),
            key=e_key,
        )

    mesh, source = _object_mesh(ctx, kind, v, key)
    where = _join(key, "file") if kind == "mesh" else key
    label = source or f"{kind} {key}"
    try:
        mesh, report = sh.clean_mesh(mesh, label)
    except sh.MeshFileError as err:
        raise ctx.error(where, str(err)) from err
    prefix = f"{ctx.file}: {where}" if ctx.file else where
    if report.degenerate_triangles:
        warnings.warn(
            f"{prefix}: dropped {report.degenerate_triangles} degenerate (zero-area) "
            f"triangle(s) from {label}",
            stacklevel=4,
        )
    for attribute, why in (("vertex normals", report.dropped_normals), ("UVs", report.dropped_uvs)):
        if why:
            warnings.warn(f"{prefix}: ignoring the {attribute} of {label}: {why}", stacklevel=4)
    mesh = sh.transform_mesh(mesh, world_from_object)
    if flip:
        mesh = sh.flip_mesh(mesh)
    textured = any(isinstance(p, TextureDesc) for p in material.params.values())
    if textured and mesh.uvs is None:
        raise ctx.error(
            mat_key, f"material '{material.name}' uses a texture but {label} has no UVs"
        )
    return MeshDesc(
        name=name,
        vertices=mesh.vertices,
        faces=mesh.faces,
        normals=mesh.normals,
        uvs=None if mesh.uvs is None else mesh.uvs.copy(),  # the file cache keeps its own
        material=material.name,
        emitter=emitter,
        source=source,
        key=key,
    )


def _emitter(ctx: _Ctx, v: Any, key: str) -> EmitterDesc:
    if not isinstance(v, Mapping):
        raise ctx.error(key, f"expected an emitter mapping with a type, got {_describe(v)}")
    if v.get("type") == "area":
        raise ctx.error(
            _join(key, "type"),
            "area emitters attach to shapes: give the shape an "
            "'emitter: {type: area, radiance: ...}' key",
        )
    if "type" not in v:
        raise ctx.error(
            _join(key, "type"), f"missing required key 'type' (one of {', '.join(EMITTER_KEYS)})"
        )
    kind = _choice(ctx, v["type"], _join(key, "type"), tuple(EMITTER_KEYS))
    v = _mapping(ctx, v, key, EMITTER_KEYS[kind], EMITTER_KEYS[kind])
    k = lambda sub: _join(key, sub)  # noqa: E731
    if kind == "point":
        params = {
            "position": _vec3(ctx, v["position"], k("position")),
            "intensity": _rgb(ctx, v["intensity"], k("intensity")),
        }
    elif kind == "directional":
        d = _vec3(ctx, v["direction"], k("direction"), nonzero=True)
        params = {
            "direction": d / np.linalg.norm(d),
            "irradiance": _rgb(ctx, v["irradiance"], k("irradiance")),
        }
    else:
        params = {"radiance": _rgb(ctx, v["radiance"], k("radiance"))}
    return EmitterDesc(kind=kind, params=params, key=key)


# --------------------------------------------------------------------------------------
# overrides and entry point

_KEY_PATH = re.compile(r"[^.\[\]]+(\[\d+\])*(\.[^.\[\]]+(\[\d+\])*)*")
_KEY_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def _apply_override(ctx: _Ctx, raw: dict, path: str, value: Any) -> None:
    if not _KEY_PATH.fullmatch(path):
        raise ctx.error(path, "override keys must look like 'film.spp' or 'shapes[2].material'")
    tokens = [name if name else int(index) for name, index in _KEY_TOKEN.findall(path)]
    node: Any = raw
    for i, tok in enumerate(tokens):
        if isinstance(tok, int):
            if not isinstance(node, list) or tok >= len(node):
                raise ctx.error(
                    path, f"override path does not exist in the scene (no list item [{tok}])"
                )
        elif not isinstance(node, dict):
            raise ctx.error(
                path, f"override path does not exist in the scene ('{tok}' is not inside a mapping)"
            )
        if i == len(tokens) - 1:
            node[tok] = value
        else:
            if isinstance(tok, str) and tok not in node:
                node[tok] = {}
            node = node[tok]


def load_description(
    path_or_dict: str | Path | Mapping,
    *,
    base_dir: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> SceneDescription:
    """Load and validate a scene.

    **Arguments:**

    - `path_or_dict`: a YAML scene file, or an already-parsed mapping with the same
      structure (for tests and programmatic scenes).
    - `base_dir`: folder that relative paths (meshes, textures) resolve against;
      defaults to the scene file's folder, or the current directory for a mapping.
    - `overrides`: ``{"film.spp": 64, "shapes[2].material": "gold", ...}``: values set
      at dotted key paths before validation (missing mappings are created; list items
      must exist). Values are validated like file content.

    **Returns:** a :class:`SceneDescription` with world-space geometry.

    **Raises:** :class:`SceneError` (file + key path) for any invalid input.
    """
    if isinstance(path_or_dict, Mapping):
        file, abs_file = None, ""
        raw = copy.deepcopy(dict(path_or_dict))
        base = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        path = Path(path_or_dict)
        file, abs_file = str(path), str(path.resolve())
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError as e:
            raise SceneError("scene file does not exist", file=file) from e
        except (OSError, UnicodeDecodeError) as e:
            raise SceneError(
                f"cannot read scene file: {' '.join(str(e).split())}", file=file
            ) from e
        raw = _parse_yaml(text, file)
        base = Path(base_dir) if base_dir is not None else path.resolve().parent
    ctx = _Ctx(file, base.resolve())
    if not isinstance(raw, dict):
        raise ctx.error(
            "",
            f"the top level of a scene must be a mapping with keys {', '.join(TOP_KEYS)}, "
            f"got {_describe(raw)}",
        )
    for key, value in (overrides or {}).items():
        _apply_override(ctx, raw, str(key), value)
    raw = _mapping(ctx, raw, "", TOP_KEYS, ("camera", "shapes"))

    camera = _camera(ctx, raw["camera"])
    film = _film(ctx, raw.get("film", {}))
    integrator = _integrator(ctx, raw.get("integrator", {"type": "ao"}))
    materials = _materials(ctx, raw.get("materials", {}))
    shapes = _list(ctx, raw["shapes"], "shapes", "a list of shapes")
    if not shapes:
        raise ctx.error("shapes", "the scene has no shapes; expected at least one")
    meshes = tuple(_shape(ctx, s, f"shapes[{i}]", materials) for i, s in enumerate(shapes))
    names: dict[str, str] = {}
    for m in meshes:
        if m.name in names:
            raise ctx.error(
                _join(m.key, "name"), f"shape name '{m.name}' is already used by {names[m.name]}"
            )
        names[m.name] = m.key
    emitters = tuple(
        _emitter(ctx, e, f"emitters[{i}]")
        for i, e in enumerate(_list(ctx, raw.get("emitters", []), "emitters", "a list of emitters"))
    )
    constant = [e.key for e in emitters if e.kind == "constant"]
    if len(constant) > 1:
        raise ctx.error(
            constant[1], f"at most one constant emitter is allowed; {constant[0]} is one already"
        )
    return SceneDescription(
        file=abs_file,
        camera=camera,
        film=film,
        materials=materials,
        meshes=meshes,
        emitters=emitters,
        integrator=integrator,
    )
