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
from jaxrt.bvh.query import Hit
from jaxrt.bvh.spheres import sphere_hit_point
from jaxrt.float_error import point_error, sphere_point_error
from jaxrt.lights.environment import environment_radiance
from jaxrt.scene.types import Scene, SceneSpec
from jaxrt.vecmath import dot, normalize
from jaxrt.vocabulary import ENVIRONMENT_KINDS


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
    kinds = [k for k in ENVIRONMENT_KINDS if k in spec.emitter_kinds]
    if not kinds:
        return jnp.zeros(direction.shape, jnp.float32)

    with jax.named_scope(f"emitter.{kinds[0]}"):
        return environment_radiance(scene.emitters, direction)
