"""The path tracer against analytic answers, for every MIS heuristic x RR policy.

- A convex diffuse object of albedo a under a constant environment of radiance 1
  renders to a (it never sees itself), and to 1 when a = 1.
- The inside of a closed diffuse enclosure (a cube) of albedo a with uniform emission Le renders
  to Le / (1 - a): every bounce counts, so bias in Russian roulette, in depth
  handling or in MIS (a double-counted or dropped technique) shows.

Tolerances come from the render's own variance estimate (per-pixel second moments),
at 4.5 standard errors: with 36 combinations per scene a false alarm stays below ~1e-4.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import jaxrt
from jaxrt.integrators import strategies
from jaxrt.vocabulary import MIS_MODES, RR_MODES

Z = 4.5
COMBOS = list(itertools.product(MIS_MODES, RR_MODES))


def _integrator(mis, rr, **extra):
    return {"type": "path", "mis": mis, "rr": rr, "rr_depth": 1, "rr_p": 0.6, **extra}


def _convex(albedo, mis="power", rr="off"):
    return {
        "camera": {"fov": 20, "look_at": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": 12, "height": 12, "spp": 16},
        "integrator": _integrator(mis, rr, max_depth=6),
        "materials": {"m": {"type": "diffuse", "reflectance": albedo}},
        # A cube: convex, with flat faces whose shading normals are the geometric ones
        # (a tessellated sphere's smooth normals would send some cosine-sampled
        # directions back into the surface, which no longer matches the analytic case).
        "shapes": [{"type": "cube", "material": "m", "transform": [{"rotate": {"axis": [0, 1, 0], "angle": 30}}]}],
        "emitters": [{"type": "constant", "radiance": 1}],
    }


def _enclosure(albedo, le, mis="power", rr="off", max_depth=24):
    return {
        "camera": {"fov": 90, "look_at": {"origin": [0, 0, 0], "target": [0, 0, 1], "up": [0, 1, 0]}},
        "film": {"width": 12, "height": 12, "spp": 16},
        "integrator": _integrator(mis, rr, max_depth=max_depth),
        "materials": {"m": {"type": "diffuse", "reflectance": albedo}},
        # Any closed enclosure works (L = Le + a L everywhere); a cube keeps shading
        # normals equal to geometric ones.
        "shapes": [
            {
                "type": "cube",
                "material": "m",
                "flip_normals": True,  # face inwards: the camera and the light are inside
                "emitter": {"type": "area", "radiance": le},
                "transform": [{"rotate": {"axis": [1, 1, 0], "angle": 20}}],
            }
        ],
    }


def _mean_and_se(result):
    """Image mean and its standard error (pixels independent)."""
    n = result.image.shape[0] * result.image.shape[1]
    mean = result.image.mean(axis=(0, 1))
    se = np.sqrt(result.variance.sum(axis=(0, 1))) / n
    return mean, se


@pytest.mark.parametrize("albedo", [0.3, 1.0])
def test_convex_diffuse_object_under_constant_sky_renders_its_albedo(albedo):
    for mis, rr in COMBOS:
        r = jaxrt.render(jaxrt.load_scene(_convex(albedo, mis, rr)), seed=1, progress=False)
        mean, se = _mean_and_se(r)
        assert np.all(np.isfinite(r.image))
        assert np.all(np.abs(mean - albedo) <= Z * se + 2e-6), (mis, rr, mean, se)
        if rr == "off" and mis == "bsdf":
            # BSDF sampling alone, without roulette: every path is one cosine-sampled
            # bounce into the sky and the estimate is exact, sample by sample.  (With
            # NEE the environment is also sampled uniformly over the sphere, whose
            # samples below the surface or with a small cosine make the estimate vary.)
            np.testing.assert_allclose(r.image, albedo, rtol=2e-6)
        elif mis != "bsdf":
            assert r.variance.max() > 0, (mis, rr)  # the environment's NEE did run


def test_enclosure_renders_le_over_one_minus_albedo_for_every_mis_and_rr():
    albedo, le = 0.5, 1.0
    expected = le / (1 - albedo) * (1 - albedo**24)
    failures = []
    for mis, rr in COMBOS:
        r = jaxrt.render(jaxrt.load_scene(_enclosure(albedo, le, mis, rr)), seed=2, progress=False)
        mean, se = _mean_and_se(r)
        assert np.all(np.isfinite(r.image)), (mis, rr)
        assert np.all(se > 0), (mis, rr)
        if np.any(np.abs(mean - expected) > Z * se):
            failures.append((mis, rr, mean.round(4).tolist(), se.round(4).tolist()))
        if rr != "off" and mis == "power":
            assert r.rr_terminated > 0, rr
    assert not failures, f"expected {expected:.4f}: {failures}"


def test_several_light_samples_per_vertex_stay_unbiased():
    """nee_samples = 3: the weights count the light technique's three samples
    (balance: 3 p_nee / (3 p_nee + p_bsdf)) and the three estimates average, so
    both analytic answers hold for every heuristic: the enclosure's area light
    (BSDF-found emission weighted against 3 p_nee) and the constant sky's
    environment NEE (escaping rays weighted against it)."""
    albedo, le = 0.5, 1.0
    expected = le / (1 - albedo) * (1 - albedo**24)
    failures = []
    for mis in ("bsdf", "nee", "balance", "power", "one_sample"):
        for scene, answer in ((_enclosure(albedo, le, mis, "mitsuba"), expected), (_convex(0.3, mis, "mitsuba"), 0.3)):
            scene["integrator"]["nee_samples"] = 3
            r = jaxrt.render(jaxrt.load_scene(scene), seed=6, progress=False)
            mean, se = _mean_and_se(r)
            if np.any(np.abs(mean - answer) > Z * se + 2e-6):
                failures.append((mis, answer, mean.round(4).tolist(), se.round(4).tolist()))
    assert not failures, failures


def test_extra_light_samples_trace_their_shadow_rays():
    """Each extra light sample is a shadow ray more per NEE vertex: the enclosure's
    NEE-only paths trace three where they traced one."""
    one = _enclosure(0.5, 1.0, "nee", "off", max_depth=2)
    three = _enclosure(0.5, 1.0, "nee", "off", max_depth=2)
    three["integrator"]["nee_samples"] = 3
    a = jaxrt.render(jaxrt.load_scene(one), seed=1, progress=False)
    b = jaxrt.render(jaxrt.load_scene(three), seed=1, progress=False)
    # max_depth 2: two segments per path (4608 rays), and at the one NEE vertex a
    # shadow ray per usable light sample (a point on the wall's own face is not).
    segments = a.counters["vertices"]
    assert segments == b.counters["vertices"] == 2 * 12 * 12 * 16
    shadow_a, shadow_b = a.rays_traced - segments, b.rays_traced - segments
    # The usable share is ~0.83 per sample: 3 x 2304 draws put 3 shadow_a within a
    # few tenths of a percent of shadow_b (5 % is ~10 standard deviations).
    assert shadow_b == pytest.approx(3 * shadow_a, rel=0.05) and shadow_a > 0.5 * segments / 2
    assert b.variance.mean() < a.variance.mean()


def test_power_heuristic_with_a_large_exponent_stays_unbiased():
    """beta = 100 once rendered the Cornell box at half its brightness (both powers
    underflowed to 0); the enclosure's analytic answer must hold for any beta."""
    albedo, le = 0.5, 1.0
    expected = le / (1 - albedo) * (1 - albedo**24)
    for beta in (30.0, 100.0, 1e9):
        scene = {**_enclosure(albedo, le), "integrator": _integrator("power", "off", max_depth=24, mis_beta=beta)}
        r = jaxrt.render(jaxrt.load_scene(scene), seed=5, progress=False)
        mean, se = _mean_and_se(r)
        assert np.all(np.abs(mean - expected) <= Z * se), (beta, mean, se)


def test_depth_limit_truncates_the_series():
    """With max_depth D only paths of up to D segments count: Le (1 - a^(D-1)) / (1 - a)
    seen from inside (the camera segment plus D - 1 bounces of emission)."""
    albedo, le = 0.5, 1.0
    for depth in (1, 2, 3):
        r = jaxrt.render(jaxrt.load_scene(_enclosure(albedo, le, "balance", "off", depth)), seed=3, progress=False)
        mean, se = _mean_and_se(r)
        expected = le * (1 - albedo**depth) / (1 - albedo)
        if depth == 1:
            np.testing.assert_allclose(r.image, le, rtol=1e-6)  # emitters seen directly only
        assert np.all(np.abs(mean - expected) <= Z * se + 1e-6), (depth, mean, expected, se)


def test_scene_without_emitters_is_black_and_still_bounces():
    """No light table: NEE is skipped (the vertex samples the BSDF alone) and the image
    is exactly zero, while the paths still bounce (more rays than camera rays), over
    two material kinds so the kind-ordered dispatch runs too."""
    desc = {
        "camera": {"fov": 60, "look_at": {"origin": [0.5, 0.5, 3], "target": [0.5, 0.5, 0], "up": [0, 1, 0]}},
        "film": {"width": 8, "height": 8, "spp": 2},
        "integrator": {"type": "path", "max_depth": 3},
        "materials": {
            "white": {"type": "diffuse", "reflectance": 0.5},
            "gold": {"type": "conductor", "material": "Au", "roughness": 0.2},
        },
        "shapes": [
            {"type": "rectangle", "material": "white"},
            {"type": "rectangle", "material": "gold", "transform": [{"translate": [1, 0, 0]}]},
        ],
        "emitters": [],
    }
    cs = jaxrt.load_scene(desc)
    assert cs.scene.lights is None or cs.scene.lights.size == 0
    r = jaxrt.render(cs, seed=1, progress=False)
    assert np.all(r.image == 0)
    assert r.rays_traced > 8 * 8 * 2


@pytest.mark.parametrize("albedo", [0.3, 0.5])
def test_albedo_roulette_survives_with_the_albedo(albedo):
    """The "albedo" policy keeps a path with q = clip(albedo, 0.1, 0.9).  In the closed
    enclosure every vertex is a diffuse wall of that albedo and RR starts at the
    first vertex, so a path has a geometric number of vertices, mean 1 / (1 - q)
    (the depth limit of 24 cuts off q^24 of it).  The albedo is only computed when
    this policy runs (survival_probability in jaxrt/integrators/strategies.py): were it skipped or zero here, q
    would be 0.1 and the mean 1.11."""
    r = jaxrt.render(jaxrt.load_scene(_enclosure(albedo, 1.0, "power", "albedo")), seed=4, progress=False)
    paths = r.image.shape[0] * r.image.shape[1] * 16
    q = min(max(albedo, 0.1), 0.9)
    mean = r.counters["vertices"] / paths
    se = np.sqrt(q) / (1 - q) / np.sqrt(paths)  # a geometric count's standard deviation
    assert abs(mean - 1 / (1 - q)) <= Z * se, (albedo, mean, 1 / (1 - q), se)


def test_max_albedo_roulette_survives_with_the_largest_channel():
    """The lecture's "better" rule on the vertex: q = clip(max(r, g, b), 0, 1).  Walls
    of albedo (0.6, 0.3, 0.15) give q = 0.6, a mean of 2.5 vertices per path; the
    mean-albedo rule would give q = 0.35 (1.54 vertices), and the throughput rule,
    whose q falls along the path, fewer still."""
    albedo = [0.6, 0.3, 0.15]
    r = jaxrt.render(jaxrt.load_scene(_enclosure(albedo, 1.0, "power", "max_albedo")), seed=4, progress=False)
    paths = r.image.shape[0] * r.image.shape[1] * 16
    q = 0.6
    mean = r.counters["vertices"] / paths
    se = np.sqrt(q) / (1 - q) / np.sqrt(paths)
    assert abs(mean - 1 / (1 - q)) <= Z * se, (mean, 1 / (1 - q), se)


def test_double_counting_is_detected(monkeypatch):
    """If both techniques kept weight 1 (NEE and BSDF sampling both counting light
    paths), the enclosure's mean would be far above Le / (1 - a): the analytic test
    above would catch it."""
    albedo, le = 0.5, 1.0
    expected = le / (1 - albedo) * (1 - albedo**24)
    import jaxrt.integrators.path as path_module

    monkeypatch.setattr(path_module, "mis_weight", lambda mode, beta, p, q, nee, picked=None: p * 0 + 1.0)
    # A different function must be traced: drop the cached programs (ours and JAX's)
    # before and after, so no other test sees the broken weights.
    import jax

    from jaxrt import progressive

    monkeypatch.setattr(progressive, "_compiled", {})
    jax.clear_caches()
    try:
        r = jaxrt.render(jaxrt.load_scene(_enclosure(albedo, le, "balance", "off")), seed=2, progress=False)
    finally:
        jax.clear_caches()
    mean, se = _mean_and_se(r)
    assert np.all(mean - expected > Z * se), (mean, se)


def test_mis_weights_sum_to_one_and_detach():
    import jax.numpy as jnp

    p_nee = jnp.array([0.5, 2.0, 0.0, 1.0, 3.0])
    p_bsdf = jnp.array([1.5, 2.0, 1.0, 0.0, 1e-3])
    for code, name in enumerate(MIS_MODES):
        mode = jnp.asarray(code)
        if name == "one_sample":
            # One technique is picked per vertex, each with probability 1/2: the
            # weights sum to one in expectation over the pick.
            yes, no = jnp.ones(5, bool), jnp.zeros(5, bool)
            w_nee = 0.5 * sum(strategies.mis_weight(mode, jnp.float32(2.0), p_nee, p_bsdf, True, k) for k in (yes, no))
            w_bsdf = 0.5 * sum(strategies.mis_weight(mode, jnp.float32(2.0), p_bsdf, p_nee, False, k) for k in (no, yes))
            unpicked = strategies.mis_weight(mode, jnp.float32(2.0), p_nee, p_bsdf, True, no)
            np.testing.assert_array_equal(np.asarray(unpicked), np.where(np.asarray(p_bsdf) == 0, 1.0, 0.0))
        else:
            w_nee = strategies.mis_weight(mode, jnp.float32(2.0), p_nee, p_bsdf, True)
            w_bsdf = strategies.mis_weight(mode, jnp.float32(2.0), p_bsdf, p_nee, False)
        # Where both techniques can produce the path the weights sum to 1; where only
        # one can, it gets 1.
        both = (p_nee > 0) & (p_bsdf > 0)
        np.testing.assert_allclose(np.asarray(w_nee + w_bsdf)[np.asarray(both)], 1.0, rtol=1e-6)
        np.testing.assert_array_equal(np.asarray(w_nee)[np.asarray(p_bsdf == 0)], 1.0)
        np.testing.assert_array_equal(np.asarray(w_bsdf)[np.asarray(p_nee == 0)], 1.0)


def test_power_heuristic_stays_a_partition_of_unity_for_any_beta():
    """p^b / (p^b + q^b) for beta up to 1e9 and densities over 40 decades: the two
    weights sum to one, the larger density's weight tends to 1, and equal densities
    share 1/2 (a large beta once underflowed both powers to 0 and darkened the image)."""
    import jax.numpy as jnp

    # 1e-40 and 1e-44 are subnormal: XLA:CPU flushes them, and a NaN weight there once
    # turned reverse mode's zero cotangents into NaN gradients.
    dens = np.array([1e-44, 1e-40, 1e-20, 1e-6, 0.3, 1.0, 1.0001, 7.0, 1e6, 1e20], np.float32)
    p, q = (a.reshape(-1) for a in np.meshgrid(dens, dens))
    mode = jnp.asarray(MIS_MODES.index("power"))
    for beta in (0.5, 1.0, 2.0, 3.0, 10.0, 30.0, 100.0, 1e3, 1e6, 1e9):
        w_nee = np.asarray(strategies.mis_weight(mode, jnp.float32(beta), jnp.asarray(p), jnp.asarray(q), True))
        w_bsdf = np.asarray(strategies.mis_weight(mode, jnp.float32(beta), jnp.asarray(q), jnp.asarray(p), False))
        assert np.all(np.isfinite(w_nee)) and np.all(np.isfinite(w_bsdf)), beta
        # XLA:CPU flushes a subnormal density to 0 ("cannot produce the path"), so in a
        # pair of them each technique is alone, with weight 1, under every heuristic.
        both = np.maximum(p, q) >= np.finfo(np.float32).tiny
        np.testing.assert_array_equal(w_nee[~both], 1.0, err_msg=f"beta {beta}")
        np.testing.assert_array_equal(w_bsdf[~both], 1.0, err_msg=f"beta {beta}")
        np.testing.assert_allclose((w_nee + w_bsdf)[both], 1.0, rtol=2e-6, err_msg=f"beta {beta}")
        np.testing.assert_allclose(w_nee[(p == q) & both], 0.5, rtol=1e-6)
        if beta >= 100:  # 1.0001^1e2 is already 1.01; from 1e3 on the larger density takes nearly all
            big = (p > 1.5 * q) & (p > 1e-30)
            assert np.all(w_nee[big] > 0.999), beta


def test_mis_weights_are_their_heuristics():
    import jax.numpy as jnp

    p = np.array([0.5, 2.0, 1.0, 3.0], np.float32)
    q = np.array([1.5, 2.0, 1e-3, 0.25], np.float32)
    expected = {
        "bsdf": (np.zeros(4), np.ones(4)),
        "nee": (np.ones(4), np.zeros(4)),
        "uniform": (np.full(4, 0.5), np.full(4, 0.5)),
        "balance": (p / (p + q), q / (p + q)),
        # Ties (p == q) go to NEE.
        "max": ((p >= q).astype(float), (q > p).astype(float)),
    }
    for beta in (2.0, 3.5):
        expected[f"power {beta}"] = (p**beta / (p**beta + q**beta), q**beta / (p**beta + q**beta))
    for name, (w_nee, w_bsdf) in expected.items():
        mode, beta = (name.split() + ["2"])[:2]
        mode, beta = jnp.asarray(MIS_MODES.index(mode)), jnp.float32(float(beta))
        got_nee = strategies.mis_weight(mode, beta, jnp.asarray(p), jnp.asarray(q), True)
        got_bsdf = strategies.mis_weight(mode, beta, jnp.asarray(q), jnp.asarray(p), False)
        np.testing.assert_allclose(np.asarray(got_nee), w_nee, rtol=1e-6, err_msg=name)
        np.testing.assert_allclose(np.asarray(got_bsdf), w_bsdf, rtol=1e-6, err_msg=name)


def test_hard_cases_stay_finite():
    """Grazing views, near-zero roughness, IOR 1 glass, a light inside an object."""
    scene = {
        "camera": {"fov": 60, "look_at": {"origin": [0, 0.02, 4], "target": [0, 0.0, 0], "up": [0, 1, 0]}},
        "film": {"width": 16, "height": 12, "spp": 4},
        "integrator": {"type": "path", "max_depth": 8, "rr": "mitsuba", "rr_depth": 2},
        "materials": {
            "floor": {"type": "conductor", "material": "Au", "roughness": 1e-4},
            "rough": {"type": "conductor", "material": "Cu", "roughness": 0.002},
            "glass": {"type": "dielectric", "int_ior": 1.0},
            "glass2": {"type": "dielectric", "int_ior": 1.5},
            "white": {"type": "diffuse", "reflectance": 0.8},
        },
        "shapes": [
            {"type": "rectangle", "material": "floor", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 10}]},
            {"type": "sphere", "radius": 0.5, "center": [-1, 0.5, 0], "material": "glass"},
            {"type": "sphere", "radius": 0.5, "center": [1, 0.5, 0], "material": "glass2"},
            {"type": "cube", "material": "white", "transform": [{"scale": 0.3}, {"translate": [0, 0.3, 1]}]},
            {"type": "sphere", "radius": 0.3, "center": [0, 1.5, 0], "material": "rough",
             "emitter": {"type": "area", "radiance": 5}},
        ],
        "emitters": [
            {"type": "point", "position": [0, 0.3, 1], "intensity": 10},  # inside the cube
            {"type": "point", "position": [2, 2, 2], "intensity": 5},
            {"type": "directional", "direction": [0, -1, -0.01], "irradiance": 1},
            {"type": "constant", "radiance": 0.2},
        ],
    }
    for mis in MIS_MODES:
        scene["integrator"]["mis"] = mis
        r = jaxrt.render(jaxrt.load_scene(scene), seed=4, progress=False)
        assert np.all(np.isfinite(r.image)) and np.all(np.isfinite(r.second_moment)), mis
        assert r.image.max() > 0


def test_path_loop_tail_phase_changes_no_estimate(monkeypatch):
    """Under a deep depth limit the slot-refill loop ends in a narrower batch: once no
    work is left and the live paths fit PATH_TAIL_SLOTS lanes, they move there.  The
    paths are the same (same rays, vertices and roulette deaths, the same estimate
    per sample as the loop without the tail, which
    test_slot_refill_schedule_equals_the_full_batch_schedule holds to the full-batch
    schedule); only fewer lane-slots are spent."""
    import jax

    from jaxrt.integrators import path_refill
    from jaxrt.sampling.rng import base_key

    scene = _enclosure(0.8, 1.0, "power", "mitsuba", max_depth=40)
    scene["film"] = {"width": 8, "height": 6, "spp": 3}
    cs = jaxrt.load_scene(scene)
    assert cs.spec.max_depth > path_refill.TAIL_MIN_DEPTH
    spp, slots = 3, 16
    runs, films = {}, {}
    for tail in (0, 4):
        monkeypatch.setattr(path_refill, "PATH_TAIL_SLOTS", tail)
        # A fresh function per setting: jit's trace cache would keep the first one's
        # module constant.
        film, _, counters = jax.jit(lambda sc, key: path_refill.path_film(sc, cs.spec, key, 0, spp, slots))(
            cs.scene, base_key(5)
        )
        runs[tail] = {k: int(v) for k, v in counters.items()}
        films[tail] = np.asarray(film)
    assert films[0].max() > 0
    # The same sums, added in another order (paths end in other iterations).
    np.testing.assert_allclose(films[4], films[0], rtol=1e-5, atol=1e-6)
    plain, tailed = runs[0], runs[4]
    for k in ("rays", "vertices", "rr_terminated"):
        assert plain[k] == tailed[k], (k, plain, tailed)
    assert tailed["lane_slots"] < plain["lane_slots"], (plain, tailed)


def test_narrowed_keeps_the_live_paths_in_order_and_idles_the_rest():
    """The tail's move into fewer lanes: live lanes first, in order, with all their
    state; the lanes after them idle even though they hold copies of lane 0 (live
    here, so a copy that stayed live would shade that path twice)."""
    import jax.numpy as jnp

    from jaxrt.integrators.path import PathState
    from jaxrt.integrators.path_refill import narrowed

    n = 8
    o = jnp.arange(3 * n, dtype=jnp.float32).reshape(n, 3)
    active = jnp.array([True, False, False, True, False, True, False, False])
    state = PathState.start(o, -o, 0.0, jnp.arange(n, dtype=jnp.int32), 7, active=active)
    out = narrowed(state, 4)
    np.testing.assert_array_equal(np.asarray(out.pixel)[:3], [0, 3, 5])
    np.testing.assert_array_equal(np.asarray(out.o)[:3], np.asarray(o)[[0, 3, 5]])
    np.testing.assert_array_equal(np.asarray(out.active), [True, True, True, False])
    assert out.o.shape == (4, 3) and out.sample.shape == (4,)


def test_slot_refill_schedule_equals_the_full_batch_schedule(monkeypatch):
    """jaxrt.render (path slots refilled as paths end, several samples per call) and
    render_image (every lane runs to the depth limit, differentiable) compute the same
    estimate per sample with the same random numbers: only the order of the film's
    float32 additions differs (a few ulps).  A tiny slot count forces a refill on
    almost every iteration, and few paths per slot make the render several calls,
    the later ones starting at a later sample and the last a partial one."""
    import jax

    from jaxrt.integrators import path_refill
    from jaxrt.integrators.path_refill import samples_per_call
    from jaxrt.progressive import render_image
    from jaxrt.sampling.rng import base_key

    scene = {
        "camera": {"fov": 50, "look_at": {"origin": [0, 1.0, 4], "target": [0, 0.3, 0], "up": [0, 1, 0]}},
        "film": {"width": 10, "height": 8, "spp": 5},
        "integrator": {"type": "path", "max_depth": 7, "rr": "mitsuba", "rr_depth": 2, "mis": "balance"},
        "materials": {
            "floor": {"type": "plastic", "reflectance": 0.5},
            "metal": {"type": "conductor", "material": "Cu", "roughness": 0.2},
            "glass": {"type": "dielectric", "int_ior": 1.5},
            "white": {"type": "diffuse", "reflectance": 0.8},
        },
        "shapes": [
            {"type": "rectangle", "material": "floor", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 4}]},
            {"type": "sphere", "radius": 0.5, "center": [-0.7, 0.5, 0], "material": "glass"},
            {"type": "sphere", "radius": 0.5, "center": [0.7, 0.5, 0], "material": "metal"},
            {"type": "cube", "material": "white", "transform": [{"scale": 0.3}, {"translate": [0, 0.3, 1]}]},
            {"type": "rectangle", "material": "white", "emitter": {"type": "area", "radiance": 4},
             "transform": [{"scale": 0.5}, {"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0, 2.5, 0]}]},
        ],
        "emitters": [{"type": "point", "position": [1, 2, 1], "intensity": 3}, {"type": "constant", "radiance": 0.3}],
    }
    cs = jaxrt.load_scene(scene)
    spp = 5
    full = np.asarray(jax.jit(render_image, static_argnums=(1, 3))(cs.scene, cs.spec, base_key(3), spp))
    assert full.max() > 0 and np.all(np.isfinite(full))
    # 4 slots (per device) for 80 pixels x 5 samples, and 32 paths a slot per call:
    # 4 samples a call on two devices (2 on one), so a later call starts at sample 4
    # (2 and 4), and the last is a partial one.  The default slot count (64 a device
    # here) is not rendered as well: it would compile a third scene program for less
    # than the 4-slot one tests.
    monkeypatch.setattr(path_refill, "PATH_SLOTS", 4)
    monkeypatch.setattr(path_refill, "PATHS_PER_SLOT", 32)
    per_call = samples_per_call(cs.spec, jax.local_device_count())
    assert 1 < per_call < spp and spp % per_call != 0
    r = jaxrt.render(cs, spp=spp, seed=3, progress=False)
    assert r.spp == spp
    np.testing.assert_allclose(r.image, full, rtol=1e-5, atol=1e-6)
    n_pix = 80
    assert r.rays_traced > spp * n_pix  # bounces and shadow rays were traced
