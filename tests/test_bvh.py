"""BVH build, threaded layout and traversal, checked against brute force.

Every mesh gets 10^5 rays of six kinds: aimed at random surface points, random lines,
axis-aligned and zero-component directions, exactly through vertices, exactly through
edges, and starting on the surface.  Brute force uses the same watertight triangle
test, so any disagreement is the BVH's; the only mismatch allowed is a tie (two
triangles hit at exactly the same t, e.g. through a shared edge).
"""

from __future__ import annotations

import pathlib
import zlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxrt.bvh.build import build_bvh
from jaxrt.bvh.layout import N_OCTANTS, preorder, threaded_nodes
from jaxrt.bvh.query import closest_hit, occluded
from jaxrt.bvh.traverse import bvh_from_triangles
from jaxrt.testing.brute_force import brute_force_closest_hit
from jaxrt.testing.rays import box_grid, pairwise_t, query_rays

DATA = pathlib.Path(__file__).resolve().parents[1] / "scenes" / "meshes"
N_RAYS = 100_000
# Brute force over the 69k-triangle bunny is 7e9 ray/triangle tests for 10^5 rays,
# 160 s of the suite on 2 cores.  The bunny stays (it is the realistic mesh), with
# 2 * 10^4 rays: every ray kind of query_rays keeps thousands of rays, and the tie
# fractions the test bounds (< 1 %) are still measured to a few tenths of a percent.
RAYS_PER_MESH: dict[str, int] = {"bunny": 20_000}


def _brute_force(tris, origins, dirs, t_min=0.0, t_max=np.inf):
    """The reference, in blocks of 256 rays x 256 triangles instead of the default
    2048 x 256: less padding of the rays grouped by dominant axis, and temporaries
    that stay in cache (0.6-0.85x the time, measured on these meshes and ray sets).
    The blocks only partition the work (each ray is its own row; ties go to the
    lowest triangle index across blocks as within one), so the hits are the default
    blocks' bit for bit (checked on every mesh and ray set here)."""
    return brute_force_closest_hit(tris, origins, dirs, t_min, t_max, ray_block=256, tri_block=256)


def _bunny_path() -> pathlib.Path:
    # Bundled with the scenes (scenes/meshes/LICENSE.md); a missing file fails the test.
    return DATA / "stanford-bunny.obj"


def _meshes() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    sphere = trimesh.creation.icosphere(subdivisions=3)
    soup_centres = rng.uniform(-1, 1, size=(2000, 1, 3))
    soup = soup_centres + rng.normal(scale=0.15, size=(2000, 3, 3))
    bunny = trimesh.load(_bunny_path(), force="mesh", process=False)
    return {
        "sphere": sphere.vertices[sphere.faces].astype(np.float32),
        "soup": soup.astype(np.float32),
        "box": box_grid(),
        "bunny": bunny.vertices[bunny.faces].astype(np.float32),
    }


MESHES = _meshes()
CLOSED_MESHES = ("sphere", "box")


@pytest.fixture(scope="module", params=list(MESHES))
def case(request):
    tris = MESHES[request.param]
    origins, dirs, slices = query_rays(tris, RAYS_PER_MESH.get(request.param, N_RAYS), seed=zlib.crc32(request.param.encode()))
    bvh = bvh_from_triangles(tris, leaf_size=4)
    hit = closest_hit(bvh, jnp.asarray(origins), jnp.asarray(dirs))
    ref = _brute_force(tris, origins, dirs)
    return request.param, tris, origins, dirs, slices, bvh, hit, ref


def test_closest_hit_matches_brute_force_except_ties(case):
    name, tris, origins, dirs, slices, bvh, hit, ref = case
    t, prim = np.asarray(hit.t), np.asarray(hit.prim)
    rt, rprim = np.asarray(ref.t), np.asarray(ref.prim)
    assert (prim >= 0).mean() > 0.25, "the ray set should hit often"
    np.testing.assert_array_equal(prim >= 0, rprim >= 0, err_msg=f"{name}: hit/miss disagree")
    # Same t everywhere, bitwise: the same test on the same triangle, or a tie.
    np.testing.assert_array_equal(t, rt, err_msg=f"{name}: t disagrees")
    same = prim == rprim
    np.testing.assert_array_equal(np.asarray(hit.b1)[same], np.asarray(ref.b1)[same])
    np.testing.assert_array_equal(np.asarray(hit.b2)[same], np.asarray(ref.b2)[same])
    # Watertightness: aimed from outside at a vertex or an edge point of a closed
    # mesh, a ray must hit something.
    if name in CLOSED_MESHES:
        for kind in ("vertex", "edge"):
            s = slices[kind]
            assert (prim[s] >= 0).all(), f"{name}: {(prim[s] < 0).sum()} {kind} rays leaked through"
    # Ties are rare outside the rays aimed exactly at vertices and edges.
    for kind in ("aimed", "random", "surface"):
        s = slices[kind]
        assert (prim[s] != rprim[s]).mean() < 0.01, f"{name}: too many ties for {kind} rays"


def test_ties_are_real_ties(case):
    """Where BVH and brute force pick different triangles, the BVH's triangle is hit
    at exactly the reference t too."""
    name, tris, origins, dirs, slices, bvh, hit, ref = case
    prim, rprim = np.asarray(hit.prim), np.asarray(ref.prim)
    differ = np.nonzero(prim != rprim)[0][:2000]
    if differ.size == 0:
        return
    # Each differing ray against only the triangle the BVH chose (ray i, triangle i).
    own = np.asarray(pairwise_t(tris[prim[differ]], origins[differ], dirs[differ]))
    np.testing.assert_array_equal(own, np.asarray(ref.t)[differ], err_msg=name)


def test_walk_test_pieces_equal_the_full_triangle_test(case):
    """The walk's one-output distance test (hit_distance: +inf outside the triangle,
    the interval left to the caller) and the barycentrics it computes once per ray
    after the walk are the full test's answers bit for bit: same hits, same t, same
    b1 and b2, on every ray kind of this mesh against a triangle it hits or grazes."""
    name, tris, origins, dirs, slices, bvh, hit, ref = case
    # 20000 of the rays, all kinds, the same count for every mesh: one compile.
    rng = np.random.default_rng(5)
    rows = np.sort(rng.choice(len(origins), 20_000, replace=False))
    origins, dirs, prim = origins[rows], dirs[rows], np.asarray(ref.prim)[rows]
    # Each ray against the triangle brute force found, or a random one on a miss.
    pick = np.where(prim >= 0, prim, rng.integers(0, len(tris), prim.shape))
    t_min = np.where(np.arange(len(pick)) % 5 == 0, 0.5, 0.0).astype(np.float32)  # some cut by t_min
    (h, t, b1, b2), dist, (c1, c2), (all_pairs, all_pairs_ref) = jax.tree_util.tree_map(
        np.asarray, _test_pieces(jnp.asarray(tris[pick]), jnp.asarray(origins), jnp.asarray(dirs), jnp.asarray(t_min))
    )
    assert h.mean() > 0.2, "the pairs should hit often"
    # The brute-force reference's every-pair form (component-major triangles) is
    # hit_distance on every pair.
    assert np.isfinite(all_pairs_ref).any()
    np.testing.assert_array_equal(all_pairs, all_pairs_ref, err_msg=name)
    np.testing.assert_array_equal((dist >= t_min) & (dist < np.inf), h, err_msg=name)
    np.testing.assert_array_equal(dist[h], t[h], err_msg=name)
    np.testing.assert_array_equal(c1[h], b1[h], err_msg=name)
    np.testing.assert_array_equal(c2[h], b2[h], err_msg=name)


@jax.jit
def _test_pieces(tris, o, d, t_min):
    """(intersect_triangles, hit_distance, barycentrics) of ray i against triangle i,
    and pairwise_hit_distance of the first 256 rays against the first 256 triangles
    with hit_distance broadcast over the same pairs."""
    from jaxrt.bvh.triangle import (
        ShearedRay,
        barycentrics,
        hit_distance,
        intersect_triangles,
        pairwise_hit_distance,
        permute_axes,
        shear_ray,
    )  # fmt: skip

    ray = shear_ray(o, d)
    t3 = tris.reshape(-1, 3, 3)
    tri = jnp.concatenate([permute_axes(t3[:, i], ray.kz) for i in range(3)], axis=-1)
    full = intersect_triangles(tri, ray, t_min, jnp.full(t_min.shape, jnp.inf))
    head = ShearedRay(kz=None, origin=ray.origin[:256], shear=ray.shear[:256])
    broadcast = ShearedRay(kz=None, origin=head.origin[:, None], shear=head.shear[:, None])
    pairs = (pairwise_hit_distance(tri[:256].T, head), hit_distance(tri[None, :256], broadcast))
    return full, hit_distance(tri, ray), barycentrics(tri, ray), pairs


def test_occlusion_matches_brute_force(case):
    name, tris, origins, dirs, slices, bvh, hit, ref = case
    rt = np.asarray(ref.t)
    # Every query below is the whole ray set with a t_max array, so the three share
    # one compiled program (a 4096-ray query was a second one per mesh); the rays
    # past the first n keep t_max = inf and are checked against the reference too.
    o_all, d_all = jnp.asarray(origins), jnp.asarray(dirs)

    def occluded_with(t_max_head):
        """occluded() of every ray, with t_max_head for the first rays and inf for
        the rest, which must be occluded exactly where the reference hits."""
        k = len(t_max_head)
        t_max = np.full(len(origins), np.inf, np.float32)
        t_max[:k] = t_max_head
        occ = np.asarray(occluded(bvh, o_all, d_all, 0.0, jnp.asarray(t_max)))
        np.testing.assert_array_equal(occ[k:], np.isfinite(rt[k:]), err_msg=name)
        return occ[:k]

    occluded_with(np.zeros(0, np.float32))  # every ray at t_max = inf
    # With t_max just below / above the closest hit the answer flips accordingly.
    n = 4096
    o, d, t_hit = origins[:n], dirs[:n], rt[:n]
    finite = np.isfinite(t_hit) & (t_hit > 1e-3)
    below = np.where(finite, np.nextafter(t_hit, -np.inf), 1.0).astype(np.float32)
    occ = occluded_with(below)
    ref_below = np.asarray(_brute_force(tris, o, d, 0.0, below).prim) >= 0
    np.testing.assert_array_equal(occ, ref_below)
    above = np.where(finite, np.nextafter(t_hit, np.inf), 1.0).astype(np.float32)
    occ = occluded_with(above)
    assert occ[finite].all()


def test_build_is_a_valid_tree():
    tris = MESHES["bunny"]
    for leaf_size in (1, 2, 4, 8):
        b = build_bvh(tris, leaf_size=leaf_size)
        leaf = b.left < 0
        assert b.prim_count[leaf].max() <= leaf_size
        assert np.array_equal(np.sort(b.prim_order), np.arange(len(tris)))
        # Leaves partition the primitive order.
        starts = np.sort(b.prim_start[leaf])
        assert np.array_equal(np.cumsum(np.r_[0, b.prim_count[leaf][np.argsort(b.prim_start[leaf])]])[:-1], starts)
        # Children lie inside their parent; leaves bound their triangles.
        inner = np.nonzero(~leaf)[0]
        for child in (b.left[inner], b.right[inner]):
            assert (b.lo[child] >= b.lo[inner]).all() and (b.hi[child] <= b.hi[inner]).all()
        for i in np.nonzero(leaf)[0][:2000]:
            t = tris[b.prim_order[b.prim_start[i] : b.prim_start[i] + b.prim_count[i]]].reshape(-1, 3)
            assert (t >= b.lo[i]).all() and (t <= b.hi[i]).all()


def test_threaded_layout_is_a_preorder_for_every_octant():
    tris = MESHES["sphere"]
    b = build_bvh(tris, leaf_size=2)
    rows = threaded_nodes(b)
    ints = rows.view(np.int32)
    m = b.n_nodes
    for o in range(N_OCTANTS):
        pre, miss = preorder(b, o)
        assert np.array_equal(np.sort(pre), np.arange(m))
        # Walking hit links without culling visits every row of the octant once, and
        # every miss link points past the subtree (forward).
        block = ints[o * m : (o + 1) * m]
        miss_local = np.where(block[:, 6] < 0, m, block[:, 6] - o * m)
        assert (miss_local > np.arange(m)).all()
        # Always descending (i + 1) for inner rows, jumping from leaves, reaches all.
        seen, i = 0, 0
        while i != m:
            seen += 1
            i = i + 1 if block[i, 7] == 0 else miss_local[i]
        assert seen == m


def test_degenerate_inputs_build():
    # Identical centroids cannot be split by SAH: the median fallback must still
    # produce leaves within leaf_size.
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], dtype=np.float32)
    b = build_bvh(np.repeat(tri, 37, axis=0), leaf_size=4)
    assert b.prim_count[b.left < 0].max() <= 4
    one = bvh_from_triangles(tri)
    h = closest_hit(one, jnp.array([[0.2, 0.2, 1.0]]), jnp.array([[0.0, 0.0, -1.0]]))
    assert int(h.prim[0]) == 0 and float(h.t[0]) == pytest.approx(1.0)
    np.testing.assert_allclose([float(h.b1[0]), float(h.b2[0])], [0.2, 0.2], atol=1e-6)
    # A zero direction hits nothing; a ray behind the triangle misses.
    h = closest_hit(one, jnp.array([[0.2, 0.2, 1.0], [0.2, 0.2, 1.0]]), jnp.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    assert (np.asarray(h.prim) == -1).all() and np.isinf(np.asarray(h.t)).all()


def test_sharding_over_host_devices_changes_nothing():
    """closest_hit splits batches over host devices (tests run with 2); the result
    must equal one unsharded traversal, including a batch that needs padding."""
    from jaxrt.bvh.traverse import _traverse

    assert jax.local_device_count() >= 2, "the suite should run with several host devices"
    tris = MESHES["sphere"]
    origins, dirs, _ = query_rays(tris, 5001, seed=3)
    bvh = bvh_from_triangles(tris)
    o, d = jnp.asarray(origins), jnp.asarray(dirs)
    sharded = closest_hit(bvh, o, d)
    t, prim, b1, b2, _ = _traverse(
        bvh, o, d, jnp.zeros(len(o)), jnp.full(len(o), jnp.inf), any_hit=False, slots=4096, steps_per_refill=4
    )
    np.testing.assert_array_equal(np.asarray(sharded.prim), np.asarray(prim))
    np.testing.assert_array_equal(np.asarray(sharded.t), np.asarray(t))
    np.testing.assert_array_equal(np.asarray(sharded.b1), np.asarray(b1))


def test_materialize_survives_xla_and_changes_no_value():
    """jaxrt.xla.fusion.materialize must reach the compiled program as a
    conditional (else XLA fuses per-ray setup into every per-triangle test: see its
    docstring); an identity cond, or a predicate read from an integer, is folded
    away by XLA.  The values pass through unchanged."""
    from jaxrt.bvh.triangle_list import list_query, triangle_list
    from jaxrt.xla.fusion import materialize

    x = jnp.linspace(-1.0, 1.0, 64).reshape(16, 4)
    k = jnp.arange(16, dtype=jnp.int32)

    def f(x, k):
        k2, y = materialize((k, jnp.sqrt(jnp.abs(x))))  # an integer leaf first
        return y * k2[:, None].astype(jnp.float32)

    assert " conditional(" in jax.jit(f).lower(x, k).compile().as_text()
    plain = jax.jit(lambda x, k: jnp.sqrt(jnp.abs(x)) * k[:, None].astype(jnp.float32))
    np.testing.assert_array_equal(np.asarray(jax.jit(f)(x, k)), np.asarray(plain(x, k)))
    tris = np.array([[[0, 0, 1], [1, 0, 1], [0, 1, 1]]], np.float32)
    tl = triangle_list(tris)
    o, d = jnp.zeros((8, 3)), jnp.tile(jnp.array([[0.2, 0.2, 1.0]]), (8, 1))
    query = jax.jit(lambda o, d: list_query(tl, o, d, jnp.zeros(8), jnp.full(8, jnp.inf), True))
    assert " conditional(" in query.lower(o, d).compile().as_text()
    assert bool(np.all(np.asarray(query(o, d))))
