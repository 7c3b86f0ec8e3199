"""jaxrt.scene.load: the YAML scene format, its built-in shapes and its validation."""

from __future__ import annotations

import math
import os
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from jaxrt import transform as tf
from jaxrt.errors import SceneError
from jaxrt.scene import load_description
from jaxrt.scene import shapes as sh
from jaxrt.scene.load import CONDUCTORS

SCENES = Path(__file__).resolve().parent.parent / "scenes"


# --------------------------------------------------------------------------------------
# helpers


def minimal(**top) -> dict:
    """A valid one-rectangle scene; keyword arguments replace top-level keys."""
    scene = {
        "camera": {"look_at": {"origin": [0, 0, 5], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "materials": {"grey": {"type": "diffuse", "reflectance": 0.5}},
        "shapes": [{"type": "rectangle", "material": "grey"}],
    }
    scene.update(top)
    return scene


def write(tmp_path: Path, scene: dict | str, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(scene if isinstance(scene, str) else yaml.safe_dump(scene, sort_keys=False))
    return path


def load_error(path: Path, key: str, *fragments: str) -> SceneError:
    """Load `path`, expect a SceneError at exactly `key` whose message names the file."""
    with pytest.raises(SceneError) as info:
        load_description(path)
    err = info.value
    assert err.key == key, str(err)
    text = str(err)
    assert path.name in text and key in text
    assert "\n" not in text
    for fragment in fragments:
        assert fragment in text, text
    return err


def geometric_normals(mesh) -> np.ndarray:
    v, f = mesh.vertices, mesh.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def face_centres(mesh) -> np.ndarray:
    return mesh.vertices[mesh.faces].mean(axis=1)


def small_mesh() -> trimesh.Trimesh:
    """A tetrahedron with distinct, easily checked vertex positions."""
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return trimesh.Trimesh(vertices, faces, process=False)


def mesh_scene(file: str, **shape) -> dict:
    return minimal(shapes=[{"type": "mesh", "file": file, "material": "grey", **shape}])


# --------------------------------------------------------------------------------------
# bundled scenes


def test_cornell_box_loads_with_walls_facing_inward():
    scene = load_description(SCENES / "cornell-box.yaml")
    assert [m.name for m in scene.meshes] == [
        "floor",
        "ceiling",
        "back",
        "green-wall",
        "red-wall",
        "small-box",
        "large-box",
        "light",
    ]
    assert sum(len(m.faces) for m in scene.meshes) == 5 * 2 + 2 * 12 + 2
    assert list(scene.materials) == ["white", "red", "green"]
    walls = {m.name: m for m in scene.meshes}
    inward = {
        "floor": [0, 1, 0],
        "ceiling": [0, -1, 0],
        "back": [0, 0, 1],
        "green-wall": [-1, 0, 0],
        "red-wall": [1, 0, 0],
        "light": [0, -1, 0],
    }
    for name, normal in inward.items():
        np.testing.assert_allclose(geometric_normals(walls[name]), [normal] * 2, atol=1e-12)
        np.testing.assert_allclose(walls[name].normals, [normal] * 4, atol=1e-12)
    assert walls["red-wall"].material == "red" and walls["green-wall"].material == "green"
    np.testing.assert_allclose(walls["red-wall"].vertices[:, 0], -1.0, atol=1e-12)
    # The camera looks down -z, so its +x (image left) is world -x: red wall on the left.
    np.testing.assert_allclose(scene.camera.world_from_camera[:3, 0], [-1, 0, 0], atol=1e-12)
    light = walls["light"]
    assert light.emitter is not None and light.emitter.kind == "area"
    np.testing.assert_allclose(light.emitter.params["radiance"], [18.387, 13.9873, 6.75357])
    np.testing.assert_allclose(light.vertices[:, 1], 0.99, atol=1e-12)
    assert scene.emitters == ()
    # The bundled Cornell box is path traced (max_depth 8, the other keys at their defaults).
    assert scene.integrator.kind == "path" and scene.integrator.params["max_depth"] == 8
    assert scene.integrator.params["mis"] == "power" and scene.integrator.params["rr"] == "mitsuba"


def test_cornell_boxes_are_closed_with_outward_normals_inside_the_room():
    scene = load_description(SCENES / "cornell-box.yaml")
    for box in (m for m in scene.meshes if m.name.endswith("box")):
        centre = box.vertices.mean(axis=0)
        outward = np.einsum("ij,ij->i", geometric_normals(box), face_centres(box) - centre)
        assert np.all(outward > 0)
        assert np.all(np.abs(box.vertices[:, [0, 2]]) < 1.0)  # between the walls
        assert box.vertices[:, 1].min() == pytest.approx(
            -1.0, abs=0.011
        )  # on (Mitsuba: 1 cm into) the floor


def test_bunny_scene_loads_the_mesh_scaled_onto_the_floor():
    scene = load_description(SCENES / "bunny.yaml")
    bunny = scene.meshes[0]
    assert bunny.name == "bunny" and len(bunny.faces) == 69451
    assert bunny.normals is None and bunny.uvs is None  # the OBJ has positions only
    assert Path(bunny.source) == (SCENES / "meshes" / "stanford-bunny.obj").resolve()
    lo, hi = (
        bunny.vertices[bunny.faces].reshape(-1, 3).min(0),
        bunny.vertices[bunny.faces].reshape(-1, 3).max(0),
    )
    assert lo[1] == pytest.approx(0.0, abs=1e-3)
    assert hi[1] - lo[1] == pytest.approx(10 * (0.187321 - 0.032987), rel=1e-4)
    assert abs(lo[0] + hi[0]) < 0.01 and abs(lo[2] + hi[2]) < 0.01
    assert [e.kind for e in scene.emitters] == ["constant"]
    assert (SCENES / "meshes" / "LICENSE.md").is_file()
    assert (SCENES / "meshes" / "Stanford-3D-Scanning-Repository_terms.txt").is_file()


def test_spot_scene_loads_its_texture_and_uvs():
    # Needs jaxrt.image_io.read_image (decodes the sRGB PNG to linear float32).
    scene = load_description(SCENES / "spot.yaml")
    spot = scene.meshes[0]
    assert (
        len(spot.faces) == 5856
        and spot.uvs is not None
        and spot.uvs.shape == (len(spot.vertices), 2)
    )
    texture = scene.materials["spot"].params["reflectance"]
    assert texture.pixels.shape == (1024, 1024, 3) and texture.pixels.dtype == np.float32
    assert Path(texture.file).name == "spot_texture.png"
    assert 0.0 <= texture.pixels.min() and texture.pixels.max() <= 1.0


def test_paths_resolve_relative_to_the_scene_file_not_the_cwd(tmp_path, monkeypatch):
    (tmp_path / "deep" / "meshes").mkdir(parents=True)
    small_mesh().export(tmp_path / "deep" / "meshes" / "tet.ply")
    write(tmp_path / "deep", mesh_scene("meshes/tet.ply"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    scene = load_description(Path("..") / "deep" / "scene.yaml")
    np.testing.assert_allclose(scene.meshes[0].vertices, small_mesh().vertices)
    assert scene.file == str((tmp_path / "deep" / "scene.yaml").resolve())
    # Bundled scenes load from any cwd too.
    assert len(load_description(SCENES / "cornell-box.yaml").meshes) == 8


def test_dict_scenes_resolve_paths_against_base_dir(tmp_path):
    small_mesh().export(tmp_path / "tet.obj")
    scene = load_description(mesh_scene("tet.obj"), base_dir=tmp_path)
    assert scene.file == "" and len(scene.meshes[0].faces) == 4


# --------------------------------------------------------------------------------------
# defaults, materials, camera, emitters


def test_defaults_are_the_documented_ones(tmp_path):
    scene = load_description(write(tmp_path, minimal()))
    assert (scene.film.width, scene.film.height, scene.film.spp, scene.film.filter) == (
        256,
        256,
        16,
        "box",
    )
    cam = scene.camera
    assert (cam.kind, cam.fov, cam.fov_axis, cam.near_clip) == ("pinhole", 40.0, "x", 1e-4)
    assert scene.integrator.kind == "ao" and scene.integrator.params == {"distance": math.inf}
    mesh = scene.meshes[0]
    assert mesh.name == "shapes[0]" and mesh.key == "shapes[0]" and mesh.emitter is None
    assert scene.materials["grey"].two_sided is False


def test_yaml_float_spellings_and_inf_are_numbers(tmp_path):
    text = textwrap.dedent("""\
        camera: {near_clip: 1e-3, fov: 45}
        integrator: {type: ao, distance: inf}
        materials: {m: {type: diffuse, reflectance: [1e-1, .5, 0.25]}}
        shapes: [{type: rectangle, material: m}]
        """)
    scene = load_description(write(tmp_path, text))
    assert scene.camera.near_clip == 1e-3 and scene.integrator.params["distance"] == math.inf
    np.testing.assert_allclose(scene.materials["m"].params["reflectance"], [0.1, 0.5, 0.25])


def test_materials_of_every_kind_parse_with_tables_and_defaults(tmp_path):
    materials = {
        "gold": {"type": "conductor", "material": "Au", "roughness": 0.1},
        "custom": {
            "type": "conductor",
            "eta": [0.2, 0.3, 0.4],
            "k": 3,
            "specular_reflectance": 0.9,
        },
        "mirror": {"type": "conductor"},
        "glass": {"type": "dielectric", "int_ior": "diamond", "two_sided": True},
        "water": {"type": "dielectric", "int_ior": 1.33, "ext_ior": "Air", "roughness": 0.05},
        "shiny": {"type": "plastic", "reflectance": [0.1, 0.2, 0.3]},
    }
    scene = load_description(
        write(
            tmp_path,
            minimal(
                materials=materials,
                shapes=[{"type": "rectangle", "material": name} for name in materials],
            ),
        )
    )
    m = scene.materials
    np.testing.assert_allclose(m["gold"].params["eta"], CONDUCTORS["Au"][0])
    np.testing.assert_allclose(m["gold"].params["k"], [3.9832, 2.3857, 1.6032])
    assert m["gold"].params["roughness"] == 0.1
    np.testing.assert_allclose(m["gold"].params["specular_reflectance"], [1, 1, 1])
    np.testing.assert_allclose(m["custom"].params["k"], [3, 3, 3])
    np.testing.assert_allclose(m["mirror"].params["eta"], [0, 0, 0])
    np.testing.assert_allclose(m["mirror"].params["k"], [1, 1, 1])
    assert m["glass"].params == {"int_ior": 2.419, "ext_ior": 1.000277, "roughness": 0.0}
    assert m["glass"].two_sided is True and m["glass"].key == "materials.glass"
    assert m["water"].params["ext_ior"] == 1.000277
    assert m["shiny"].params["int_ior"] == 1.49 and m["shiny"].kind == "plastic"


def test_inline_materials_are_registered_under_the_shape_key(tmp_path):
    scene = load_description(
        write(
            tmp_path,
            minimal(shapes=[{"type": "cube", "material": {"type": "diffuse", "reflectance": 0.2}}]),
        )
    )
    assert scene.meshes[0].material == "shapes[0].material"
    assert scene.materials["shapes[0].material"].kind == "diffuse"


def test_thinlens_camera_with_ngon_aperture(tmp_path):
    camera = {
        "type": "thinlens",
        "fov": 30,
        "fov_axis": "y",
        "aperture_radius": 0.05,
        "focus_distance": 4,
        "aperture": {"type": "ngon", "blades": 5, "rotation": 12},
        "transform": [{"translate": [0, 0, -4]}],
    }
    cam = load_description(write(tmp_path, minimal(camera=camera))).camera
    assert (cam.kind, cam.aperture, cam.blades, cam.aperture_rotation) == (
        "thinlens",
        "ngon",
        5,
        12.0,
    )
    assert (cam.aperture_radius, cam.focus_distance, cam.fov_axis) == (0.05, 4.0, "y")
    np.testing.assert_allclose(cam.world_from_camera, tf.translate([0, 0, -4]))


def test_point_directional_and_constant_emitters(tmp_path):
    emitters = [
        {"type": "point", "position": [1, 2, 3], "intensity": 5},
        {"type": "directional", "direction": [0, -2, 0], "irradiance": [1, 2, 3]},
        {"type": "constant", "radiance": 0.5},
    ]
    scene = load_description(write(tmp_path, minimal(emitters=emitters)))
    point, sun, sky = scene.emitters
    np.testing.assert_allclose(point.params["intensity"], [5, 5, 5])
    np.testing.assert_allclose(sun.params["direction"], [0, -1, 0])
    assert sky.kind == "constant" and sun.key == "emitters[1]"


def test_overrides_replace_values_before_validation(tmp_path):
    path = write(tmp_path, minimal())
    scene = load_description(
        path, overrides={"film.spp": 64, "integrator.type": "normals", "shapes[0].type": "cube"}
    )
    assert (
        scene.film.spp == 64
        and scene.integrator.kind == "normals"
        and len(scene.meshes[0].faces) == 12
    )
    with pytest.raises(SceneError) as info:
        load_description(path, overrides={"shapes[3].material": "grey"})
    assert info.value.key == "shapes[3].material"
    with pytest.raises(SceneError) as info:
        load_description(path, overrides={"film.spp": 0})
    assert info.value.key == "film.spp"


def test_a_null_override_removes_a_key_or_a_list_item(tmp_path):
    """``--set KEY=null`` (issue 28, item 16): the key goes (its default returns), a
    list item goes and later ones move up; removing what is not there is an error."""
    shapes = [{"type": "rectangle", "material": "grey"}, {"type": "cube", "material": "grey"}]
    path = write(tmp_path, minimal(film={"width": 32, "height": 8}, integrator={"type": "path", "max_depth": 3}, shapes=shapes))
    assert load_description(path).film.width == 32
    scene = load_description(path, overrides={"film.width": None, "shapes[0]": None, "integrator.max_depth": None})
    assert scene.film.width == 256 and scene.film.height == 8  # the documented default
    assert len(scene.meshes) == 1 and len(scene.meshes[0].faces) == 12  # the cube moved up
    assert scene.integrator.params["max_depth"] == 8
    with pytest.raises(SceneError, match="no such key to remove") as info:
        load_description(path, overrides={"film.nosuch": None})
    assert info.value.key == "film.nosuch"
    with pytest.raises(SceneError, match=r"no list item \[2\]"):
        load_description(path, overrides={"shapes[2]": None})


def test_switching_the_integrators_type_drops_the_files_keys_of_the_old_type(tmp_path):
    """``--set integrator.type=normals`` on a path-traced scene once failed with
    "unknown key 'max_depth'" (issue 28, item 11); a key the overrides set
    themselves is still refused, with the type it was refused for."""
    path = write(tmp_path, minimal(integrator={"type": "path", "max_depth": 3, "rr": "off"}))
    assert load_description(path, overrides={"integrator.type": "normals"}).integrator.kind == "normals"
    assert load_description(path, overrides={"integrator.type": "ao"}).integrator.params == {"distance": np.inf}
    with pytest.raises(SceneError, match="unknown key 'max_depth'.*for type 'ao'") as info:
        load_description(path, overrides={"integrator.type": "ao", "integrator.max_depth": 3})
    assert info.value.key == "integrator.max_depth"
    # In the file itself a key of another type is still an error.
    load_error(write(tmp_path, minimal(integrator={"type": "ao", "max_depth": 3}), "bad.yaml"), "integrator.max_depth", "for type 'ao'")


# --------------------------------------------------------------------------------------
# built-in shapes, transforms and orientation


def test_rectangle_spans_the_unit_square_with_normal_plus_z():
    r = sh.rectangle()
    np.testing.assert_array_equal(r.vertices.min(0), [-1, -1, 0])
    np.testing.assert_array_equal(r.vertices.max(0), [1, 1, 0])
    assert r.faces.shape == (2, 3)
    np.testing.assert_allclose(geometric_normals(r), [[0, 0, 1]] * 2)
    np.testing.assert_allclose(r.normals, [[0, 0, 1]] * 4)
    np.testing.assert_allclose(r.uvs, (r.vertices[:, :2] + 1) / 2)


def test_cube_spans_minus_one_to_one_with_outward_normals():
    c = sh.cube()
    assert c.faces.shape == (12, 3) and c.vertices.shape == (24, 3)
    np.testing.assert_array_equal(np.abs(c.vertices), 1.0)
    n = geometric_normals(c)
    centres = face_centres(c)
    np.testing.assert_allclose(n, np.where(np.abs(centres) == 1.0, centres, 0.0), atol=1e-12)
    np.testing.assert_allclose(c.normals[c.faces[:, 0]], n, atol=1e-12)
    assert c.uvs.min() == 0.0 and c.uvs.max() == 1.0


@pytest.mark.parametrize("subdivisions", [0, 2, 4])
def test_sphere_vertices_lie_at_the_radius_with_unit_radial_normals(tmp_path, subdivisions):
    shape = {
        "type": "sphere",
        "center": [1, 2, 3],
        "radius": 0.5,
        "subdivisions": subdivisions,
        "material": "grey",
    }
    s = load_description(write(tmp_path, minimal(shapes=[shape]))).meshes[0]
    assert len(s.faces) == 20 * 4**subdivisions and s.uvs is None
    offset = s.vertices - [1, 2, 3]
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), 0.5, rtol=1e-12)
    np.testing.assert_allclose(s.normals, offset / 0.5, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", geometric_normals(s), face_centres(s) - [1, 2, 3]) > 0)


def test_shape_transforms_are_applied_in_list_order(tmp_path):
    ops = [
        {"scale": [2, 1, 1]},
        {"rotate": {"axis": [1, 0, 0], "angle": 90}},
        {"translate": [0, 0, 5]},
    ]
    mesh = load_description(
        write(
            tmp_path, minimal(shapes=[{"type": "rectangle", "material": "grey", "transform": ops}])
        )
    ).meshes[0]
    m = tf.translate([0, 0, 5]) @ tf.rotate([1, 0, 0], 90) @ tf.scale([2, 1, 1])
    np.testing.assert_allclose(
        mesh.vertices, tf.transform_points(m, sh.rectangle().vertices), atol=1e-12
    )
    np.testing.assert_allclose(mesh.vertices[0], [-2, 0, 4], atol=1e-12)
    np.testing.assert_allclose(mesh.normals, [[0, -1, 0]] * 4, atol=1e-12)  # +z rotated to -y


def test_matrix_transform_accepts_flat_and_nested_forms(tmp_path):
    flat = [1, 0, 0, 1, 0, 1, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1]
    nested = [flat[0:4], flat[4:8], flat[8:12], flat[12:16]]
    for form in (flat, nested):
        mesh = load_description(
            write(
                tmp_path,
                minimal(
                    shapes=[
                        {"type": "rectangle", "material": "grey", "transform": [{"matrix": form}]}
                    ]
                ),
            )
        ).meshes[0]
        np.testing.assert_allclose(mesh.vertices, sh.rectangle().vertices + [1, 2, 3])


def test_flip_normals_reverses_winding_and_negates_normals(tmp_path):
    mesh = load_description(
        write(
            tmp_path,
            minimal(shapes=[{"type": "rectangle", "material": "grey", "flip_normals": True}]),
        )
    ).meshes[0]
    np.testing.assert_allclose(geometric_normals(mesh), [[0, 0, -1]] * 2)
    np.testing.assert_allclose(mesh.normals, [[0, 0, -1]] * 4)


def test_mirror_transform_keeps_closed_meshes_outward(tmp_path):
    shapes = [
        {"type": "cube", "material": "grey", "transform": [{"scale": [-1, 2, 1]}]},
        {"type": "rectangle", "material": "grey", "transform": [{"scale": [-1, 1, 1]}]},
    ]
    cube, rect = load_description(write(tmp_path, minimal(shapes=shapes))).meshes
    n = geometric_normals(cube)
    assert np.all(np.einsum("ij,ij->i", n, face_centres(cube)) > 0)
    np.testing.assert_allclose(cube.normals[cube.faces[:, 0]], n, atol=1e-12)
    # Mirroring a rectangle within its own plane leaves its front side at +z.
    np.testing.assert_allclose(geometric_normals(rect), [[0, 0, 1]] * 2)
    np.testing.assert_allclose(rect.normals, [[0, 0, 1]] * 4)


def test_normals_use_the_inverse_transpose_under_nonuniform_scale(tmp_path):
    shape = {
        "type": "sphere",
        "subdivisions": 2,
        "material": "grey",
        "transform": [{"scale": [3, 1, 0.5]}],
    }
    s = load_description(write(tmp_path, minimal(shapes=[shape]))).meshes[0]
    # An ellipsoid x^2/9 + y^2 + z^2/0.25 = 1 has normals along (x/9, y, z/0.25).
    expected = s.vertices / [9.0, 1.0, 0.25]
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(s.normals, expected, atol=1e-12)


# --------------------------------------------------------------------------------------
# mesh files


@pytest.mark.parametrize("ext", ["obj", "ply", "glb"])
def test_mesh_formats_load_vertex_positions_in_order(tmp_path, ext):
    small_mesh().export(tmp_path / f"tet.{ext}")
    mesh = load_description(write(tmp_path, mesh_scene(f"tet.{ext}"))).meshes[0]
    np.testing.assert_allclose(mesh.vertices, small_mesh().vertices, atol=1e-6)
    np.testing.assert_array_equal(mesh.faces, small_mesh().faces)
    assert Path(mesh.source).name == f"tet.{ext}"


def test_obj_vertex_normals_and_uvs_are_kept_only_when_present(tmp_path):
    (tmp_path / "plain.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "full.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 2\nf 1/1/1 2/2/1 3/3/1\n"
    )
    plain, full = load_description(
        write(
            tmp_path,
            minimal(
                shapes=[
                    {"type": "mesh", "file": "plain.obj", "material": "grey"},
                    {
                        "type": "mesh",
                        "file": "full.obj",
                        "material": "grey",
                        "transform": [{"translate": [0, 0, 1]}],
                    },
                ]
            ),
        )
    ).meshes
    assert plain.normals is None and plain.uvs is None
    np.testing.assert_allclose(full.normals, [[0, 0, 1]] * 3)  # renormalised
    np.testing.assert_allclose(full.uvs, [[0, 0], [1, 0], [0, 1]])
    np.testing.assert_allclose(full.vertices[:, 2], 1.0)


def test_multi_mesh_glb_is_concatenated_with_node_transforms(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(small_mesh(), node_name="a")
    scene.add_geometry(small_mesh(), node_name="b", transform=tf.translate([10, 0, 0]))
    scene.export(tmp_path / "two.glb")
    mesh = load_description(write(tmp_path, mesh_scene("two.glb"))).meshes[0]
    assert mesh.faces.shape == (8, 3) and mesh.vertices.shape == (8, 3)
    xs = np.sort(mesh.vertices[:, 0])
    np.testing.assert_allclose(xs, [0, 0, 0, 1, 10, 10, 10, 11], atol=1e-6)


# --------------------------------------------------------------------------------------
# bad input: one test per case, each checking the file name and the exact key path


def test_unknown_top_level_key_suggests_the_closest(tmp_path):
    scene = minimal()
    scene["camra"] = scene.pop("camera")
    load_error(
        write(tmp_path, scene), "camra", "did you mean 'camera'", "allowed keys: camera, film"
    )


def test_unknown_nested_key_is_located_and_suggested(tmp_path):
    shapes = [{"type": "rectangle", "material": "grey"}] * 2 + [
        {
            "type": "cube",
            "material": "grey",
            "transform": [{"translate": [0, 0, 0]}, {"rotate": {"axis": [0, 1, 0], "angel": 30}}],
        }
    ]
    load_error(
        write(tmp_path, minimal(shapes=shapes)),
        "shapes[2].transform[1].rotate.angel",
        "did you mean 'angle'",
        "allowed keys: axis, angle",
    )


def test_wrong_type_for_a_rotation_angle(tmp_path):
    shapes = [{"type": "rectangle", "material": "grey"}] * 2 + [
        {
            "type": "cube",
            "material": "grey",
            "transform": [
                {"translate": [0, 0, 0]},
                {"rotate": {"axis": [0, 1, 0], "angle": "thirty"}},
            ],
        }
    ]
    load_error(
        write(tmp_path, minimal(shapes=shapes)),
        "shapes[2].transform[1].rotate.angle",
        "expected a number, got 'thirty'",
    )


def test_wrong_type_for_a_vector(tmp_path):
    shapes = [{"type": "cube", "material": "grey", "transform": [{"translate": "abc"}]}]
    load_error(
        write(tmp_path, minimal(shapes=shapes)),
        "shapes[0].transform[0].translate",
        "expected a list of 3 numbers, got 'abc'",
    )


def test_vector_with_wrong_length(tmp_path):
    emitters = [{"type": "point", "position": [1, 2], "intensity": 1}]
    load_error(
        write(tmp_path, minimal(emitters=emitters)),
        "emitters[0].position",
        "expected a list of 3 numbers, got [1, 2]",
    )


def test_yaml_yes_is_a_boolean_not_a_number(tmp_path):
    text = yaml.safe_dump(minimal()).replace("camera:\n", "camera:\n  fov: yes\n", 1)
    load_error(
        write(tmp_path, text), "camera.fov", "expected a number, got a boolean (true)", "yes/no"
    )


def test_yaml_yes_is_not_an_integer(tmp_path):
    load_error(
        write(tmp_path, minimal(film={"spp": True})), "film.spp", "positive integer", "boolean"
    )


def test_number_for_a_boolean_flag(tmp_path):
    shapes = [{"type": "rectangle", "material": "grey", "flip_normals": 1}]
    load_error(
        write(tmp_path, minimal(shapes=shapes)),
        "shapes[0].flip_normals",
        "expected true or false, got 1",
    )


def test_zero_film_size(tmp_path):
    load_error(write(tmp_path, minimal(film={"width": 0})), "film.width", "positive integer, got 0")


def test_fractional_sample_count(tmp_path):
    load_error(write(tmp_path, minimal(film={"spp": 2.5})), "film.spp", "positive integer, got 2.5")


def test_negative_sphere_radius(tmp_path):
    shapes = [{"type": "sphere", "radius": -1, "material": "grey"}]
    load_error(write(tmp_path, minimal(shapes=shapes)), "shapes[0].radius", "> 0, got -1")


def test_zero_scale(tmp_path):
    shapes = [{"type": "cube", "material": "grey", "transform": [{"scale": [1, 0, 1]}]}]
    load_error(write(tmp_path, minimal(shapes=shapes)), "shapes[0].transform[0].scale", "non-zero")


def test_singular_matrix(tmp_path):
    shapes = [
        {
            "type": "cube",
            "material": "grey",
            "transform": [{"matrix": [1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}],
        }
    ]
    load_error(write(tmp_path, minimal(shapes=shapes)), "shapes[0].transform", "singular")


def test_projective_matrix(tmp_path):
    shapes = [
        {
            "type": "cube",
            "material": "grey",
            "transform": [{"matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1]}],
        }
    ]
    load_error(
        write(tmp_path, minimal(shapes=shapes)), "shapes[0].transform[0].matrix", "bottom row"
    )


def test_two_keys_in_one_transform_operation(tmp_path):
    shapes = [
        {"type": "cube", "material": "grey", "transform": [{"translate": [0, 0, 0], "scale": 2}]}
    ]
    load_error(write(tmp_path, minimal(shapes=shapes)), "shapes[0].transform[0]", "exactly one of")


def test_non_finite_number(tmp_path):
    text = yaml.safe_dump(
        minimal(
            shapes=[
                {
                    "type": "cube",
                    "material": "grey",
                    "transform": [{"translate": [0, "NAN_HERE", 0]}],
                }
            ]
        )
    )
    text = text.replace("NAN_HERE", ".nan")
    load_error(
        write(tmp_path, text), "shapes[0].transform[0].translate[1]", "finite number, got nan"
    )


def test_infinite_rgb_component(tmp_path):
    materials = {"grey": {"type": "diffuse", "reflectance": [0.5, float("inf"), 0.5]}}
    load_error(
        write(tmp_path, minimal(materials=materials)),
        "materials.grey.reflectance[1]",
        "finite number",
    )


def test_negative_rgb_component(tmp_path):
    shapes = [
        {
            "type": "rectangle",
            "material": "grey",
            "emitter": {"type": "area", "radiance": [1, -2, 1]},
        }
    ]
    load_error(
        write(tmp_path, minimal(shapes=shapes)), "shapes[0].emitter.radiance[1]", ">= 0, got -2"
    )


def test_unknown_material_name_lists_the_defined_ones(tmp_path):
    materials = {"grey": {"type": "diffuse"}, "gold": {"type": "conductor", "material": "Au"}}
    shapes = [{"type": "rectangle", "material": "grey"}, {"type": "cube", "material": "golf"}]
    load_error(
        write(tmp_path, minimal(materials=materials, shapes=shapes)),
        "shapes[1].material",
        "unknown material 'golf'",
        "did you mean 'gold'",
        "defined materials: grey, gold",
    )


def test_missing_required_shape_key(tmp_path):
    load_error(
        write(tmp_path, minimal(shapes=[{"type": "cube"}])),
        "shapes[0].material",
        "missing required key",
    )


def test_unknown_shape_type(tmp_path):
    shapes = [{"type": "sphre", "material": "grey"}]
    load_error(write(tmp_path, minimal(shapes=shapes)), "shapes[0].type", "did you mean 'sphere'")


def test_unknown_conductor_name(tmp_path):
    materials = {"grey": {"type": "conductor", "material": "Gold"}}
    load_error(
        write(tmp_path, minimal(materials=materials)),
        "materials.grey.material",
        "Au, Ag, Cu, Al, Cr",
    )


def test_unknown_ior_name(tmp_path):
    materials = {"grey": {"type": "dielectric", "int_ior": "diamnd"}}
    load_error(
        write(tmp_path, minimal(materials=materials)),
        "materials.grey.int_ior",
        "unknown IOR name",
        "did you mean 'diamond'",
    )


def test_key_of_another_material_kind(tmp_path):
    materials = {"grey": {"type": "diffuse", "roughness": 0.1}}
    load_error(
        write(tmp_path, minimal(materials=materials)),
        "materials.grey.roughness",
        "allowed keys: type, reflectance, two_sided",
    )


def test_thin_lens_key_on_a_pinhole_camera(tmp_path):
    camera = {"aperture_radius": 0.1}
    load_error(
        write(tmp_path, minimal(camera=camera)), "camera.aperture_radius", "need type: thinlens"
    )


def test_camera_with_both_transform_and_look_at(tmp_path):
    camera = {
        "transform": [],
        "look_at": {"origin": [0, 0, 0], "target": [0, 0, 1], "up": [0, 1, 0]},
    }
    load_error(write(tmp_path, minimal(camera=camera)), "camera.look_at", "not both")


def test_camera_transform_with_scale(tmp_path):
    camera = {"transform": [{"scale": 2}]}
    load_error(write(tmp_path, minimal(camera=camera)), "camera.transform", "rigid")


def test_degenerate_look_at(tmp_path):
    camera = {"look_at": {"origin": [1, 1, 1], "target": [1, 1, 1], "up": [0, 1, 0]}}
    load_error(write(tmp_path, minimal(camera=camera)), "camera.look_at", "coincide")


def test_area_emitter_in_the_emitters_list(tmp_path):
    load_error(
        write(tmp_path, minimal(emitters=[{"type": "area", "radiance": 1}])),
        "emitters[0].type",
        "attach to shapes",
    )


def test_point_emitter_on_a_shape(tmp_path):
    shapes = [
        {"type": "rectangle", "material": "grey", "emitter": {"type": "point", "intensity": 1}}
    ]
    load_error(
        write(tmp_path, minimal(shapes=shapes)), "shapes[0].emitter.type", "top-level emitters list"
    )


def test_two_constant_emitters(tmp_path):
    emitters = [{"type": "constant", "radiance": 1}, {"type": "constant", "radiance": 2}]
    load_error(write(tmp_path, minimal(emitters=emitters)), "emitters[1]", "at most one environment")


def test_duplicate_shape_names(tmp_path):
    shapes = [
        {"type": "cube", "material": "grey", "name": "box"},
        {"type": "cube", "material": "grey", "name": "box"},
    ]
    load_error(
        write(tmp_path, minimal(shapes=shapes)), "shapes[1].name", "already used by shapes[0]"
    )


def test_missing_mesh_file_names_the_path(tmp_path):
    load_error(
        write(tmp_path, mesh_scene("meshes/nope.obj")),
        "shapes[0].file",
        str(tmp_path / "meshes" / "nope.obj"),
        "does not exist",
    )


def test_unreadable_mesh_file(tmp_path):
    (tmp_path / "folder.obj").mkdir()
    load_error(
        write(tmp_path, mesh_scene("folder.obj")),
        "shapes[0].file",
        "folder.obj",
        "not a regular file",
    )


@pytest.mark.parametrize(
    "face, fragments",
    [
        ("f 1 2 7", ("line 5: face index 7 names no vertex", "the file has 4")),
        ("f 1 2 -9", ("line 5: face index -9", "expected -4..-1")),
        ("f 1 2 0", ("line 5: face index 0", "start at 1")),  # trimesh took 0 as the last vertex
        ("f 1 2 x", ("line 5: face index 'x' is not an integer",)),
    ],
)
def test_an_obj_face_index_that_names_no_vertex_names_its_line(tmp_path, face, fragments):
    """Issue 28 (item 11): trimesh reported its own 0-based IndexError."""
    (tmp_path / "bad.obj").write_text(f"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n{face}\n")
    load_error(write(tmp_path, mesh_scene("bad.obj")), "shapes[0].file", "bad.obj", *fragments)


def test_an_obj_face_may_name_a_vertex_defined_after_it(tmp_path):
    (tmp_path / "ahead.obj").write_text("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n")
    assert len(load_description(write(tmp_path, mesh_scene("ahead.obj"))).meshes[0].faces) == 1


def test_unsupported_mesh_extension(tmp_path):
    (tmp_path / "tet.xyz").write_text("0 0 0\n")
    load_error(
        write(tmp_path, mesh_scene("tet.xyz")),
        "shapes[0].file",
        "unsupported extension",
        ".obj, .ply",
    )


@pytest.mark.parametrize("ext", ["glb", "ply"])
def test_mesh_trimesh_cannot_parse(tmp_path, ext):
    (tmp_path / f"junk.{ext}").write_bytes(b"\x00garbage\xff" * 20)
    load_error(
        write(tmp_path, mesh_scene(f"junk.{ext}")),
        "shapes[0].file",
        f"junk.{ext}",
        "could not parse",
    )


def test_mesh_file_without_triangles(tmp_path):
    (tmp_path / "empty.obj").write_text("# nothing here\nv 0 0 0\n")
    load_error(
        write(tmp_path, mesh_scene("empty.obj")), "shapes[0].file", "empty.obj", "no triangles"
    )


def test_nan_vertex_coordinates_name_the_mesh_and_count(tmp_path):
    (tmp_path / "nan.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 inf 1\nf 1 2 3\nf 2 3 4\n")
    load_error(
        write(tmp_path, mesh_scene("nan.obj")),
        "shapes[0].file",
        "nan.obj",
        "2 vertex(es) with NaN or Inf",
    )


def test_out_of_range_indices(tmp_path):
    header = "ply\nformat ascii 1.0\nelement vertex 3\n"
    header += "property float x\nproperty float y\nproperty float z\n"
    body = (
        "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
    )
    (tmp_path / "oob.ply").write_text(header + body + "3 0 1 2\n3 0 1 7\n")
    load_error(
        write(tmp_path, mesh_scene("oob.ply")),
        "shapes[0].file",
        "oob.ply",
        "1 triangle(s)",
        "out of range",
    )


def test_degenerate_triangles_are_dropped_with_a_warning(tmp_path):
    (tmp_path / "degen.obj").write_text(
        # one good triangle, one collinear, one with a repeated index
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n"
    )
    path = write(tmp_path, mesh_scene("degen.obj"))
    with pytest.warns(
        UserWarning, match=r"dropped 2 degenerate \(zero-area\) triangle\(s\) from .*degen\.obj"
    ) as rec:
        mesh = load_description(path).meshes[0]
    assert "shapes[0].file" in str(rec[0].message) and path.name in str(rec[0].message)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])


def test_mesh_with_only_degenerate_triangles(tmp_path):
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n")
    load_error(
        write(tmp_path, mesh_scene("flat.obj")), "shapes[0].file", "flat.obj", "no valid triangle"
    )


def test_empty_shape_list(tmp_path):
    load_error(write(tmp_path, minimal(shapes=[])), "shapes", "no shapes")


def test_missing_shapes_key(tmp_path):
    scene = minimal()
    del scene["shapes"]
    load_error(write(tmp_path, scene), "shapes", "missing required key")


def test_yaml_syntax_error_reports_the_line(tmp_path):
    text = "camera: {fov: 40}\nmaterials:\n  grey: {type: diffuse\nshapes: []\n"
    err = load_error(write(tmp_path, text), "line 4, column 7", "YAML syntax error")
    assert err.file == str(tmp_path / "scene.yaml")


def test_duplicate_yaml_keys_are_rejected(tmp_path):
    text = "camera: {fov: 40}\nfilm: {spp: 4}\nfilm: {spp: 8}\nshapes: []\n"
    load_error(write(tmp_path, text), "line 3, column 1", "duplicate key 'film'")


def test_top_level_must_be_a_mapping(tmp_path):
    with pytest.raises(SceneError) as info:
        load_description(write(tmp_path, "- camera\n- shapes\n"))
    assert "scene.yaml" in str(info.value) and "top level of a scene must be a mapping" in str(
        info.value
    )


def test_missing_texture_file(tmp_path):
    materials = {"grey": {"type": "diffuse", "reflectance": {"texture": "tex/albedo.png"}}}
    load_error(
        write(tmp_path, minimal(materials=materials)),
        "materials.grey.reflectance.texture",
        "albedo.png",
        "does not exist",
    )


def test_textured_material_on_a_mesh_without_uvs(tmp_path):
    from PIL import Image

    Image.new("RGB", (4, 2), (255, 128, 0)).save(tmp_path / "albedo.png")
    materials = {"grey": {"type": "diffuse", "reflectance": {"texture": "albedo.png"}}}
    shapes = [{"type": "rectangle", "material": "grey"}, {"type": "sphere", "material": "grey"}]
    load_error(
        write(tmp_path, minimal(materials=materials, shapes=shapes)),
        "shapes[1].material",
        "uses a texture",
        "has no UVs",
    )


def test_scene_file_that_does_not_exist(tmp_path):
    with pytest.raises(SceneError, match="nothere.yaml: scene file does not exist"):
        load_description(tmp_path / "nothere.yaml")


def test_loading_is_warning_free_for_the_bundled_scenes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in ("cornell-box", "bunny"):
            load_description(SCENES / f"{name}.yaml")
    assert os.path.isfile(SCENES / "meshes" / "stanford-bunny.obj")


def test_the_complete_example_in_the_docs_loads(tmp_path):
    from PIL import Image

    doc = (SCENES.parent / "docs" / "scene-format.md").read_text()
    example = doc.split("## Complete example", 1)[1].split("```yaml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "textures").mkdir()
    Image.new("RGB", (8, 8), (200, 200, 200)).save(tmp_path / "textures" / "checker.png")
    (tmp_path / "meshes").mkdir()
    bunny = SCENES / "meshes" / "stanford-bunny.obj"
    (tmp_path / "meshes" / "stanford-bunny.obj").symlink_to(bunny)
    scene = load_description(write(tmp_path, example))
    assert [m.name for m in scene.meshes] == ["floor", "bunny", "ball", "crate", "light"]
    assert scene.camera.kind == "thinlens" and scene.camera.aperture == "ngon"
    assert [e.kind for e in scene.emitters] == ["point", "directional", "constant"]
    assert len(scene.materials) == 7
