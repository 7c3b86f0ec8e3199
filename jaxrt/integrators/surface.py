"""Surface interactions: what a closest hit means at the hit point.

Traversal reports a primitive and barycentrics; everything else (position, normals,
UVs, material) is re-evaluated here from the triangle's vertices, which is also the
point where derivatives with respect to geometry will enter later.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxrt.bvh.traverse import Hit
from jaxrt.scene.compile import Scene, SceneSpec
from jaxrt.vecmath import normalize


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Interaction:
    """Per ray (n,): ``valid`` (a surface was hit), ``p`` (n, 3) position, ``ng`` (n, 3)
    unit geometric normal (the winding's, not flipped), ``ns`` (n, 3) unit shading
    normal (``ng`` without vertex normals), ``uv`` (n, 2), ``prim`` and ``material``
    (int32, clamped to 0 where invalid), ``front`` (the ray arrived on the side ``ng``
    points to), ``t``, and ``magnitude`` (n, 1): the largest vertex coordinate of the
    hit triangle, which bounds the float32 error of ``p``."""

    valid: jax.Array
    p: jax.Array
    ng: jax.Array
    ns: jax.Array
    uv: jax.Array
    prim: jax.Array
    material: jax.Array
    front: jax.Array
    t: jax.Array
    magnitude: jax.Array


def interaction(scene: Scene, spec: SceneSpec, hit: Hit, direction: jax.Array) -> Interaction:
    """Evaluate the hit points of rays with `direction` (n, 3)."""
    valid = hit.prim >= 0
    prim = jnp.maximum(hit.prim, 0)
    v = scene.geometry.vertices[prim]
    b1, b2 = hit.b1[:, None], hit.b2[:, None]
    b0 = 1.0 - b1 - b2
    p = b0 * v[:, 0] + b1 * v[:, 1] + b2 * v[:, 2]
    ng = normalize(jnp.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]))
    if spec.has_shading_normals:
        n = scene.geometry.normals[prim]
        ns = normalize(b0 * n[:, 0] + b1 * n[:, 1] + b2 * n[:, 2])
    else:
        ns = ng
    if spec.has_uvs:
        t = scene.geometry.uvs[prim]
        uv = b0 * t[:, 0] + b1 * t[:, 1] + b2 * t[:, 2]
    else:
        uv = jnp.concatenate([hit.b1[:, None], hit.b2[:, None]], axis=-1)
    front = jnp.sum(ng * direction, axis=-1) < 0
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
        magnitude=jnp.max(jnp.abs(v), axis=(1, 2))[:, None],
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


def spawn_offset(si: Interaction) -> jax.Array:
    """Distance (n, 1) to push secondary-ray origins off the surface along the normal.

    A float32 hit point interpolated from a triangle carries an error of a few ulps of
    the triangle's largest coordinate, and the watertight test's own t has about ten;
    2^-18 (64 ulps) of that magnitude clears both.  It is deliberately local: an
    offset scaled by the whole scene's size (a large floor) would lift every ray
    visibly and bias short-range occlusion.
    """
    return 2.0**-18 * jnp.maximum(si.magnitude, jnp.max(jnp.abs(si.p), axis=-1, keepdims=True)) + 1e-30
