"""Load a YAML scene file (or an already-parsed dict) into a :class:`SceneDescription`.

The format is documented in ``docs/scene-format.md``.  Validation is strict: every
problem raises :class:`~jaxrt.errors.SceneError` with the scene file and the key path
of the offending value (``shapes[2].transform[1].rotate.angle``), saying what was
expected and what was found.  Recoverable mesh problems (degenerate triangles, broken
vertex normals) are dropped with a :func:`warnings.warn` naming the file and count.

This module holds the entry point and the overrides; the sections are parsed in
:mod:`jaxrt.scene.load_settings` (camera, film, integrator),
:mod:`jaxrt.scene.load_shapes`, :mod:`jaxrt.scene.load_emitters` and
:mod:`jaxrt.scene.material_params` (materials); the typed value readers and the YAML
parser are in :mod:`jaxrt.scene.fields`, the ``transform`` syntax in
:mod:`jaxrt.scene.transform_ops`.
"""

from __future__ import annotations

import copy
import dataclasses
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from jaxrt.errors import SceneError
from jaxrt.scene.description import SceneDescription
from jaxrt.scene.fields import _Ctx, _describe, _join, _list, _mapping, _parse_yaml
from jaxrt.scene.load_emitters import parse_emitter
from jaxrt.scene.load_settings import INTEGRATOR_KEYS, parse_camera, parse_film, parse_integrator
from jaxrt.scene.load_shapes import parse_shape
from jaxrt.scene.material_params import CONDUCTORS, IOR_NAMES, _materials
from jaxrt.vocabulary import ENVIRONMENT_KINDS
from jaxrt.scene.mitsuba_import import locate, mitsuba_to_mapping

__all__ = ["load_description", "CONDUCTORS", "IOR_NAMES"]

TOP_KEYS = ("camera", "film", "integrator", "materials", "shapes", "emitters")
YAML_EXTENSIONS = (".yaml", ".yml")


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
            if value is None:  # null removes the key or list item (no key takes null)
                if isinstance(tok, str) and tok not in node:
                    raise ctx.error(path, "there is no such key to remove (null removes a key or list item)")
                del node[tok]
            else:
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
      at dotted key paths before validation, in order (missing mappings are created;
      list items must exist). ``None`` (``--set KEY=null``) removes the key or the
      list item, and later items move up. Values are validated like file content.

    **Returns:** a :class:`SceneDescription` with world-space geometry.

    **Raises:** :class:`SceneError` (file + key path) for any invalid input.
    """
    if isinstance(path_or_dict, Mapping):
        file, abs_file = None, ""
        raw = copy.deepcopy(dict(path_or_dict))
        base = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        path = Path(path_or_dict)
        if path.suffix.lower() == ".xml":
            return _load_mitsuba(path, base_dir, overrides)
        if path.suffix.lower() not in YAML_EXTENSIONS:
            raise SceneError(
                f"unsupported scene format {path.suffix!r}; expected a YAML scene "
                f"({', '.join(YAML_EXTENSIONS)}) or a Mitsuba 3 scene (.xml)", file=str(path),
            )  # fmt: skip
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
    return _load_mapping(ctx, raw, abs_file, overrides)


def _load_mitsuba(path: Path, base_dir, overrides) -> SceneDescription:
    """A Mitsuba 3 XML scene: converted to a mapping, then validated like YAML.

    Override keys ``$name`` set the file's parameters; the others apply to the
    converted mapping.  Errors found after conversion are re-keyed to the XML line
    of the element they came from.
    """

    params = {k[1:]: v for k, v in (overrides or {}).items() if str(k).startswith("$")}
    rest = {k: v for k, v in (overrides or {}).items() if not str(k).startswith("$")}
    raw, lines, ids = mitsuba_to_mapping(path, params)
    base = Path(base_dir) if base_dir is not None else path.resolve().parent
    ctx = _Ctx(str(path), base.resolve())
    try:
        desc = _load_mapping(ctx, raw, str(path.resolve()), rest)
    except SceneError as e:
        line = locate(lines, e.key)
        if line is None or e.file != str(path):
            raise
        raise SceneError(e.message, file=e.file, key=f"line {line} ({e.key})") from None
    return dataclasses.replace(desc, ids=ids)


def _drop_other_integrators_keys(raw: dict, file_integrator: dict, overrides: dict) -> None:
    """``--set integrator.type=normals`` on a path-traced scene: the file's keys the
    new type does not take (``max_depth``) go; keys the overrides set stay, to be
    refused if the new type does not take them."""
    new_type = overrides.get("integrator.type")
    integrator = raw.get("integrator")
    if not isinstance(new_type, str) or new_type not in INTEGRATOR_KEYS or new_type == file_integrator.get("type") or not isinstance(integrator, dict):
        return
    for k in list(integrator):
        if k in file_integrator and k not in INTEGRATOR_KEYS[new_type] and f"integrator.{k}" not in overrides:
            del integrator[k]


def _load_mapping(ctx: _Ctx, raw: Any, abs_file: str, overrides) -> SceneDescription:
    if not isinstance(raw, dict):
        raise ctx.error(
            "",
            f"the top level of a scene must be a mapping with keys {', '.join(TOP_KEYS)}, "
            f"got {_describe(raw)}",
        )
    overrides = {str(k): v for k, v in (overrides or {}).items()}
    file_integrator = raw.get("integrator")
    file_integrator = dict(file_integrator) if isinstance(file_integrator, Mapping) else {}
    for key, value in overrides.items():
        _apply_override(ctx, raw, key, value)
    _drop_other_integrators_keys(raw, file_integrator, overrides)
    raw = _mapping(ctx, raw, "", TOP_KEYS, ("camera", "shapes"))

    camera = parse_camera(ctx, raw["camera"])
    film = parse_film(ctx, raw.get("film", {}))
    integrator = parse_integrator(ctx, raw.get("integrator", {"type": "ao"}))
    materials = _materials(ctx, raw.get("materials", {}))
    shapes = _list(ctx, raw["shapes"], "shapes", "a list of shapes")
    if not shapes:
        raise ctx.error("shapes", "the scene has no shapes; expected at least one")
    meshes = tuple(parse_shape(ctx, s, f"shapes[{i}]", materials) for i, s in enumerate(shapes))
    names: dict[str, str] = {}
    for m in meshes:
        if m.name in names:
            raise ctx.error(
                _join(m.key, "name"), f"shape name '{m.name}' is already used by {names[m.name]}"
            )
        names[m.name] = m.key
    emitters = tuple(
        parse_emitter(ctx, e, f"emitters[{i}]")
        for i, e in enumerate(_list(ctx, raw.get("emitters", []), "emitters", "a list of emitters"))
    )
    environments = [e.key for e in emitters if e.kind in ENVIRONMENT_KINDS]
    if len(environments) > 1:
        raise ctx.error(
            environments[1],
            f"at most one environment emitter (constant, envmap or skybox) is allowed; {environments[0]} is one already",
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
