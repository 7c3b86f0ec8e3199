"""The disk shape: Mitsuba's unit disk as an area-preserving triangle fan or as an
analytic disk (ray queries against a float64 reference, the hit point, its normal,
UVs and error bound, rays leaving a disk near the origin and at 1e4, uniform area
sampling), and an emitting disk of either kind casts the irradiance of an analytic
Lambertian disk."""

from __future__ import annotations

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxrt
from jaxrt.bvh.analytic import WithAnalytic
from jaxrt.bvh.disks import disk_frames, disk_query, disk_surface, disks
from jaxrt.bvh.query import closest_hit, occluded
from jaxrt.bvh.triangle_list import triangle_list
from jaxrt.errors import SceneError
from jaxrt.float_error import offset_ray_origin
from jaxrt.lights.disk import disk_area, sample_disk
from jaxrt.scene import load_description
from jaxrt.scene import shapes as sh
from jaxrt.testing import chi2_test


@pytest.mark.parametrize("segments", [8, 256])
def test_disk_fan_has_area_pi_normal_plus_z_and_polar_uvs(segments):
    m = sh.disk(segments)
    v, f = m.vertices, m.faces
    assert len(f) == segments
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert 0.5 * np.linalg.norm(cross, axis=1).sum() == pytest.approx(math.pi, rel=1e-12)
    assert np.all(cross[:, :2] == 0) and np.all(cross[:, 2] > 0)  # winding faces +z
    np.testing.assert_array_equal(m.normals, np.tile([0.0, 0.0, 1.0], (len(v), 1)))
    assert np.all(v[:, 2] == 0) and np.all(v[f[:, 0]] == 0)  # fan around the centre
    r = np.linalg.norm(v[:, :2], axis=1)
    np.testing.assert_allclose(m.uvs[:, 0], np.where(r > 0, 1.0, 0.0))
    phi = np.mod(np.arctan2(v[f[:, 1], 1], v[f[:, 1], 0]), 2 * np.pi)
    np.testing.assert_allclose(m.uvs[f[:, 1], 1], phi / (2 * np.pi), atol=1e-12)
    assert np.all(m.uvs[f[:, 2], 1] > m.uvs[f[:, 1], 1])  # no triangle spans the seam backwards


def test_loader_reads_disk_segments_and_rejects_too_few():
    mat = {"type": "diffuse", "reflectance": 0.5}
    desc = load_description({"camera": {}, "shapes": [{"type": "disk", "material": mat}]})
    assert len(desc.meshes[0].faces) == 256
    desc = load_description({"camera": {}, "shapes": [{"type": "disk", "segments": 12, "material": mat}]})
    assert len(desc.meshes[0].faces) == 12
    with pytest.raises(SceneError, match=r"shapes\[0\]\.segments"):
        load_description({"camera": {}, "shapes": [{"type": "disk", "segments": 7, "material": mat}]})


@pytest.mark.parametrize("analytic", [False, True])
def test_emitting_disk_casts_the_analytic_on_axis_irradiance(analytic):
    """A one-sided Lambertian disk of radiance L and radius R (power pi L pi R^2) gives
    E = pi L R^2 / (R^2 + d^2) on its axis at distance d; a small diffuse receiver of
    albedo a facing it there has radiance a E / pi."""
    radius, d, le, a = 0.5, 1.0, 2.0, 0.5
    scene = {
        # Between the disk and the receiver, looking at the receiver only.
        "camera": {"fov": 2, "look_at": {"origin": [0, 0, 0.5], "target": [0, 0, 1], "up": [0, 1, 0]}},
        "film": {"width": 8, "height": 8},
        "integrator": {"type": "path", "max_depth": 2},
        "materials": {"m": {"type": "diffuse", "reflectance": a}},
        "shapes": [
            {
                "type": "disk",
                "analytic": analytic,
                "material": "m",
                "emitter": {"type": "area", "radiance": le},
                "transform": [{"scale": radius}],
            },
            {
                "type": "rectangle",
                "material": "m",
                "transform": [{"scale": 0.03}, {"rotate": {"axis": [1, 0, 0], "angle": 180}}, {"translate": [0, 0, d]}],
            },
        ],
    }
    loaded = jaxrt.load_scene(scene)
    assert loaded.spec.n_disks == (1 if analytic else 0)
    r = jaxrt.render(loaded, spp=64, seed=4, progress=False)
    e = math.pi * le * radius**2 / (radius**2 + d**2)
    n = r.image.shape[0] * r.image.shape[1]
    mean = r.image.mean(axis=(0, 1))
    se = np.sqrt(r.variance.sum(axis=(0, 1))) / n
    # The receiver's corners sit 0.04 off the axis: E falls by < 0.2 % there.
    assert np.all(np.abs(mean - a * e / math.pi) <= 4.5 * se + 2e-3 * a * e / math.pi), (mean, a * e / math.pi, se)


def test_analytic_disk_and_triangle_lights_together():
    """Both area samplers in one scene: a red analytic disk light (radius 0.5) under
    the receiver at distance 1, and behind it a green fan-disk light (radius 1.5,
    triangles) at distance 1.5.  The analytic disk hides the cone up to radius 0.75
    of the fan disk, so the receiver sees red E = pi L r^2 / (r^2 + d^2) and green
    from the annulus, E = pi L (sin^2 of its outer minus its inner angle)."""
    a, le_red, le_green = 0.5, 2.0, 3.0
    scene = {
        "camera": {"fov": 2, "look_at": {"origin": [0, 0, 0.5], "target": [0, 0, 1], "up": [0, 1, 0]}},
        "film": {"width": 8, "height": 8},
        "integrator": {"type": "path", "max_depth": 2},
        "materials": {"m": {"type": "diffuse", "reflectance": a}},
        "shapes": [
            {"type": "disk", "analytic": True, "material": "m", "emitter": {"type": "area", "radiance": [le_red, 0, 0]},
             "transform": [{"scale": 0.5}]},
            {"type": "disk", "material": "m", "emitter": {"type": "area", "radiance": [0, le_green, 0]},
             "transform": [{"scale": 1.5}, {"translate": [0, 0, -0.5]}]},
            {"type": "rectangle", "material": "m",
             "transform": [{"scale": 0.03}, {"rotate": {"axis": [1, 0, 0], "angle": 180}}, {"translate": [0, 0, 1.0]}]},
        ],
    }
    loaded = jaxrt.load_scene(scene)
    assert loaded.spec.n_disks == 1 and loaded.scene.lights.n_area_disks == 1 and loaded.scene.lights.n_area == 257
    r = jaxrt.render(loaded, spp=64, seed=5, progress=False)
    sin2 = lambda radius, h: radius**2 / (radius**2 + h**2)  # noqa: E731
    expected = a / math.pi * np.array([
        math.pi * le_red * sin2(0.5, 1.0),
        math.pi * le_green * (sin2(1.5, 1.5) - sin2(0.75, 1.5)),
        0.0,
    ])
    n = r.image.shape[0] * r.image.shape[1]
    mean = r.image.mean(axis=(0, 1))
    se = np.sqrt(r.variance.sum(axis=(0, 1))) / n
    # Off axis by up to 0.04 at the receiver's corners: < 0.2 % (see above).
    assert np.all(np.abs(mean - expected) <= 4.5 * se + 2e-3 * expected.max()), (mean, expected, se)


# ---------------------------------------------------------------------------------
# analytic disks

RNG = np.random.default_rng(11)
ROOT_SCENES = Path(__file__).resolve().parents[1] / "scenes" / "mitsuba"


def _random_transform(offset=0.0):
    """A world-from-object affine with a non-uniform scale (an ellipse), a rotation,
    and sometimes a mirror."""
    q, _ = np.linalg.qr(RNG.normal(size=(3, 3)))
    scale = np.diag(RNG.uniform(0.3, 2.0, 3) * np.where(RNG.random(3) < 0.2, -1.0, 1.0))
    m = np.eye(4)
    m[:3, :3] = q @ scale
    m[:3, 3] = RNG.uniform(-2, 2, 3) + offset
    return m


def _reference_disk_hits(center, to_local, o, d):
    """float64 arithmetic on the float32 disk (`center`, `to_local` as stored):
    t of each ray (inf on a miss), the local (x, y) there, and the error bound of a
    float32 evaluation of t, which grows as the ray grazes the plane: a few ulps of
    ``|o - c|`` and of ``t |d|`` over ``|d_l.z|``."""
    c, inv = (np.asarray(jnp.asarray(a, jnp.float32), float) for a in (center, to_local))
    o_l = (o - c) @ inv.T
    d_l = d @ inv.T
    t = -o_l[:, 2] / d_l[:, 2]
    x, y = o_l[:, 0] + t * d_l[:, 0], o_l[:, 1] + t * d_l[:, 1]
    t = np.where((x * x + y * y <= 1) & (t >= 0), t, np.inf)
    eps = 2.0**-24
    bound = 16 * eps * (np.linalg.norm(o - c, axis=1) + np.abs(t) * np.linalg.norm(d, axis=1)) / np.abs(d_l[:, 2])
    return t, x, y, bound


def _mitsuba_normal(m, flip):
    """Mitsuba's disk normal: the inverse transpose of object +z, negated by
    flip_normals."""
    n = np.linalg.inv(m[:3, :3]).T @ np.array([0.0, 0.0, 1.0])
    return n / np.linalg.norm(n) * (-1 if flip else 1)


def _rays_at(m, n, spread=1.3):
    """Rays from random points towards points of the disk's plane within `spread`
    of its centre (local units), so most hit and some pass the rim."""
    local = np.concatenate([RNG.uniform(-spread, spread, (n, 2)), np.zeros((n, 1))], axis=1)
    target = local @ m[:3, :3].T + m[:3, 3]
    o = m[:3, 3] + RNG.normal(size=(n, 3)) * 3.0
    return o, (target - o) * RNG.uniform(0.3, 3.0, (n, 1))


@jax.jit
def _disk_hits_and_surfaces(dsk, center, axes, to_local, o, d):
    """disk_query (closest and any hit) and disk_surface at the closest hit, for every
    ray: one program for every trial (op by op, with the surface on the hit rays
    alone, each trial's shapes compiled anew: 11 s a parameter)."""
    n = o.shape[0]
    zero, inf = jnp.zeros(n), jnp.full(n, jnp.inf)
    t, prim = disk_query(dsk, o, d, zero, inf, False)
    rep = lambda a: jnp.broadcast_to(jnp.asarray(a, jnp.float32), (n,) + a.shape)  # noqa: E731
    surface = disk_surface(rep(center), rep(axes), rep(to_local), o, d, jnp.where(jnp.isfinite(t), t, 0.0))
    return (t, prim), disk_query(dsk, o, d, zero, inf, True), surface


@pytest.mark.parametrize("offset", [0.0, 1e4])
def test_analytic_disk_hits_match_a_float64_reference(offset):
    for trial in range(4):
        m, flip = _random_transform(offset), bool(trial % 2)
        center, axes, to_local = disk_frames(m, flip)
        dsk = disks(center[None], to_local[None], first_prim=5)
        n = 4096
        o, d = _rays_at(m, n)
        o32, d32 = (jnp.asarray(a, jnp.float32) for a in (o, d))
        (t, prim), any_hit, (p, ng, uv, p_error) = _disk_hits_and_surfaces(dsk, center, axes, to_local, o32, d32)
        # The reference sees the float32 rays; rays within 1e-4 of the rim may go either way.
        t_ref, x, y, bound = _reference_disk_hits(center, to_local, np.asarray(o32, float), np.asarray(d32, float))
        normal = _mitsuba_normal(m, flip)
        clear = np.abs(np.hypot(x, y) - 1) > 1e-4
        t, prim = np.asarray(t), np.asarray(prim)
        np.testing.assert_array_equal(np.isfinite(t)[clear], np.isfinite(t_ref)[clear])
        np.testing.assert_array_equal(np.asarray(any_hit), np.isfinite(t))
        assert np.all(prim[np.isfinite(t)] == 5) and np.all(prim[~np.isfinite(t)] == -1)
        both = np.isfinite(t) & np.isfinite(t_ref)
        assert both.sum() > n // 3
        assert np.all(np.abs(t[both] - t_ref[both]) <= bound[both]), np.max(np.abs(t - t_ref)[both] / bound[both])

        # The surface: on the plane within its error bound, Mitsuba's normal and UVs.
        k = np.flatnonzero(both)
        p64, err = np.asarray(p, float)[k], np.asarray(p_error, float)[k]
        distance = (p64 - m[:3, 3]) @ normal
        assert np.all(np.abs(distance) <= np.abs(normal) @ err.T), np.max(np.abs(distance))
        np.testing.assert_allclose(np.asarray(ng)[k], np.broadcast_to(normal, (len(k), 3)), atol=1e-6)
        # UVs of the point at the float32 t (the t's own error is checked above, and
        # a grazing ray turns it into a large step along the plane).
        c32, inv32 = (np.asarray(jnp.asarray(a, jnp.float32), float) for a in (center, to_local))
        local = (np.asarray(o32, float)[k] - c32 + t[k, None] * np.asarray(d32, float)[k]) @ inv32.T
        r_ref = np.hypot(local[:, 0], local[:, 1])
        v_ref = np.mod(np.arctan2(local[:, 1], local[:, 0]), 2 * np.pi) / (2 * np.pi)
        uv = np.asarray(uv)[k]
        np.testing.assert_allclose(uv[:, 0], r_ref, atol=2e-4 if offset else 2e-5)
        seam = np.minimum(np.abs(uv[:, 1] - v_ref), 1 - np.abs(uv[:, 1] - v_ref))
        assert np.all(seam <= np.where(r_ref > 1e-2, 2e-4 if offset else 2e-5, 0.5))


@pytest.mark.parametrize("offset", [0.0, 1e4])
def test_rays_leaving_an_analytic_disk_never_find_it_again(offset):
    """From each hit point, offset by its error bound to either side, a new ray in
    any direction must miss the disk it left (a plane is never met twice)."""
    m = _random_transform(offset)
    center, axes, to_local = disk_frames(m, False)
    dsk = disks(center[None], to_local[None], first_prim=0)
    n = 8192
    o, d = _rays_at(m, n, spread=0.95)
    o32, d32 = (jnp.asarray(a, jnp.float32) for a in (o, d))
    t, prim = disk_query(dsk, o32, d32, jnp.zeros(n), jnp.full(n, jnp.inf), False)
    hit = np.asarray(prim) == 0
    assert hit.mean() > 0.8  # the square [-0.95, 0.95]^2 is 87 % inside the unit disk
    rep = lambda a: jnp.broadcast_to(jnp.asarray(a, jnp.float32), (n,) + np.shape(a))  # noqa: E731
    p, ng, _, p_error = disk_surface(rep(center), rep(axes), rep(to_local), o32, d32, t)
    new = jnp.asarray(RNG.normal(size=(n, 3)), jnp.float32)
    origin = offset_ray_origin(p, p_error, ng, new)
    again = np.asarray(disk_query(dsk, origin, new, jnp.zeros(n), jnp.full(n, jnp.inf), True))
    assert not np.any(again[hit]), int(np.sum(again[hit]))


def test_analytic_disk_sampling_is_uniform_by_area():
    """sample_disk's points, taken back to the unit disk, pass a chi-square test
    against the uniform density 1 / pi; its density 1 / area is that of the
    ellipse's area pi s_u s_v."""
    m = np.eye(4)
    q, _ = np.linalg.qr(RNG.normal(size=(3, 3)))
    m[:3, :3] = q @ np.diag([0.4, 1.7, 1.0])
    m[:3, 3] = [0.5, -1.0, 2.0]
    center, axes, to_local = disk_frames(m, False)
    np.testing.assert_allclose(float(disk_area(jnp.asarray(axes, jnp.float32))), math.pi * 0.4 * 1.7, rtol=1e-6)

    def sample(u):
        n = u.shape[0]
        rep = lambda a: jnp.broadcast_to(jnp.asarray(a, jnp.float32), (n,) + np.shape(a))  # noqa: E731
        p, normal, pdf, _ = sample_disk(rep(center), rep(axes), u)
        local = (p - jnp.asarray(center, jnp.float32)) @ jnp.asarray(to_local, jnp.float32).T
        return local[:, :2]

    # Jitted: op by op, the sampler compiled a hundred small programs.
    result = chi2_test(jax.jit(sample), lambda x: jnp.full(x.shape[0], 1 / math.pi), "disk", sample_count=200_000)
    assert result.passed(), result
    n = 1000
    rep = lambda a: jnp.broadcast_to(jnp.asarray(a, jnp.float32), (n,) + np.shape(a))  # noqa: E731
    p, normal, pdf, _ = jax.jit(sample_disk)(rep(center), rep(axes), jnp.asarray(RNG.random((n, 2)), jnp.float32))
    np.testing.assert_allclose(np.asarray(pdf), 1 / (math.pi * 0.4 * 1.7), rtol=1e-6)
    off_plane = (np.asarray(p, float) - center) @ axes[2]
    assert np.max(np.abs(off_plane)) < 1e-5


def test_closest_hit_takes_the_nearest_of_triangles_spheres_and_disks():
    from jaxrt.bvh.spheres import spheres

    tris = RNG.uniform(-4, 4, (20, 3, 3))
    frames = [disk_frames(_random_transform(), False) for _ in range(3)]
    sph = spheres([[0.0, 0.0, 0.0], [2.0, 1.0, -1.0]], [0.8, 0.5], first_prim=len(tris))
    dsk = disks([f[0] for f in frames], [f[2] for f in frames], first_prim=len(tris) + 2)
    structure = WithAnalytic(triangles=triangle_list(tris), spheres=sph, disks=dsk)
    n = 4096
    o = RNG.uniform(-6, 6, (n, 3)).astype(np.float32)
    d = RNG.normal(size=(n, 3)).astype(np.float32)
    hit = closest_hit(structure, jnp.asarray(o), jnp.asarray(d), shard=False)
    inf = jnp.full(n, jnp.inf)
    zero = jnp.zeros(n)
    # Each kind alone, then the nearest by hand.
    only_tris = closest_hit(triangle_list(tris), jnp.asarray(o), jnp.asarray(d), shard=False)
    from jaxrt.bvh.spheres import sphere_query

    ts, ps = jax.jit(sphere_query, static_argnums=5)(sph, jnp.asarray(o), jnp.asarray(d), zero, inf, False)
    td, pd = jax.jit(disk_query, static_argnums=5)(dsk, jnp.asarray(o), jnp.asarray(d), zero, inf, False)
    ts_all = np.stack([np.asarray(only_tris.t), np.asarray(ts), np.asarray(td)])
    prims = np.stack([np.asarray(only_tris.prim), np.asarray(ps), np.asarray(pd)])
    best = np.argmin(ts_all, axis=0)
    np.testing.assert_array_equal(np.asarray(hit.prim), prims[best, np.arange(n)])
    # Triangle hits agree bit for bit.  Sphere and disk hits are the same arithmetic
    # compiled in another program, where XLA:CPU may contract a * b + c into an FMA
    # or not (see tests/test_spheres.py).  These rays are not aimed, so some nearly
    # touch a sphere, where the root's error grows like eps / sqrt(discriminant)
    # (19 ulps seen): spheres within 1e-5 relative; disks within their t's error
    # bound, which grows as a ray grazes the plane.
    t_hit, t_best = np.asarray(hit.t), ts_all[best, np.arange(n)]
    np.testing.assert_array_equal(t_hit[best == 0], t_best[best == 0])
    np.testing.assert_allclose(t_hit[best == 1], t_best[best == 1], rtol=1e-5)
    on_disk = (best == 2) & np.isfinite(t_best)
    k = np.asarray(pd)[on_disk] - dsk.first_prim
    bounds = np.stack([_reference_disk_hits(f[0], f[2], o.astype(float), d.astype(float))[3] for f in frames])
    assert np.all(np.abs(t_hit[on_disk] - t_best[on_disk]) <= bounds[:, on_disk][k, np.arange(k.size)])
    assert len(set(np.unique(best[np.isfinite(ts_all.min(0))]))) == 3  # every kind wins somewhere
    blocked = occluded(structure, jnp.asarray(o), jnp.asarray(d), shard=False)
    np.testing.assert_array_equal(np.asarray(blocked), np.isfinite(ts_all.min(0)))


def test_loader_and_importer_make_analytic_disks():
    mat = {"type": "diffuse", "reflectance": 0.5}
    desc = load_description({"camera": {}, "shapes": [{"type": "disk", "analytic": True, "material": mat}]})
    assert desc.meshes[0].analytic and desc.meshes[0].disk is not None
    with pytest.raises(SceneError, match=r"shapes\[0\]\.segments"):
        load_description({"camera": {}, "shapes": [{"type": "disk", "analytic": True, "segments": 16, "material": mat}]})
    scene = jaxrt.load_scene(ROOT_SCENES / "glass-caustic.xml")
    # The disk light is analytic, so the scene's 14 triangles (cube, floor) go in the list.
    assert scene.spec.n_disks == 1 and scene.spec.n_triangles == 14
    assert type(scene.scene.accel.triangles).__name__ == "TriangleList"


@pytest.mark.parametrize("flip_tex_coords", [False, True])
def test_analytic_disk_interaction_point_normal_side_and_polar_uvs(flip_tex_coords):
    """Rays along the axis of the unit disk, from either side: the hit point, the
    +z normal, which side was hit, and UVs ``(r, phi / 2 pi)`` (v mirrored by
    flip_tex_coords, as a fan's UVs are)."""
    from jaxrt.integrators.surface import interaction
    from jaxrt.scene.compile import compile_scene

    shape = {"type": "disk", "analytic": True, "flip_tex_coords": flip_tex_coords, "material": {"type": "diffuse", "reflectance": 0.5}}
    scene = compile_scene(load_description({"camera": {}, "shapes": [shape]}))
    o = jnp.asarray([[0.3, 0.4, 2.0], [-0.6, 0.0, -1.0], [0.0, -0.5, 1.0]], jnp.float32)
    d = jnp.asarray([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]], jnp.float32)
    hit = closest_hit(scene.scene.accel, o, d, shard=False)
    si = interaction(scene.scene, scene.spec, hit, d, o)
    np.testing.assert_allclose(np.asarray(si.p), [[0.3, 0.4, 0.0], [-0.6, 0.0, 0.0], [0.0, -0.5, 0.0]], atol=1e-6)
    np.testing.assert_allclose(np.asarray(si.ng), np.tile([0.0, 0.0, 1.0], (3, 1)), atol=1e-7)
    np.testing.assert_array_equal(np.asarray(si.front), [True, False, True])
    v = np.array([math.atan2(0.4, 0.3) / (2 * math.pi), 0.5, 0.75])
    v = 1 - v if flip_tex_coords else v
    np.testing.assert_allclose(np.asarray(si.uv), np.stack([[0.5, 0.6, 0.5], v], axis=1), atol=1e-6)


def test_disk_surface_has_finite_gradients_at_the_centre():
    """Lanes not on a disk reach disk_surface with t = 0; at the disk's centre (the
    origin of a ray that starts there) sqrt and arctan2 have infinite derivatives,
    which must not become NaN gradients of the ray."""
    import jax

    center, axes, to_local = disk_frames(np.eye(4), False)
    rep = lambda a: jnp.asarray(a, jnp.float32)[None]  # noqa: E731

    def loss(d):
        p, n, uv, err = disk_surface(rep(center), rep(axes), rep(to_local), jnp.zeros((1, 3)), d, jnp.zeros(1))
        return jnp.sum(uv) + jnp.sum(p)

    g = jax.grad(loss)(jnp.asarray([[0.3, 0.2, -1.0]], jnp.float32))
    assert np.all(np.isfinite(np.asarray(g))), g
