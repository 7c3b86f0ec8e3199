"""The split structure (jaxrt.bvh.split): a scene's few-triangle shapes in a triangle
list beside a BVH of its meshes.  Its hits must be the reference brute force's over
all the triangles (the same watertight test), its primitive ids the scene's, and
load_scene must pick it only where it applies; a render through it must be the
render through the plain BVH."""

from __future__ import annotations

import pathlib

import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

import jaxrt
from jaxrt.bvh.query import closest_hit, occluded
from jaxrt.bvh.split import SplitTriangles, split_triangles
from jaxrt.bvh.traverse import BVH
from jaxrt.bvh.triangle_list import TriangleList
from jaxrt.testing.brute_force import brute_force_closest_hit
from jaxrt.testing.rays import pairwise_t, query_rays

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _room():
    """A sphere mesh (320 triangles) on a floor, beside a wall (two rectangles, the
    list's part) and a cube (12 triangles, also the list's), the list's triangles
    interleaved with the mesh's in the input order so that the id mapping matters."""
    ball = trimesh.creation.icosphere(subdivisions=2)
    ball = (ball.vertices[ball.faces] * 0.5 + [0.0, 0.5, 0.0]).astype(np.float32)
    floor = np.array([[[-3, 0, -3], [3, 0, -3], [3, 0, 3]], [[-3, 0, -3], [3, 0, 3], [-3, 0, 3]]], np.float32)
    wall = np.array([[[-3, 0, -2], [3, 0, -2], [3, 3, -2]], [[-3, 0, -2], [3, 3, -2], [-3, 3, -2]]], np.float32)
    box = trimesh.creation.box(extents=(0.4, 0.4, 0.4))
    cube = (box.vertices[box.faces] + [1.2, 0.2, 0.5]).astype(np.float32)
    tris = np.concatenate([floor, ball[:160], wall, cube, ball[160:]])
    simple = np.concatenate([np.ones(2), np.zeros(160), np.ones(2 + 12), np.zeros(160)]).astype(bool)
    return tris, simple


TRIS, SIMPLE = _room()


@pytest.fixture(scope="module")
def case():
    o, d, _ = query_rays(TRIS, 12000, seed=5)
    return o, d, split_triangles(TRIS, SIMPLE), brute_force_closest_hit(TRIS, o, d)


def test_closest_hit_is_the_reference_brute_force(case):
    o, d, split, ref = case
    hit = closest_hit(split, jnp.asarray(o), jnp.asarray(d))
    t, prim, rprim = np.asarray(hit.t), np.asarray(hit.prim), np.asarray(ref.prim)
    assert (prim >= 0).mean() > 0.25
    # Both parts were hit: the ids come from both mappings.
    assert SIMPLE[prim[prim >= 0]].any() and (~SIMPLE[prim[prim >= 0]]).any()
    np.testing.assert_array_equal(prim >= 0, rprim >= 0)
    np.testing.assert_array_equal(t, np.asarray(ref.t))  # the same test: bit for bit
    same = prim == rprim
    np.testing.assert_array_equal(np.asarray(hit.b1)[same], np.asarray(ref.b1)[same])
    np.testing.assert_array_equal(np.asarray(hit.b2)[same], np.asarray(ref.b2)[same])
    # A different triangle only at a tie: the one reported is hit at the same t.
    differ = np.nonzero(~same)[0]
    assert differ.size < 0.01 * len(prim), differ.size
    np.testing.assert_array_equal(np.asarray(pairwise_t(TRIS[prim[differ]], o[differ], d[differ])), t[differ])


def test_occlusion_is_the_reference_brute_force_within_each_interval(case):
    o, d, split, ref = case
    # Intervals ending before, at and after the nearest hit, and empty ones.
    rng = np.random.default_rng(9)
    t_ref = np.asarray(ref.t)
    t_max = np.where(np.isfinite(t_ref), t_ref * rng.choice([0.5, 1.0, 1.5], len(t_ref)), 10.0).astype(np.float32)
    t_max[::17] = -1.0
    got = np.asarray(occluded(split, jnp.asarray(o), jnp.asarray(d), 0.0, jnp.asarray(t_max)))
    # hits count for t < t_max: the reference's nearest hit decides.
    np.testing.assert_array_equal(got, t_ref < t_max)
    assert got.any() and (~got).any()


def test_split_needs_triangles_on_both_sides():
    with pytest.raises(ValueError, match="both sides"):
        split_triangles(TRIS, np.zeros(len(TRIS), bool))
    with pytest.raises(ValueError, match="both sides"):
        split_triangles(TRIS, np.ones(len(TRIS), bool))


def _scene(shapes):
    return {
        "camera": {"fov": 40, "look_at": {"origin": [0, 1.5, 5], "target": [0, 0.5, 0], "up": [0, 1, 0]}},
        "film": {"width": 16, "height": 16, "spp": 4},
        "integrator": {"type": "path", "max_depth": 4},
        "materials": {"m": {"type": "diffuse", "reflectance": 0.6}},
        "shapes": shapes,
        "emitters": [{"type": "point", "position": [1, 3, 2], "intensity": 8}, {"type": "constant", "radiance": 0.2}],
    }


BUNNY = {"type": "mesh", "file": str(ROOT / "scenes" / "meshes" / "stanford-bunny.obj"), "material": "m"}
FLOOR = {"type": "rectangle", "material": "m", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 3}]}


def test_load_scene_splits_only_a_bvh_scene_with_few_triangle_shapes():
    split = jaxrt.load_scene(_scene([BUNNY, FLOOR])).scene.accel
    assert isinstance(split, SplitTriangles) and isinstance(split.mesh, BVH) and isinstance(split.simple, TriangleList)
    assert split.simple.size == 2  # the floor
    assert isinstance(jaxrt.load_scene(_scene([BUNNY, FLOOR]), accel="bvh").scene.accel, BVH)
    assert isinstance(jaxrt.load_scene(_scene([BUNNY])).scene.accel, BVH)  # nothing to split off
    assert isinstance(jaxrt.load_scene(_scene([FLOOR, {**FLOOR, "transform": []}])).scene.accel, TriangleList)


def test_render_through_the_split_is_the_render_through_the_bvh():
    # The same estimator with the same random numbers; the hits are the same but for
    # ties at exactly equal t, which a differently built BVH may break another way
    # (rays through the bunny's shared edges), and the film's float order.
    images = {}
    for accel in ("auto", "bvh"):
        cs = jaxrt.load_scene(_scene([BUNNY, FLOOR]), accel=accel)
        images[accel] = np.asarray(jaxrt.render(cs, seed=2, progress=False).image)
    assert images["auto"].mean() > 0.02
    np.testing.assert_allclose(images["auto"], images["bvh"], rtol=1e-4, atol=1e-5)
