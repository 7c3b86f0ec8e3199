"""The BSDF dispatch over a batch of mixed materials: lanes ordered by kind and run in
chunks (jaxrt.integrators.bsdf_dispatch) must give each lane exactly what its own
material's BSDF gives it, whatever the chunk boundaries, and carry gradients.

The reference is the plain vectorised dispatch: every kind's BSDF evaluated on every
lane, each lane taking its own kind's row.  Chunks of 64 lanes over 1000 lanes put
several kind boundaries inside chunks, padding in the last chunk, and chunks of one
kind only.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.bsdfs import BY_KIND
from jaxrt.integrators import bsdf_dispatch as dispatch

N = 1000
CHUNK = 64

SCENE = {
    "camera": {"fov": 40, "look_at": {"origin": [0, 1, 4], "target": [0, 0, 0], "up": [0, 1, 0]}},
    "film": {"width": 8, "height": 8, "spp": 1},
    "integrator": {"type": "path", "max_depth": 3},
    "materials": {
        "white": {"type": "diffuse", "reflectance": [0.7, 0.6, 0.5]},
        "gold": {"type": "conductor", "material": "Au", "roughness": 0.2},
        "mirror": {"type": "conductor", "material": "Ag", "roughness": 0.0},
        "glass": {"type": "dielectric", "int_ior": 1.5},
        "rough-plastic": {"type": "plastic", "reflectance": [0.1, 0.3, 0.7], "roughness": 0.3},
        "plastic": {"type": "plastic", "reflectance": [0.5, 0.2, 0.1], "roughness": 0.0},
    },
    "shapes": [
        {"type": "rectangle", "material": name, "transform": [{"translate": [i, 0, 0]}]}
        for i, name in enumerate(["white", "gold", "mirror", "glass", "rough-plastic", "plastic"])
    ],
    "emitters": [{"type": "constant", "radiance": 1}],
}


@pytest.fixture(scope="module")
def batch():
    cs = jaxrt.load_scene(SCENE)
    assert len(cs.spec.material_kinds) == 4
    rng = np.random.default_rng(3)
    n_materials = cs.scene.materials.kind.shape[0]
    material = jnp.asarray(rng.integers(0, n_materials, N), jnp.int32)
    shaded = jnp.asarray(rng.random(N) < 0.8)
    wi = rng.normal(size=(N, 3))
    wi[:, 2] = np.abs(wi[:, 2]) * np.where(rng.random(N) < 0.9, 1, -1)  # some from inside (glass)
    wi = jnp.asarray(wi / np.linalg.norm(wi, axis=1, keepdims=True), jnp.float32)
    wo = rng.normal(size=(N, 3))
    wo[:, 2] = np.abs(wo[:, 2])
    wo = jnp.asarray(wo / np.linalg.norm(wo, axis=1, keepdims=True), jnp.float32)
    uv = jnp.asarray(rng.random((N, 2)), jnp.float32)
    u_lobe = jnp.asarray(rng.random(N), jnp.float32)
    u = jnp.asarray(rng.random((N, 2)), jnp.float32)
    return cs, material, shaded, uv, wi, wo, u_lobe, u


@pytest.fixture(autouse=True)
def small_chunks(monkeypatch):
    monkeypatch.setattr(dispatch, "CHUNK", CHUNK)


# Jitted like the code under test (op by op, the sort and the per-kind references
# compiled a hundred small programs a test).
_kind_order = jax.jit(dispatch.kind_order, static_argnums=1)


def _reference(cs, material, shaded, per_kind):
    """Each kind's result on every lane; each shaded lane takes its kind's, others 0."""
    kind_of = np.asarray(cs.scene.materials.kind)[np.asarray(material)]
    out = None
    for i, kind in enumerate(cs.spec.material_kinds):
        result = [np.asarray(x) for x in jax.jit(per_kind, static_argnums=0)(kind)]
        if out is None:
            out = [np.zeros_like(x) for x in result]
        mine = (kind_of == i) & np.asarray(shaded)
        for o, r in zip(out, result):
            o[mine] = r[mine]
    return out


def test_kind_order_groups_lanes_by_kind_stably_with_unshaded_lanes_last(batch):
    cs, material, shaded, *_ = batch
    order = _kind_order(cs.scene, cs.spec, material, shaded)
    perm, position, kind = (np.asarray(a) for a in (order.perm, order.position, order.kind))
    m = -(-N // CHUNK) * CHUNK
    assert perm.shape == kind.shape == (m,) and position.shape == (N,)
    # A permutation of the lanes into the first N ordered positions.
    assert sorted(position) == list(range(N))
    np.testing.assert_array_equal(perm[position], np.arange(N))
    n_kinds = len(cs.spec.material_kinds)
    key = np.where(np.asarray(shaded), np.asarray(cs.scene.materials.kind)[np.asarray(material)], n_kinds)
    np.testing.assert_array_equal(kind[position], key)
    np.testing.assert_array_equal(kind[N:], n_kinds)  # padding runs nothing
    # Ascending kinds, and lanes of one kind in their original order (stable).
    assert np.all(np.diff(kind) >= 0)
    for k in range(n_kinds + 1):
        lanes = perm[:N][kind[:N] == k]
        assert np.all(np.diff(lanes) > 0)
        assert len(lanes) == np.sum(key == k)


def test_sample_gives_every_lane_its_own_material_s_sample(batch):
    cs, material, shaded, uv, wi, wo, u_lobe, u = batch
    scene, spec = cs.scene, cs.spec
    order = _kind_order(scene, spec, material, shaded)
    got = jax.jit(lambda: dispatch.sample_bsdf(scene, spec, material, uv, wi, u_lobe, u, order))()

    def per_kind(kind):
        s = BY_KIND[kind].sample(dispatch._params(scene, kind, material, uv), wi, u_lobe, u)
        return s.wo, s.pdf, s.weight, s.delta, s.eta

    want = _reference(cs, material, shaded, per_kind)
    for name, g, w in zip(("wo", "pdf", "weight", "delta", "eta"), (got.wo, got.pdf, got.weight, got.delta, got.eta), want):
        # The same float32 operations per lane; only XLA's fusion (and so its
        # contraction of multiply-adds) differs between the two programs.  A sampler
        # amplifies such one-ulp (6e-8) differences where it takes sqrt(1 - z^2) of
        # z near 1 (by 1 / sqrt(2 (1 - z))): a few components of 3000 differ by up
        # to 1.4e-5, hence atol 5e-5; a wrong lane's values differ by O(0.1).
        np.testing.assert_allclose(np.asarray(g), w, rtol=1e-4, atol=5e-5, err_msg=name)
    # Every kind was sampled somewhere, and the unshaded lanes got failed samples.
    assert np.all(np.asarray(got.pdf)[~np.asarray(shaded)] == 0)
    assert np.sum(np.asarray(got.pdf) > 0) > 0.5 * N


def test_one_pass_gives_each_lane_its_own_value_and_sample(batch):
    """eval_and_sample_bsdf (the path vertex's single pass over the kinds) gives every
    lane what its own material's BSDF gives it, for the value towards `wo` and the
    sample alike, and failed samples and zeros to unshaded lanes."""
    cs, material, shaded, uv, wi, wo, u_lobe, u = batch
    scene, spec = cs.scene, cs.spec
    order = _kind_order(scene, spec, material, shaded)
    (f, pdf), got = jax.jit(
        lambda: dispatch.eval_and_sample_bsdf(scene, spec, material, uv, wi, wo, u_lobe, u, order)
    )()

    def per_kind(kind):
        p = dispatch._params(scene, kind, material, uv)
        s = BY_KIND[kind].sample(p, wi, u_lobe, u)
        return s.wo, s.pdf, s.weight, s.delta, s.eta, BY_KIND[kind].eval(p, wi, wo), BY_KIND[kind].pdf(p, wi, wo)

    want = _reference(cs, material, shaded, per_kind)
    # Tolerances as in the two tests beside this one (the same float32 operations,
    # fused differently).
    for name, g, w in zip(("wo", "pdf", "weight", "delta", "eta"), (got.wo, got.pdf, got.weight, got.delta, got.eta), want):
        np.testing.assert_allclose(np.asarray(g), w, rtol=1e-4, atol=5e-5, err_msg=name)
    for name, g, w in zip(("f", "eval pdf"), (f, pdf), want[5:]):
        np.testing.assert_allclose(np.asarray(g), w, rtol=2e-5, atol=1e-6, err_msg=name)
    unshaded = ~np.asarray(shaded)
    assert np.all(np.asarray(got.pdf)[unshaded] == 0) and np.all(np.asarray(f)[unshaded] == 0)
    assert np.sum(np.asarray(pdf) > 0) > 0.3 * N and np.sum(np.asarray(got.pdf) > 0) > 0.5 * N


def test_eval_without_an_order_shades_every_lane(batch):
    cs, material, shaded, uv, wi, wo, *_ = batch
    scene, spec = cs.scene, cs.spec
    got = jax.jit(lambda: dispatch.eval_bsdf(scene, spec, material, uv, wi, wo))()

    def per_kind(kind):
        p = dispatch._params(scene, kind, material, uv)
        return BY_KIND[kind].eval(p, wi, wo), BY_KIND[kind].pdf(p, wi, wo)

    want = _reference(cs, material, jnp.ones(N, bool), per_kind)
    for g, w in zip(got, want):
        np.testing.assert_allclose(np.asarray(g), w, rtol=2e-5, atol=1e-6)
    assert np.sum(np.asarray(got[1]) > 0) > 0.3 * N


def test_gradients_pass_through_the_ordered_chunks(batch):
    """d(sum of eval) / d(reflectances) through the chunked dispatch equals the
    plain dispatch's (both differentiate the same per-lane functions) and a central
    finite difference, taken in float64 of float32 sums along a random direction
    (steps of 1e-2: the sums' float32 rounding, ~1e-7 relative, adds ~1e-5)."""
    cs, material, shaded, uv, wi, wo, *_ = batch
    scene, spec = cs.scene, cs.spec
    params = scene.materials.params

    def with_reflectances(diffuse_r, plastic_r):
        p = dict(params, diffuse=dict(params["diffuse"], reflectance=diffuse_r),
                 plastic=dict(params["plastic"], reflectance=plastic_r))
        return dataclasses.replace(scene, materials=dataclasses.replace(scene.materials, params=p))

    def chunked(diffuse_r, plastic_r):
        s = with_reflectances(diffuse_r, plastic_r)
        f, pdf = dispatch.eval_bsdf(s, spec, material, uv, wi, wo, dispatch.kind_order(s, spec, material, shaded))
        return jnp.sum(f * jnp.array([1.0, 2.0, 3.0])) + jnp.sum(pdf)

    def plain(diffuse_r, plastic_r):
        s = with_reflectances(diffuse_r, plastic_r)
        kind_of = s.materials.kind[material]
        total = 0.0
        for i, kind in enumerate(spec.material_kinds):
            p = dispatch._params(s, kind, material, uv)
            mine = (kind_of == i) & shaded
            f = jnp.where(mine[:, None], BY_KIND[kind].eval(p, wi, wo), 0.0)
            total = total + jnp.sum(f * jnp.array([1.0, 2.0, 3.0])) + jnp.sum(jnp.where(mine, BY_KIND[kind].pdf(p, wi, wo), 0.0))
        return total

    args = (params["diffuse"]["reflectance"], params["plastic"]["reflectance"])
    g_chunked = jax.jit(jax.grad(chunked, argnums=(0, 1)))(*args)
    g_plain = jax.jit(jax.grad(plain, argnums=(0, 1)))(*args)
    kinds = np.asarray(scene.materials.kind)
    for kind, a, b in zip(("diffuse", "plastic"), g_chunked, g_plain):
        # (The tables have a row per material; a kind's rows are its materials'.)
        used = kinds == spec.material_kinds.index(kind)
        assert np.all(np.abs(np.asarray(b))[used] > 0) and np.all(np.asarray(b)[~used] == 0)
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4)
    rng = np.random.default_rng(5)
    v = [rng.normal(size=np.shape(a)).astype(np.float32) for a in args]
    h = 1e-2
    f = jax.jit(chunked)
    up = float(f(*(a + h * d for a, d in zip(args, v))))
    down = float(f(*(a - h * d for a, d in zip(args, v))))
    directional = sum(float(np.sum(np.asarray(g, np.float64) * d)) for g, d in zip(g_chunked, v))
    np.testing.assert_allclose((up - down) / (2 * h), directional, rtol=2e-3)


def _uniform_scene(conductors: dict, plastics: dict) -> dict:
    materials = {"white": {"type": "diffuse", "reflectance": 0.6}} | conductors | plastics
    return dict(
        SCENE,
        materials=materials,
        shapes=[
            {"type": "rectangle", "material": name, "transform": [{"translate": [i, 0, 0]}]}
            for i, name in enumerate(materials)
        ],
    )


SHARED = {
    # Every conductor a mirror; every plastic coat rough, Beckmann, separable, Mitsuba's model.
    "mirrors": (
        _uniform_scene(
            {"gold": {"type": "conductor", "material": "Au", "roughness": 0.0},
             "silver": {"type": "conductor", "material": "Ag", "roughness": 0.0}},
            {"coat": {"type": "plastic", "reflectance": [0.1, 0.3, 0.7], "roughness": 0.3,
                      "distribution": "beckmann", "shadowing": "separable", "model": "mitsuba"},
             "coat2": {"type": "plastic", "reflectance": [0.5, 0.2, 0.1], "roughness": 0.1,
                       "distribution": "beckmann", "shadowing": "separable", "model": "mitsuba"}},
        ),
        (("conductor", "smooth", True), ("plastic", "smooth", False), ("plastic", "distribution", 1),
         ("plastic", "shadowing", 1), ("plastic", "model", 1)),
    ),
    # Every conductor rough (Beckmann, separable); every plastic coat smooth.
    "rough-metals": (
        _uniform_scene(
            {"gold": {"type": "conductor", "material": "Au", "roughness": 0.2,
                      "distribution": "beckmann", "shadowing": "separable"},
             "copper": {"type": "conductor", "material": "Cu", "roughness": 0.05,
                        "distribution": "beckmann", "shadowing": "separable"}},
            {"coat": {"type": "plastic", "reflectance": [0.1, 0.3, 0.7], "roughness": 0.0}},
        ),
        (("conductor", "smooth", False), ("conductor", "distribution", 1), ("conductor", "shadowing", 1),
         ("plastic", "smooth", True)),
    ),
}


@pytest.mark.parametrize("name", list(SHARED))
def test_shared_choices_trace_less_and_change_no_value(batch, name):
    """Choices all rows of a kind share (smooth or rough, distribution, shadowing,
    plastic's model) are fixed in the program (jaxrt.materials.shared_choices): each
    lane still gets exactly what the per-row code gives it, and the program is
    smaller than the one deciding per row."""
    scene_desc, expected = SHARED[name]
    _, _, shaded, uv, wi, wo, u_lobe, u = batch
    cs = jaxrt.load_scene(scene_desc)
    scene, spec = cs.scene, cs.spec
    assert spec.material_choices == expected
    rng = np.random.default_rng(7)
    material = jnp.asarray(rng.integers(0, scene.materials.kind.shape[0], N), jnp.int32)
    order = _kind_order(scene, spec, material, shaded)

    def sample(spec):
        return jax.jit(lambda: dispatch.sample_bsdf(scene, spec, material, uv, wi, u_lobe, u, order))

    got = sample(spec)()
    got_eval = jax.jit(lambda: dispatch.eval_bsdf(scene, spec, material, uv, wi, wo, order))()

    def per_kind(kind):
        p = dispatch._params(scene, kind, material, uv)  # per-row choices only
        s = BY_KIND[kind].sample(p, wi, u_lobe, u)
        return s.wo, s.pdf, s.weight, s.delta, BY_KIND[kind].eval(p, wi, wo), BY_KIND[kind].pdf(p, wi, wo)

    want = _reference(cs, material, shaded, per_kind)
    # Tolerances as in the tests above (the same float32 operations, fused differently).
    for label, g, w in zip(("wo", "pdf", "weight", "delta"), (got.wo, got.pdf, got.weight, got.delta), want):
        np.testing.assert_allclose(np.asarray(g), w, rtol=1e-4, atol=5e-5, err_msg=label)
    for label, g, w in zip(("f", "pdf"), got_eval, want[4:]):
        np.testing.assert_allclose(np.asarray(g), w, rtol=2e-5, atol=1e-6, err_msg=label)
    assert np.sum(np.asarray(got.pdf) > 0) > 0.5 * N

    def instructions(spec):
        return sample(spec).lower().compile().as_text().count("\n  ")

    assert instructions(spec) < instructions(dataclasses.replace(spec, material_choices=())), name
