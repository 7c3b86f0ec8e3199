"""jaxrt's dependencies point one way: no import circles, and no module imports one of
a higher layer (docs/architecture.md draws the layers).  Read from the source with
ast, function-level imports included, so nothing is imported to check it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Bottom to top; a module belongs to the first layer with a matching prefix.  A
# package's __init__ is its own node (it may gather its submodules' names).
LAYERS = (
    ("leaf numerics and types", ("jaxrt._version", "jaxrt.atomic_file", "jaxrt.errors", "jaxrt.config_reader", "jaxrt.vecmath", "jaxrt.float_error", "jaxrt.color",
                                 "jaxrt.vocabulary", "jaxrt.limits", "jaxrt.transform", "jaxrt.xla", "jaxrt.sampling",
                                 "jaxrt.scene.description")),
    ("structures, BSDFs, images", ("jaxrt.bvh", "jaxrt.bsdfs", "jaxrt.image_io")),
    ("scene parts", ("jaxrt.scene.fields", "jaxrt.scene.shapes", "jaxrt.scene.transform_ops",
                     "jaxrt.scene.material_params", "jaxrt.materials", "jaxrt.film", "jaxrt.camera",
                     "jaxrt.lights.sample!", "jaxrt.lights")),
    ("scene types", ("jaxrt.scene.types",)),
    ("integrators", ("jaxrt.lights.sample", "jaxrt.integrators")),
    ("loader and compiler", ("jaxrt.scene",)),
    ("rendering and experiments", ("jaxrt.progressive", "jaxrt.api", "jaxrt.experiment", "jaxrt.fitting",
                                   "jaxrt.testing.bad_inputs!", "jaxrt.testing")),
    # The bad-input campaign runs the command line.
    ("entry points", ("jaxrt.cli", "jaxrt.testing.bad_inputs", "jaxrt")),
)


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted((ROOT / "jaxrt").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _modules()


def _layer(module: str) -> int:
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            # "name!" excludes that module from this layer (it sits higher).
            if prefix.endswith("!"):
                if module == prefix[:-1]:
                    break
                continue
            if module == prefix or module.startswith(prefix + "."):
                return i
        else:
            continue
    raise AssertionError(f"{module} is in no layer")


def _imports(module: str) -> set[str]:
    """The jaxrt modules `module` imports (``from pkg import submodule`` names the
    submodule, not the package)."""
    path = MODULES[module]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            targets = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in MODULES else node.module
                       for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != module:
                out.add(target)
    return out


GRAPH = {m: _imports(m) for m in MODULES}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_jaxrt_has_no_import_circles():
    assert _cycles(GRAPH) == []


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_imports_nothing_of_a_higher_layer(module):
    mine = _layer(module)
    upward = sorted(t for t in GRAPH[module] if _layer(t) > mine and not t.startswith(module + "."))
    assert upward == [], f"{module} ({LAYERS[mine][0]}) imports {upward}"


def test_the_checks_can_fail():
    # A two-module circle is found, and the parser sees function-level imports.
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert _layer("jaxrt.lights.sample") > _layer("jaxrt.scene.types") > _layer("jaxrt.lights.spot")
    assert "jaxrt.image_io" in GRAPH["jaxrt.cli"] or "jaxrt.xla.compile_cache" in GRAPH["jaxrt.cli"]
