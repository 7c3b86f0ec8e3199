"""``light_selection: uniform_emitter``: every emitter equally likely, as Mitsuba 3
chooses, with an emissive shape's triangles sharing its probability by area.

The table's pmf is checked against hand-computed shares; a render under it against
the analytic irradiance of two lights of different kinds; and the Mitsuba importer
against Mitsuba's rule (one share per emitter, whatever its triangle count).
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

import jaxrt
from jaxrt.lights.selection import AREA, ENVIRONMENT, POINT


def _write_obj(path, triangles):
    """An OBJ of separate triangles (each its own three vertices)."""
    lines = [f"v {x} {y} {z}" for tri in triangles for (x, y, z) in tri]
    lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(len(triangles))]
    path.write_text("\n".join(lines) + "\n")
    return path


# Two triangles of one OBJ light, areas 0.5 and 1.5 (facing -z, towards the floor).
OBJ_TRIANGLES = [
    [(0, 0, 2), (0, 1, 2), (1, 0, 2)],
    [(2, 0, 2), (2, 1, 2), (5, 0, 2)],
]


def _scene(tmp_path, selection):
    obj = _write_obj(tmp_path / "light.obj", OBJ_TRIANGLES)
    return {
        "camera": {"fov": 40, "look_at": {"origin": [0, 0, 5], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": 4, "height": 4},
        "integrator": {"type": "path", "max_depth": 2, "light_selection": selection},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.5}},
        "shapes": [
            {"type": "rectangle", "material": "m", "transform": [{"scale": 4}]},
            {"type": "mesh", "file": str(obj), "material": "m", "emitter": {"type": "area", "radiance": 1}},
            {
                "type": "rectangle",
                "material": "m",
                "emitter": {"type": "area", "radiance": 2},
                "transform": [{"rotate": {"axis": [1, 0, 0], "angle": 180}}, {"translate": [0, 0, 3]}],
            },
        ],
        "emitters": [{"type": "point", "position": [0, 0, 1], "intensity": 1}],
    }


def _slots(table):
    return list(zip(np.asarray(table.kind).tolist(), np.asarray(table.index).tolist()))


def test_uniform_emitter_gives_each_emitter_one_share_split_by_area(tmp_path):
    table = jaxrt.load_scene(_scene(tmp_path, "uniform_emitter")).scene.lights
    # Slots: the OBJ's two triangles, the rectangle's two, then the point light.
    kind = np.asarray(table.kind)
    assert kind.tolist() == [AREA] * 4 + [POINT]
    # Three emitters, 1/3 each; the OBJ's third split 0.5 : 1.5 by area, the
    # rectangle's evenly (its triangles are equal).
    expected = [1 / 3 * 0.25, 1 / 3 * 0.75, 1 / 6, 1 / 6, 1 / 3]
    np.testing.assert_allclose(np.asarray(table.pmf), expected, rtol=1e-6)
    # MIS looks a triangle's pmf up through its slot: the same numbers.
    slot_of = np.asarray(table.area_slot_of_triangle)
    index = np.asarray(table.index)
    for s in range(4):
        assert slot_of[index[s]] == s
    # "uniform" is pbrt's per-slot choice: the same table, every slot 1/5.
    uniform = jaxrt.load_scene(_scene(tmp_path, "uniform")).scene.lights
    assert _slots(uniform) == _slots(table)
    np.testing.assert_allclose(np.asarray(uniform.pmf), np.full(5, 0.2), rtol=1e-6)


def test_unknown_selection_is_a_clear_error(tmp_path):
    with pytest.raises(jaxrt.SceneError, match="light_selection"):
        jaxrt.load_scene(_scene(tmp_path, "per_emitter"))


def test_render_under_uniform_emitter_matches_two_lights_analytic_irradiance():
    """A red fan disk light of 64 triangles (radius R, radiance L, distance d on its
    axis) and a green point light (intensity I, at distance h on the same axis) over
    a small diffuse receiver of albedo a facing both: radiance a E / pi with
    E_red = pi L R^2 / (R^2 + d^2) and E_green = I / h^2.  Under uniform_emitter NEE
    picks the point light with 1/2 (under uniform it would be 1/65)."""
    radius, d, le, a, intensity, h = 0.5, 1.0, 2.0, 0.5, 0.3, 0.4
    scene = {
        "camera": {"fov": 2, "look_at": {"origin": [0, 0, 0.5], "target": [0, 0, 1], "up": [0, 1, 0]}},
        "film": {"width": 8, "height": 8},
        "integrator": {"type": "path", "max_depth": 2, "light_selection": "uniform_emitter"},
        "materials": {"m": {"type": "diffuse", "reflectance": a}},
        "shapes": [
            {
                "type": "disk",
                "segments": 64,
                "material": "m",
                "emitter": {"type": "area", "radiance": [le, 0, 0]},
                "transform": [{"scale": radius}],
            },
            {
                "type": "rectangle",
                "material": "m",
                "transform": [{"scale": 0.03}, {"rotate": {"axis": [1, 0, 0], "angle": 180}}, {"translate": [0, 0, d]}],
            },
        ],
        "emitters": [{"type": "point", "position": [0, 0, d - h], "intensity": [0, intensity, 0]}],
    }
    loaded = jaxrt.load_scene(scene)
    pmf = np.asarray(loaded.scene.lights.pmf)
    assert pmf.size == 65 and pmf[-1] == pytest.approx(0.5) and pmf[:-1] == pytest.approx(0.5 / 64)
    r = jaxrt.render(loaded, spp=64, seed=3, progress=False)
    expected = np.asarray([a * le * radius**2 / (radius**2 + d**2), a * intensity / h**2 / math.pi, 0.0])
    n = r.image.shape[0] * r.image.shape[1]
    mean = r.image.mean(axis=(0, 1))
    se = np.sqrt(r.variance.sum(axis=(0, 1))) / n
    # The receiver's corners sit 0.04 off the axis: E falls there by < 0.2 % (disk)
    # and < 1.1 % (point: cos / r^2 at 0.04 / 0.4), hence the bias allowance.
    allowance = np.asarray([2e-3, 1.1e-2, 0.0]) * expected
    assert np.all(np.abs(mean - expected) <= 4.5 * se + allowance), (mean, expected, se)


def test_mitsuba_import_counts_a_rectangle_light_as_one_emitter(tmp_path):
    """Mitsuba chooses uniformly among emitters: a rectangle light (two triangles)
    beside a constant sky is picked with 1/2, its triangles 1/4 each."""
    xml = tmp_path / "scene.xml"
    xml.write_text(
        textwrap.dedent(
            """\
            <?xml version="1.0"?>
            <scene version="3.0.0">
                <sensor type="perspective"><float name="fov" value="45"/>
                    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
                    <rfilter type="box"/></film>
                </sensor>
                <shape type="rectangle"><bsdf type="diffuse"/></shape>
                <shape type="rectangle">
                    <transform name="to_world"><translate z="2"/></transform>
                    <emitter type="area"><rgb name="radiance" value="1"/></emitter>
                </shape>
                <emitter type="constant"><rgb name="radiance" value="0.5"/></emitter>
            </scene>
            """
        )
    )
    table = jaxrt.load_scene(str(xml)).scene.lights
    assert np.asarray(table.kind).tolist() == [AREA, AREA, ENVIRONMENT]
    np.testing.assert_allclose(np.asarray(table.pmf), [0.25, 0.25, 0.5], rtol=1e-6)
