"""Reading Mitsuba 3 scene XML: elements with their line numbers, ``<default>`` and
``$name`` substitution, named objects and ``<ref>``, and typed property values.

This module knows the *syntax* of the format only; which plugins and properties jaxrt
accepts, and what they mean, is :mod:`jaxrt.scene.mitsuba_import`.  Every error is a
:class:`~jaxrt.errors.SceneError` whose key is ``line N`` of the XML file, so a message
reads ``scene.xml: line 12: <float name="alpha">: expected a number, got 'rough'``.

Supported syntax (Mitsuba 3's, ``version="3.x"``):

- objects: ``<bsdf>``, ``<emitter>``, ``<shape>``, ``<texture>``, ``<sensor>``,
  ``<film>``, ``<rfilter>``, ``<sampler>``, ``<integrator>`` with a ``type`` and an
  optional ``id``; nested objects may carry a ``name`` (the property they fill);
- properties: ``<integer>``, ``<float>``, ``<boolean>``, ``<string>``, ``<rgb>``,
  ``<spectrum>`` (a single uniform value), ``<point>``/``<vector>`` (``x y z``
  attributes or ``value``), ``<transform>`` with ``translate``, ``rotate``,
  ``scale``, ``matrix`` and ``lookat`` children;
- ``<ref id="..."/>`` (optionally ``name=``) to an object declared earlier with that id;
- ``<default name="p" value="..."/>`` and ``$p`` anywhere in an attribute value;
  parameters passed in by the caller override the defaults.

``<include>``, ``<alias>`` and ``<path>`` are reported as unsupported.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import xml.parsers.expat
from pathlib import Path
from typing import Any

from jaxrt.errors import SceneError

__all__ = ["Node", "Prop", "PluginObject", "parse_scene_xml", "OBJECT_TAGS"]

OBJECT_TAGS = ("bsdf", "emitter", "shape", "texture", "sensor", "film", "rfilter", "sampler", "integrator")
PROPERTY_TAGS = ("integer", "float", "boolean", "string", "rgb", "spectrum", "point", "vector", "transform")
TRANSFORM_TAGS = ("translate", "rotate", "scale", "matrix", "lookat")
_PARAM = re.compile(r"\$([A-Za-z_][A-Za-z0-9_]*)")
_ENCODING = re.compile(rb"""<\?xml[^>]*?encoding\s*=\s*["']([A-Za-z0-9._-]+)["']""")


@dataclasses.dataclass
class Node:
    """One XML element: tag, attributes, children and the line it starts on."""

    tag: str
    attrs: dict[str, str]
    line: int
    children: list[Node] = dataclasses.field(default_factory=list)

    def describe(self) -> str:
        shown = " ".join(f'{k}="{self.attrs[k]}"' for k in ("type", "name", "id") if k in self.attrs)
        return f"<{self.tag}{' ' + shown if shown else ''}>"


@dataclasses.dataclass
class Prop:
    """A typed property value: `kind` is the XML tag (``float``, ``rgb``, ...; a
    nested object is ``object`` with a :class:`PluginObject` value)."""

    kind: str
    value: Any
    line: int


@dataclasses.dataclass
class PluginObject:
    """An object element with its properties by name; unnamed nested objects (a
    shape's ``<bsdf>``, a sensor's ``<film>``) are listed in `children`."""

    tag: str
    type: str
    id: str | None
    line: int
    props: dict[str, Prop]
    children: list[PluginObject]

    def describe(self) -> str:
        ident = f' id="{self.id}"' if self.id else ""
        return f'<{self.tag} type="{self.type}"{ident}>'


class _Reader:
    def __init__(self, file: str, params: dict[str, str]):
        self.file = file
        self.params = dict(params)
        self.caller_params = set(params)
        self.referenced: set[str] = set()  # every $name the file substitutes
        self.declared: set[str] = set()  # every <default> name
        self.named: dict[str, PluginObject] = {}

    def error(self, line: int, message: str) -> SceneError:
        return SceneError(message, file=self.file, key=f"line {line}")

    # ---- raw XML ---------------------------------------------------------------------

    def read_tree(self, text: str) -> Node:
        parser = xml.parsers.expat.ParserCreate()
        stack: list[Node] = []
        root: list[Node] = []

        def start(tag, attrs):
            node = Node(tag, dict(attrs), parser.CurrentLineNumber)
            (stack[-1].children if stack else root).append(node)
            stack.append(node)

        def end(tag):
            stack.pop()

        parser.StartElementHandler = start
        parser.EndElementHandler = end
        try:
            parser.Parse(text, True)
        except xml.parsers.expat.ExpatError as e:
            raise SceneError(
                f"malformed XML: {xml.parsers.expat.ErrorString(e.code)} (column {e.offset + 1})",
                file=self.file,
                key=f"line {e.lineno}",
            ) from None
        return root[0]

    def attr(self, node: Node, name: str, required: bool = True) -> str | None:
        if name not in node.attrs:
            if required:
                raise self.error(node.line, f"{node.describe()}: missing attribute '{name}'")
            return None
        return self.substitute(node, node.attrs[name])

    def substitute(self, node: Node, text: str) -> str:
        def one(m: re.Match) -> str:
            name = m.group(1)
            self.referenced.add(name)
            if name not in self.params:
                raise self.error(
                    node.line,
                    f"{node.describe()}: parameter ${name} has no value; declare "
                    f'<default name="{name}" value="..."/> or pass it when loading',
                )
            return self.params[name]

        return _PARAM.sub(one, text)

    # ---- values ----------------------------------------------------------------------

    def number(self, node: Node, text: str, what: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise self.error(node.line, f"{node.describe()}: expected a number for {what}, got {text!r}") from None
        if not math.isfinite(value):
            raise self.error(node.line, f"{node.describe()}: expected a finite number for {what}, got {text!r}")
        return value

    def numbers(self, node: Node, text: str, what: str, counts: tuple[int, ...]) -> list[float]:
        parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
        if len(parts) not in counts:
            want = " or ".join(str(c) for c in counts)
            raise self.error(node.line, f"{node.describe()}: expected {want} numbers for {what}, got {text!r}")
        return [self.number(node, p, what) for p in parts]

    def xyz(self, node: Node, default: float | None) -> list[float]:
        """A vector from ``value="x, y, z"`` or ``x=`` ``y=`` ``z=`` attributes."""
        if "value" in node.attrs:
            return self.numbers(node, self.attr(node, "value"), "value", (3,))
        if default is None and not all(c in node.attrs for c in "xyz"):
            raise self.error(node.line, f"{node.describe()}: expected x, y and z attributes (or value)")
        out = []
        for c in "xyz":
            text = self.attr(node, c, required=False)
            out.append(default if text is None else self.number(node, text, c))
        return out

    def transform_ops(self, node: Node) -> list[tuple[str, Any, int]]:
        ops = []
        for child in node.children:
            tag = child.tag
            if tag == "translate":
                ops.append(("translate", self.xyz(child, 0.0), child.line))
            elif tag == "scale":
                if "value" in child.attrs:
                    vals = self.numbers(child, self.attr(child, "value"), "value", (1, 3))
                    vals = vals * 3 if len(vals) == 1 else vals
                else:
                    vals = self.xyz(child, 1.0)
                ops.append(("scale", vals, child.line))
            elif tag == "rotate":
                angle = self.number(child, self.attr(child, "angle"), "angle")
                axis = self.xyz(child, 0.0)
                if not any(axis):
                    raise self.error(child.line, f"{child.describe()}: the rotation axis is zero")
                if abs(math.fsum(a * a for a in axis) - 1.0) < 1e-9:
                    ops.append(("rotate", {"axis": axis, "angle": angle}, child.line))
                else:
                    # Mitsuba does not normalise the axis: Rodrigues' matrix
                    # cos I + sin [a]x + (1 - cos) a a^T with a non-unit a also
                    # scales (checked against Transform4f.rotate).  Kept, so the
                    # geometry is Mitsuba's.
                    ops.append(("matrix", _rodrigues(axis, angle), child.line))
            elif tag == "matrix":
                vals = self.numbers(child, self.attr(child, "value"), "value", (9, 16))
                if len(vals) == 9:
                    m = vals
                    vals = [m[0], m[1], m[2], 0.0, m[3], m[4], m[5], 0.0, m[6], m[7], m[8], 0.0, 0.0, 0.0, 0.0, 1.0]
                ops.append(("matrix", vals, child.line))
            elif tag == "lookat":
                look = {
                    k: self.numbers(child, self.attr(child, k), k, (3,)) for k in ("origin", "target")
                }
                up = self.attr(child, "up", required=False)
                look["up"] = [0.0, 1.0, 0.0] if up is None else self.numbers(child, up, "up", (3,))
                ops.append(("look_at", look, child.line))
            else:
                raise self.error(
                    child.line,
                    f"{child.describe()} inside <transform>: expected one of {', '.join(TRANSFORM_TAGS)}",
                )
        return ops

    def prop(self, node: Node) -> Prop:
        tag = node.tag
        if tag == "transform":
            return Prop("transform", self.transform_ops(node), node.line)
        if tag in ("point", "vector"):
            return Prop(tag, self.xyz(node, None), node.line)
        value = self.attr(node, "value")
        if tag == "integer":
            try:
                return Prop(tag, int(value), node.line)
            except ValueError:
                raise self.error(node.line, f"{node.describe()}: expected an integer, got {value!r}") from None
        if tag == "float":
            return Prop(tag, self.number(node, value, "value"), node.line)
        if tag == "boolean":
            if value.lower() not in ("true", "false"):
                raise self.error(node.line, f"{node.describe()}: expected true or false, got {value!r}")
            return Prop(tag, value.lower() == "true", node.line)
        if tag == "string":
            return Prop(tag, value, node.line)
        if tag == "rgb":
            vals = self.numbers(node, value, "value", (1, 3))
            return Prop(tag, vals * 3 if len(vals) == 1 else vals, node.line)
        if tag == "spectrum":
            if ":" in value:
                raise self.error(
                    node.line,
                    f"{node.describe()}: wavelength:value spectra are not supported (jaxrt renders "
                    "in RGB); give a single uniform value or use <rgb>",
                )
            vals = self.numbers(node, value, "value", (1,))
            return Prop(tag, vals * 3, node.line)
        raise AssertionError(tag)

    # ---- objects ---------------------------------------------------------------------

    def obj(self, node: Node) -> PluginObject:
        kind = self.attr(node, "type")
        ident = self.attr(node, "id", required=False)
        props: dict[str, Prop] = {}
        children: list[PluginObject] = []
        for child in node.children:
            if child.tag in PROPERTY_TAGS:
                name = self.attr(child, "name")
                if name in props:
                    raise self.error(child.line, f"{child.describe()}: property '{name}' is given twice")
                props[name] = self.prop(child)
            elif child.tag in OBJECT_TAGS or child.tag == "ref":
                sub = self.ref(child) if child.tag == "ref" else self.obj(child)
                name = self.attr(child, "name", required=False)
                if name is None:
                    children.append(sub)
                else:
                    if name in props:
                        raise self.error(child.line, f"{child.describe()}: property '{name}' is given twice")
                    props[name] = Prop("object", sub, child.line)
            elif child.tag == "default":
                raise self.error(child.line, "<default> must be a direct child of <scene>")
            else:
                raise self.error(child.line, f"{child.describe()} is not supported inside {node.describe()}")
        obj = PluginObject(node.tag, kind, ident, node.line, props, children)
        if ident is not None:
            if ident in self.named:
                raise self.error(node.line, f'id "{ident}" is already used (line {self.named[ident].line})')
            self.named[ident] = obj
        return obj

    def ref(self, node: Node) -> PluginObject:
        ident = self.attr(node, "id")
        if ident not in self.named:
            raise self.error(node.line, f'<ref id="{ident}">: no object with this id is declared before it')
        return self.named[ident]

    def scene(self, root: Node) -> list[PluginObject]:
        if root.tag != "scene":
            raise self.error(root.line, f"expected the root element <scene>, got <{root.tag}>")
        version = root.attrs.get("version")
        if version is None or not re.fullmatch(r"3(\.\d+)*", version.strip()):
            raise self.error(
                root.line,
                f'<scene>: expected version="3.x" (Mitsuba 3 syntax), got {version!r}',
            )
        objects = []
        for child in root.children:
            if child.tag == "default":
                name = child.attrs.get("name")
                if name is None or "value" not in child.attrs:
                    raise self.error(child.line, "<default> needs name and value attributes")
                self.declared.add(name)
                if name not in self.caller_params:
                    self.params[name] = self.substitute(child, child.attrs["value"])
            elif child.tag in OBJECT_TAGS:
                objects.append(self.obj(child))
            elif child.tag in ("include", "alias", "path"):
                raise self.error(child.line, f"<{child.tag}> is not supported by the jaxrt importer")
            elif child.tag in PROPERTY_TAGS or child.tag == "ref":
                raise self.error(child.line, f"{child.describe()} cannot appear at the top level of <scene>")
            else:
                raise self.error(child.line, f"<{child.tag}> is not a Mitsuba scene element")
        self.check_parameters_used()
        return objects

    def check_parameters_used(self) -> None:
        """Refuse a caller's parameter the file neither declares nor uses, as Mitsuba
        does: `$sp=256` for `$spp` would otherwise render the default silently."""
        known = sorted(self.referenced | self.declared)
        unused = sorted(self.caller_params.difference(known))
        if unused:
            name = unused[0]
            close = difflib.get_close_matches(name, known, n=1)
            hint = f" (did you mean ${close[0]}?)" if close else ""
            names = ", ".join(f"${n}" for n in known) or "none"
            raise SceneError(f"parameter ${name} is not used by this scene{hint}; its parameters: {names}",
                             file=self.file, key=f"${name}")


def _rodrigues(axis: list[float], angle_deg: float) -> list[float]:
    """Mitsuba 3's rotation matrix (row-major 4 x 4) for an axis taken as given."""
    x, y, z = axis
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    k = 1.0 - c
    return [
        c + k * x * x, k * x * y - s * z, k * x * z + s * y, 0.0,
        k * x * y + s * z, c + k * y * y, k * y * z - s * x, 0.0,
        k * x * z - s * y, k * y * z + s * x, c + k * z * z, 0.0,
        0.0, 0.0, 0.0, 1.0,
    ]


def parse_scene_xml(path: str | Path, params: dict[str, Any] | None = None) -> list[PluginObject]:
    """Parse a Mitsuba 3 scene file into its top-level objects, in file order.

    `params` gives values for ``$name`` parameters; they take precedence over the
    file's ``<default>`` declarations.
    """
    file = str(path)
    try:
        data = Path(path).read_bytes()
        # The XML declaration's encoding (ISO-8859-1 files exist), else UTF-8.
        declared = _ENCODING.match(data.lstrip(b"\xef\xbb\xbf \t\r\n"))
        text = data.decode(declared.group(1).decode("ascii") if declared else "utf-8")
    except FileNotFoundError:
        raise SceneError("scene file does not exist", file=file) from None
    except LookupError as e:
        raise SceneError(f"cannot read scene file: unknown encoding ({e})", file=file) from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"cannot read scene file: {' '.join(str(e).split())}", file=file) from None
    reader = _Reader(file, {k: str(v) for k, v in (params or {}).items()})
    return reader.scene(reader.read_tree(text))
