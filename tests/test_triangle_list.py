"""The triangle list (jaxrt.bvh.triangle_list): every ray against every triangle,
the structure small scenes get instead of a BVH.  Its hits must be the reference
brute force's (the same watertight test) and the BVH's, and a render through it must
be the render through the BVH."""

from __future__ import annotations

import pathlib

import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.bvh import triangle_list as tl_module
from jaxrt.bvh.query import closest_hit, occluded
from jaxrt.bvh.split import SplitTriangles
from jaxrt.bvh.traverse import BVH, bvh_from_triangles
from jaxrt.bvh.triangle_list import MAX_TRIANGLES, TriangleList, triangle_list
from jaxrt.testing.brute_force import brute_force_closest_hit
from jaxrt.testing.rays import box_grid, query_rays

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _soup(n=60, seed=7):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-1, 1, (n, 1, 3)) + rng.normal(scale=0.3, size=(n, 3, 3))).astype(np.float32)


# "few" is below ANY_HIT_BUFFER_BELOW, whose shadow rays take the buffered path.
MESHES = {"box": box_grid(2), "soup": _soup(), "few": _soup(14, 5), "one": _soup(1, 3)}


@pytest.fixture(scope="module", params=list(MESHES))
def case(request):
    tris = MESHES[request.param]
    o, d, slices = query_rays(tris, 6000, seed=11)
    return request.param, tris, o, d, slices, triangle_list(tris), brute_force_closest_hit(tris, o, d)


def test_closest_hit_is_the_reference_brute_force(case):
    name, tris, o, d, slices, tl, ref = case
    hit = closest_hit(tl, jnp.asarray(o), jnp.asarray(d))
    prim, rprim = np.asarray(hit.prim), np.asarray(ref.prim)
    assert (prim >= 0).mean() > (0.02 if name == "one" else 0.25), name
    # The same test in the same order of triangles: the same answer bit for bit,
    # ties included (both take the lowest index).
    np.testing.assert_array_equal(prim, rprim, err_msg=name)
    np.testing.assert_array_equal(np.asarray(hit.t), np.asarray(ref.t), err_msg=name)
    np.testing.assert_array_equal(np.asarray(hit.b1), np.asarray(ref.b1), err_msg=name)
    np.testing.assert_array_equal(np.asarray(hit.b2), np.asarray(ref.b2), err_msg=name)
    if name == "box":  # closed: rays aimed at vertices and edges cannot leak
        for kind in ("vertex", "edge"):
            assert (prim[slices[kind]] >= 0).all(), kind


def test_agrees_with_the_bvh(case):
    name, tris, o, d, slices, tl, ref = case
    hit = closest_hit(tl, jnp.asarray(o), jnp.asarray(d))
    bvh_hit = closest_hit(bvh_from_triangles(tris), jnp.asarray(o), jnp.asarray(d))
    # Equal t everywhere; the triangle may differ only at a tie (equal t).
    np.testing.assert_array_equal(np.asarray(hit.t), np.asarray(bvh_hit.t), err_msg=name)
    same = np.asarray(hit.prim) == np.asarray(bvh_hit.prim)
    assert same.mean() > 0.97, name


def test_occluded_and_interval_ends(case):
    name, tris, o, d, slices, tl, ref = case
    rt = np.asarray(ref.t)
    np.testing.assert_array_equal(np.asarray(occluded(tl, jnp.asarray(o), jnp.asarray(d))), np.isfinite(rt))
    finite = np.isfinite(rt) & (rt > 1e-3)
    below = np.where(finite, np.nextafter(rt, -np.inf), 1.0).astype(np.float32)
    above = np.where(finite, np.nextafter(rt, np.inf), 1.0).astype(np.float32)
    occ_below = np.asarray(occluded(tl, jnp.asarray(o), jnp.asarray(d), 0.0, jnp.asarray(below)))
    np.testing.assert_array_equal(occ_below, np.asarray(brute_force_closest_hit(tris, o, d, 0.0, below).prim) >= 0)
    assert np.asarray(occluded(tl, jnp.asarray(o), jnp.asarray(d), 0.0, jnp.asarray(above)))[finite].all()
    # t_min past the closest hit: the closest hit is then the next one, if any.
    t_min = np.where(finite, np.nextafter(rt, np.inf), 0.0).astype(np.float32)
    nxt = closest_hit(tl, jnp.asarray(o), jnp.asarray(d), jnp.asarray(t_min))
    ref_next = brute_force_closest_hit(tris, o, d, t_min)
    np.testing.assert_array_equal(np.asarray(nxt.t), np.asarray(ref_next.t))


def test_chunked_batches_and_degenerate_rays(monkeypatch):
    tris = MESHES["soup"]
    o, d, _ = query_rays(tris, 1000, seed=5)
    d[:7] = 0.0  # zero directions hit nothing
    tl = triangle_list(tris)
    whole = closest_hit(tl, jnp.asarray(o), jnp.asarray(d))
    assert np.all(np.asarray(whole.prim[:7]) == -1) and np.all(np.isinf(np.asarray(whole.t[:7])))
    # Batches larger than a chunk (here 128 rays, 1000 = 7 x 128 + 104) are split,
    # padded and joined back in order.
    monkeypatch.setattr(tl_module, "CHUNK_RAYS", 128)
    chunked = closest_hit(tl, jnp.asarray(o), jnp.asarray(d), shard=False)
    for a, b in zip((whole.t, whole.prim, whole.b1, whole.b2), (chunked.t, chunked.prim, chunked.b1, chunked.b2)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(
        np.asarray(occluded(tl, jnp.asarray(o), jnp.asarray(d), shard=False)), np.asarray(whole.prim) >= 0
    )
    with pytest.raises(ValueError, match="at least one"):
        triangle_list(np.zeros((0, 3, 3)))


def test_scene_compile_picks_the_structure_by_size():
    cornell = ROOT / "scenes" / "cornell-box.yaml"
    auto = jaxrt.load_scene(cornell, width=8, height=8)
    assert isinstance(auto.scene.accel, TriangleList) and auto.scene.accel.size <= MAX_TRIANGLES
    assert isinstance(jaxrt.load_scene(cornell, width=8, height=8, accel="bvh").scene.accel, BVH)
    bunny = ROOT / "scenes" / "bunny.yaml"
    # The bunny's BVH, with its floor and light rectangles in a list beside it (jaxrt.bvh.split;
    # tests/test_split_triangles.py), unless the BVH is asked for.
    auto = jaxrt.load_scene(bunny, width=8, height=8).scene.accel
    assert isinstance(auto, SplitTriangles) and isinstance(auto.mesh, BVH) and auto.simple.size == 4
    assert isinstance(jaxrt.load_scene(bunny, width=8, height=8, accel="bvh").scene.accel, BVH)
    with pytest.raises(ValueError, match="accel"):
        jaxrt.load_scene(cornell, width=8, height=8, accel="kd-tree")


def test_render_through_the_list_is_the_render_through_the_bvh():
    # The same estimator with the same random numbers: only ties between triangles
    # at exactly equal t (rays through the box's shared edges) and the float order of
    # the film additions can differ, so the images agree to float rounding.  A 16 x 16
    # film, the size tests/test_experiment.py renders this box at, so the list's
    # program is the one compiled there; 9 spp keep the 2304 paths of a 24 x 24 film
    # at 4 spp (a path that went another way would still move its pixel far beyond
    # the tolerance).
    cornell = ROOT / "scenes" / "cornell-box.yaml"
    images = {}
    for accel in ("list", "bvh"):
        cs = jaxrt.load_scene(cornell, width=16, height=16, accel=accel)
        images[accel] = np.asarray(jaxrt.render(cs, spp=9, seed=3, progress=False).image)
    assert images["list"].mean() > 0.05
    np.testing.assert_allclose(images["list"], images["bvh"], rtol=1e-4, atol=1e-5)
