"""The compiled scene: a pytree of arrays plus a static spec that jit specialises on.

Proves that the program for a scene contains code only for the material and emitter
kinds the scene has, and that changing any value (colour, radiance, camera pose)
reuses the compiled program while changing the structure compiles a new one.
"""

from __future__ import annotations

import copy

import jax
import numpy as np
import pytest

import jaxrt
from jaxrt import progressive as render_module
from jaxrt.progressive import lower_pass

BASE = {
    "camera": {"type": "pinhole", "fov": 40, "look_at": {"origin": [0, 2, 4], "target": [0, 0, 0], "up": [0, 1, 0]}},
    "film": {"width": 8, "height": 6, "spp": 2},
    "materials": {"grey": {"type": "diffuse", "reflectance": 0.5}},
    "shapes": [
        {"type": "rectangle", "material": "grey", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 3}]},
        {"type": "cube", "material": "grey", "transform": [{"scale": 0.5}, {"translate": [0, 0.5, 0]}]},
        {"type": "rectangle", "material": "grey", "emitter": {"type": "area", "radiance": [4, 4, 4]},
         "transform": [{"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0, 2, 0]}]},
    ],
}

ALL_SCOPES = [f"material.{k}" for k in ("diffuse", "conductor", "dielectric", "plastic")] + [
    f"emitter.{k}" for k in ("area", "constant")
]


def _program_text(scene_dict) -> str:
    return lower_pass(jaxrt.load_scene(scene_dict)).as_text(debug_info=True)


def _with(**changes):
    d = copy.deepcopy(BASE)
    for key, value in changes.items():
        d[key] = value
    return d


@pytest.fixture(scope="module")
def diffuse_program():
    return _program_text(BASE)


def test_diffuse_only_program_has_no_code_for_absent_kinds(diffuse_program):
    assert "material.diffuse" in diffuse_program
    assert "emitter.area" in diffuse_program
    for scope in ALL_SCOPES:
        if scope not in ("material.diffuse", "emitter.area"):
            assert scope not in diffuse_program, f"{scope} compiled into a scene without it"


def test_adding_a_kind_adds_exactly_its_code():
    d = copy.deepcopy(BASE)
    d["materials"]["gold"] = {"type": "conductor", "material": "Au"}
    d["shapes"][1]["material"] = "gold"
    d["emitters"] = [{"type": "constant", "radiance": 0.1}]
    text = _program_text(d)
    assert "material.conductor" in text and "emitter.constant" in text
    assert "material.dielectric" not in text and "material.plastic" not in text
    # The spec lists the kinds of the materials section, in canonical order.
    assert jaxrt.load_scene(d).spec.material_kinds == ("diffuse", "conductor")


def test_scene_is_a_pytree_of_arrays_and_spec_is_hashable():
    s = jaxrt.load_scene(BASE)
    leaves = jax.tree_util.tree_leaves(s.scene)
    assert leaves and all(isinstance(x, jax.Array) for x in leaves)
    hash(s.spec)
    assert s.spec.material_kinds == ("diffuse",)
    assert s.spec.emitter_kinds == ("area",)
    assert s.spec.n_triangles == 2 + 12 + 2


def test_changing_values_reuses_the_compiled_program():
    first = jaxrt.load_scene(BASE)
    r1 = jaxrt.render(first, progress=False)
    n_programs = len(render_module._compiled)
    d = copy.deepcopy(BASE)
    d["materials"]["grey"]["reflectance"] = [0.9, 0.1, 0.2]
    d["shapes"][2]["emitter"]["radiance"] = [10, 1, 1]
    d["camera"]["look_at"]["origin"] = [1, 3, 4]
    second = jaxrt.load_scene(d)
    assert second.spec == first.spec and hash(second.spec) == hash(first.spec)
    r2 = jaxrt.render(second, progress=False)
    assert len(render_module._compiled) == n_programs and r2.compile_seconds == 0.0
    assert not np.allclose(r1.image, r2.image)  # the new values were used


def test_changing_structure_compiles_a_new_program():
    jaxrt.render(jaxrt.load_scene(BASE), progress=False)
    n_programs = len(render_module._compiled)
    d = copy.deepcopy(BASE)
    d["emitters"] = [{"type": "constant", "radiance": 0.5}]
    s = jaxrt.load_scene(d)
    r = jaxrt.render(s, progress=False)
    assert len(render_module._compiled) == n_programs + 1 and r.compile_seconds > 0
