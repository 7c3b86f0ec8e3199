"""Surface interactions: what a closest hit means at the hit point.

Traversal reports a primitive and barycentrics; everything else (position, normals,
UVs, material) is re-evaluated here from the triangle's vertices, which is also the
point where derivatives with respect to geometry will enter later.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxrt.bvh.disks import disk_surface
from jaxrt.bvh.spheres import sphere_hit_point
from jaxrt.bvh.traverse import Hit
from jaxrt.scene.compile import Scene, SceneSpec
from jaxrt.vecmath import component_max, dot, normalize


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Interaction:
    """Per ray (n,): ``valid`` (a surface was hit), ``p`` (n, 3) position, ``ng`` (n, 3)
    unit geometric normal (the winding's, not flipped), ``ns`` (n, 3) unit shading
    normal (``ng`` without vertex normals), ``uv`` (n, 2), ``prim`` and ``material``
    (int32, clamped to 0 where invalid), ``front`` (the ray arrived on the side ``ng``
    points to), ``t``, and ``p_error`` (n, 3): a per-axis bound on how far the float32
    ``p`` may lie from the true point on the triangle (:func:`point_error`)."""

    valid: jax.Array
    p: jax.Array
    ng: jax.Array
    ns: jax.Array
    uv: jax.Array
    prim: jax.Array
    material: jax.Array
    front: jax.Array
    t: jax.Array
    p_error: jax.Array


def interaction(scene: Scene, spec: SceneSpec, hit: Hit, direction: jax.Array, origin: jax.Array | None = None) -> Interaction:
    """Evaluate the hit points of rays with `direction` (n, 3).  Scenes with analytic
    spheres or disks need the rays' `origin` (n, 3) too: a sphere hit is ``o + t d``
    projected onto the sphere, a disk hit ``o + t d`` rebuilt from its disk
    coordinates."""
    valid = hit.prim >= 0
    prim = jnp.maximum(hit.prim, 0)
    n_tri = spec.n_triangles
    tri = jnp.minimum(prim, n_tri - 1) if spec.n_spheres or spec.n_disks else prim
    v = scene.geometry.vertices[tri]
    b1, b2 = hit.b1[:, None], hit.b2[:, None]
    b0 = 1.0 - b1 - b2
    p = b0 * v[:, 0] + b1 * v[:, 1] + b2 * v[:, 2]
    p_error = point_error(v, b0 * v[:, 0], b1 * v[:, 1], b2 * v[:, 2], p)
    ng = normalize(jnp.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]))
    if spec.has_shading_normals:
        n = scene.geometry.normals[tri]
        ns = normalize(b0 * n[:, 0] + b1 * n[:, 1] + b2 * n[:, 2])
    else:
        ns = ng
    if spec.has_uvs:
        t = scene.geometry.uvs[tri]
        uv = b0 * t[:, 0] + b1 * t[:, 1] + b2 * t[:, 2]
    else:
        uv = jnp.concatenate([hit.b1[:, None], hit.b2[:, None]], axis=-1)
    if (spec.n_spheres or spec.n_disks) and origin is None:
        raise ValueError("interaction() needs the rays' origins in a scene with analytic spheres or disks")
    geo = scene.geometry
    first_disk = n_tri + spec.n_spheres
    if spec.n_spheres:
        in_range = (prim >= n_tri) & (prim < first_disk)
        on_sphere = in_range[:, None]
        k = jnp.clip(prim - n_tri, 0, spec.n_spheres - 1)
        radius = geo.sphere_radius[k]
        t_hit = jnp.where(valid & in_range, hit.t, 0.0)
        p_s, n_s = sphere_hit_point(geo.sphere_center[k], radius, origin, direction, t_hit)
        n_s = jnp.where(geo.sphere_inward[k][:, None], -n_s, n_s)
        p = jnp.where(on_sphere, p_s, p)
        p_error = jnp.where(on_sphere, sphere_point_error(p_s, radius), p_error)
        ng = jnp.where(on_sphere, n_s, ng)
        ns = jnp.where(on_sphere, n_s, ns)
        # Analytic spheres carry no UVs (textures need a mesh's); (0, 0) like a
        # triangle vertex's.
        uv = jnp.where(on_sphere, 0.0, uv)
    if spec.n_disks:
        on_disk = valid & (prim >= first_disk)
        k = jnp.clip(prim - first_disk, 0, spec.n_disks - 1)
        t_hit = jnp.where(on_disk, hit.t, 0.0)
        p_d, n_d, uv_d, err_d = disk_surface(geo.disk_center[k], geo.disk_axes[k], geo.disk_to_local[k], origin, direction, t_hit)
        uv_d = jnp.where(geo.disk_flip_v[k][:, None], jnp.stack([uv_d[:, 0], 1.0 - uv_d[:, 1]], axis=-1), uv_d)
        on_disk = on_disk[:, None]
        p = jnp.where(on_disk, p_d, p)
        p_error = jnp.where(on_disk, err_d, p_error)
        ng = jnp.where(on_disk, n_d, ng)
        ns = jnp.where(on_disk, n_d, ns)
        uv = jnp.where(on_disk, uv_d, uv)
    front = dot(ng, direction) < 0
    return Interaction(
        valid=valid,
        p=p,
        ng=ng,
        ns=ns,
        uv=uv,
        prim=prim,
        material=scene.geometry.material[prim],
        front=front,
        t=hit.t,
        p_error=p_error,
    )


def emitted(scene: Scene, spec: SceneSpec, si: Interaction) -> jax.Array:
    """Radiance (n, 3) emitted by area lights towards the ray that found `si`;
    one-sided lights emit only on the side their normal faces."""
    if "area" not in spec.emitter_kinds:
        return jnp.zeros(si.p.shape, jnp.float32)
    with jax.named_scope("emitter.area"):
        le = scene.emitters.area_radiance[si.prim]
        facing = si.front | scene.emitters.area_two_sided[si.prim]
        return jnp.where((si.valid & facing)[:, None], le, 0.0)


def background(scene: Scene, spec: SceneSpec, direction: jax.Array) -> jax.Array:
    """Radiance (n, 3) arriving along escaped rays from the environment, if any."""
    kinds = [k for k in ("constant", "envmap", "skybox") if k in spec.emitter_kinds]
    if not kinds:
        return jnp.zeros(direction.shape, jnp.float32)
    from jaxrt.lights.environment import environment_radiance

    with jax.named_scope(f"emitter.{kinds[0]}"):
        return environment_radiance(scene.emitters, direction)


def gamma(n: int) -> float:
    """pbrt's bound on the relative error of n float32 roundings, n eps / (1 - n eps)."""
    eps = 2.0**-24
    return n * eps / (1 - n * eps)


# The watertight test works on vertices relative to the ray origin, so its own
# error scales with the triangle's extent, not with its distance from the world
# origin: an origin closer to the plane than a few ulps of that extent can still see
# the surface it left (pbrt-v4 rejects such hits with a per-test t bound instead).
_TEST_ERROR = 16 * 2.0**-24


def point_error(v: jax.Array, bv0: jax.Array, bv1: jax.Array, bv2: jax.Array, p: jax.Array) -> jax.Array:
    """Per-axis error bound (n, 3) of ``p = b0 v0 + b1 v1 + b2 v2`` in float32.

    The interpolation's rounding, ``gamma(4) * sum_i |b_i v_i|`` (pbrt-v4's bound,
    Pharr et al., 4th ed., 6.8.4, with its constant 7 cut to what this evaluation
    needs: three roundings per term, plus one for weights that sum to 1 only within
    an ulp because ``b0 = 1 - b1 - b2`` is itself rounded), plus ``_TEST_ERROR``
    times the triangle's extent around ``p`` for the intersection test's own
    rounding.  Near 1e4 the first term is 2.4 mm per axis; near the origin the
    second keeps the bound non-zero on axis-aligned planes, where the first
    vanishes.  (Any weights give a point of the triangle's plane, so the test's
    error in the barycentrics themselves does not count.)

    **Arguments:** `v` (n, 3, 3) the vertices, `bv0`, `bv1`, `bv2` (n, 3) the
    products ``b_i v_i``, `p` (n, 3) their sum.
    """
    extent = component_max(component_max(jnp.abs(v - p[:, None, :])))[:, None]
    return gamma(4) * (jnp.abs(bv0) + jnp.abs(bv1) + jnp.abs(bv2)) + _TEST_ERROR * extent


def triangle_point_error(v: jax.Array, p: jax.Array) -> jax.Array:
    """:func:`point_error` for a point with non-negative barycentrics summing to one
    (a light sample from :func:`jaxrt.lights.area.sample_triangle`, whose weights
    are rounded like the hit's), bounding ``sum_i |b_i v_i|`` by ``max_i |v_i|`` per
    axis."""
    extent = component_max(component_max(jnp.abs(v - p[:, None, :])))[:, None]
    return gamma(4) * component_max(jnp.swapaxes(jnp.abs(v), 1, 2)) + _TEST_ERROR * extent


def sphere_point_error(p: jax.Array, radius: jax.Array) -> jax.Array:
    """Per-axis bound (n, 3) on how far the float32 point `p` (n, 3), projected onto a
    sphere of `radius` (n,) by :func:`jaxrt.bvh.spheres.sphere_hit_point`, may lie
    from the true sphere: ``gamma(5) (|p| + r)`` plus ``_TEST_ERROR`` times r.

    pbrt-v4 bounds only ``gamma(5) |p|``, with the centre at its object-space origin.
    In world space that vanishes on an axis where p is near 0, and there rays leaving
    the sphere found it again (tests/test_spheres.py fails without the radius terms):
    the rounding of ``r n`` and the error of the next ray's root are a few ulps of r,
    wherever the sphere is.  ``_TEST_ERROR`` (16 ulps) is the triangles' margin for
    the same thing.
    """
    return gamma(5) * jnp.abs(p) + (_TEST_ERROR + gamma(5)) * radius[:, None]


def offset_ray_origin(p: jax.Array, p_error: jax.Array, ng: jax.Array, w: jax.Array) -> jax.Array:
    """Move points (n, 3) off their surface, to the side of `ng` that `w` points to,
    just past their error box (pbrt-v4's ``OffsetRayOrigin``).

    The box of half-widths `p_error` around ``p`` holds the true surface point; its
    extent along the unit normal `ng` is ``dot(|ng|, p_error)``, so moving that far
    along ``+-ng`` puts the origin on the chosen side of the surface.  Each coordinate
    is then rounded one ulp further away, so the float32 addition cannot bring it
    back.  Cost: about 20 elementwise operations per ray.

    **Arguments:** `p`, `p_error`, `ng` (unit), `w` (n, 3): points, their error
    bounds, geometric normals and the directions the new rays leave along.

    **Returns:** (n, 3) ray origins, detached from derivatives.
    """
    # Ray origins only feed ray queries, which run on detached rays anyway (and
    # nextafter has no derivative).
    p, p_error, ng, w = (jax.lax.stop_gradient(x) for x in (p, p_error, ng, w))
    d = dot(jnp.abs(ng), p_error)[:, None]
    offset = d * ng
    offset = jnp.where(dot(w, ng)[:, None] < 0, -offset, offset)
    po = p + offset
    po = jnp.where(offset > 0, jnp.nextafter(po, jnp.inf), jnp.where(offset < 0, jnp.nextafter(po, -jnp.inf), po))
    return po

