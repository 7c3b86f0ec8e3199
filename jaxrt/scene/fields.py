"""Typed readers for scene-file values, and the strict YAML parser they read from.

Each reader takes the raw value and its key path (``shapes[2].transform[1]``) and
returns a checked value, or raises :class:`~jaxrt.errors.SceneError` naming the scene
file and the key path, saying what was expected and what was found. They are the
building blocks of :mod:`jaxrt.scene.load`'s section parsers; the names stay private
because they are not part of jaxrt's API.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from jaxrt.errors import SceneError
from jaxrt.limits import FLOAT32_MAX, MAX_INT32
from jaxrt.scene import shapes as sh
from jaxrt.scene.description import TextureDesc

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

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep=deep)
        except ValueError as e:  # a value of a known type that is not one: 2001-13-01, a 5000-digit int
            kind = node.tag.rpartition(":")[2]
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read {_describe(node.value)} as a YAML {kind} ({str(e).split(';')[0]})", node.start_mark
            ) from e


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
    if isinstance(v, numbers.Integral) and abs(int(v)) >= 10**40:
        return "an integer with more than 40 digits"  # repr fails past 4300 digits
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
    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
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
        try:
            x = float(v)
        except OverflowError:  # an integer past float64's range
            raise ctx.error(
                key, f"expected a number within float32's range (|x| <= {FLOAT32_MAX:.4g}), got {_describe(v)}"
            ) from None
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
    if math.isfinite(x) and abs(x) > FLOAT32_MAX:
        # Scene values live in float32 on the device, where this would be infinite.
        raise ctx.error(key, f"expected a number within float32's range (|x| <= {FLOAT32_MAX:.4g}), got {x:g}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise ctx.error(key, f"expected a number {'>' if lo_open else '>='} {lo:g}, got {x:g}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        raise ctx.error(key, f"expected a number {'<' if hi_open else '<='} {hi:g}, got {x:g}")
    return x


def _int(ctx: _Ctx, v: Any, key: str, *, lo: int, hi: int = MAX_INT32) -> int:
    """An integer in [lo, hi]; the default bound is the device's int32."""
    what = "a positive integer" if lo == 1 else f"an integer >= {lo}"
    if hi != MAX_INT32:
        what = f"an integer in [{lo}, {hi}]"
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
        extra = "; YAML reads unquoted yes/no/on/off as booleans" if isinstance(v, bool) else ""
        raise ctx.error(key, f"expected {what}, got {_describe(v)}{extra}")
    if v < lo:
        raise ctx.error(key, f"expected {what}, got {_describe(v)}")
    if v > hi:
        raise ctx.error(key, f"expected an integer in [{lo}, {hi}], got {_describe(v)}")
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
    if nonzero and not np.linalg.norm(out) > 0:  # the squares underflow: no direction
        raise ctx.error(key, f"expected a non-zero vector; {out.tolist()} is too short to normalise")
    return out


def _rgb(ctx: _Ctx, v: Any, key: str, hi: float | None = None) -> np.ndarray:
    """A scalar (grey) or a list of 3 non-negative finite numbers (at most `hi`)."""
    if isinstance(v, (numbers.Real, str)) and not isinstance(v, (bool, np.bool_)):
        return np.full(3, _number(ctx, v, key, lo=0.0, hi=hi))
    if isinstance(v, (bool, np.bool_)):
        _number(ctx, v, key)  # raises with the boolean hint
    items = _list(ctx, v, key, "an RGB value (a number or a list of 3 numbers)")
    if len(items) != 3:
        raise ctx.error(
            key, f"expected an RGB value (a number or a list of 3 numbers), got {_describe(v)}"
        )
    return np.array([_number(ctx, x, f"{key}[{j}]", lo=0.0, hi=hi) for j, x in enumerate(items)])


def _path(ctx: _Ctx, v: Any, key: str) -> Path:
    if not isinstance(v, str) or not v.strip():
        raise ctx.error(key, f"expected a file path (a string), got {_describe(v)}")
    p = Path(v).expanduser()
    return p if p.is_absolute() else ctx.base_dir / p
