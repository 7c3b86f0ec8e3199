"""The BVH walk's schedule (jaxrt/bvh/traverse.py): its tail phases (once the batch
runs dry, the rays still walking move into fewer slots) and its node visits per
step.  Neither may change an answer: every hit, distance and barycentric coordinate
is bit-identical to the plain walk, for closest-hit and occlusion queries, on
batches whose rays take very different numbers of steps (some start inside the
mesh, some miss its box, some have empty intervals)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
import trimesh

from jaxrt.bvh.traverse import _traverse, bvh_from_triangles
from jaxrt.testing.brute_force import brute_force_closest_hit


@pytest.fixture(scope="module")
def batch():
    rng = np.random.default_rng(11)
    sphere = trimesh.creation.icosphere(subdivisions=3)
    soup = rng.uniform(-1, 1, size=(600, 1, 3)) + rng.normal(scale=0.2, size=(600, 3, 3))
    tris = np.concatenate([sphere.vertices[sphere.faces], soup]).astype(np.float32)
    n = 3000
    origins = rng.uniform(-2.5, 2.5, size=(n, 3)).astype(np.float32)
    dirs = rng.normal(size=(n, 3)).astype(np.float32)
    t_max = np.full(n, np.inf, np.float32)
    t_max[::7] = rng.uniform(0.0, 1.0, size=t_max[::7].shape)  # short rays (shadow-like)
    t_max[5::13] = -1.0  # empty intervals: they never take a slot
    return bvh_from_triangles(tris), tris, origins, dirs, t_max


def _walk(batch, any_hit, tail, node_visits=None):
    bvh, _, o, d, t_max = batch
    return _traverse(
        bvh, jnp.asarray(o), jnp.asarray(d), jnp.zeros(len(o)), jnp.asarray(t_max),
        any_hit=any_hit, slots=512, steps_per_refill=4, tail_slots=tail, node_visits=node_visits,
    )


@pytest.mark.parametrize("tail", [(128,), (256, 64, 16), (511,)], ids=str)
@pytest.mark.parametrize("any_hit", [False, True], ids=["closest", "occluded"])
def test_tail_phases_change_no_answer(batch, any_hit, tail):
    plain = _walk(batch, any_hit, ())
    tailed = _walk(batch, any_hit, tail)
    for a, b in zip(plain[:4], tailed[:4]):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # The plain walk itself against brute force (hit or miss, and the distance), so
    # that agreement above cannot be two walks sharing one mistake.
    if not any_hit:
        _, tris, o, d, t_max = batch
        ref = brute_force_closest_hit(tris, o, d, 0.0, t_max)
        hit = np.asarray(plain[1]) >= 0
        np.testing.assert_array_equal(hit, np.asarray(ref.prim) >= 0)
        np.testing.assert_allclose(np.asarray(plain[0])[hit], np.asarray(ref.t)[hit], rtol=1e-6)


@pytest.mark.parametrize("any_hit", [False, True], ids=["closest", "occluded"])
def test_node_visits_per_step_change_no_answer_and_cut_steps(batch, any_hit):
    """A slot visits a second (third) node in a step when the first queued no leaf:
    the same answers as one visit per step, in fewer loop trips."""
    one = _walk(batch, any_hit, (), node_visits=1)
    trips = [int(one[4])]
    for visits in (2, 3):
        more = _walk(batch, any_hit, (), node_visits=visits)
        for a, b in zip(one[:4], more[:4]):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        trips.append(int(more[4]))
    # Box tests outnumber triangle tests several times over on this batch, so a
    # second visit must save trips, and a third more still.
    assert trips[0] > trips[1] > trips[2], trips
