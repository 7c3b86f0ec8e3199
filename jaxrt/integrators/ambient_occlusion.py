"""Ambient occlusion and shading-normal integrators: real images before the path
tracer, and quick looks at geometry.

``ao`` is the one-bounce estimator of a surface under a uniform white sky of radiance
1 that its own geometry can block: ``L = Le + albedo * V``, with V the visibility of
one cosine-sampled direction within ``distance`` (so the expected value is the
albedo times the cosine-weighted unoccluded fraction).  Emitters seen directly add
their radiance; rays that escape see the scene's constant environment, or black.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxrt.bvh.query import closest_hit, occluded
from jaxrt.camera import primary_t_max
from jaxrt.float_error import offset_ray_origin
from jaxrt.integrators.surface import background, emitted, interaction
from jaxrt.materials import albedo
from jaxrt.sampling.rng import Purpose, uniforms
from jaxrt.sampling.warp import square_to_cosine_hemisphere, to_world
from jaxrt.scene.types import Scene, SceneSpec


def ao_radiance(scene: Scene, spec: SceneSpec, key, sample, pixels, origins, directions, t_min):
    """**Returns:** ``(L (n, 3), {"rays": rays traced ()})``."""
    hit = closest_hit(scene.accel, origins, directions, t_min, primary_t_max(scene.camera, directions))
    si = interaction(scene, spec, hit, directions, origins)
    # Ambient occlusion treats every surface as two-sided: look from the ray's side.
    n = jnp.where(si.front[:, None], si.ng, -si.ng)
    u = uniforms(key, sample, 1, Purpose.AMBIENT_OCCLUSION, pixels, 2)
    wi = to_world(square_to_cosine_hemisphere(u), n)
    origin = offset_ray_origin(si.p, si.p_error, n, n)
    distance = scene.integrator.get("distance", jnp.float32(jnp.inf))
    # Invalid hits get an empty interval, so they cost one box test and no more.
    t_max = jnp.where(si.valid, distance, -jnp.inf)
    blocked = occluded(scene.accel, origin, wi, 0.0, t_max)
    a = albedo(scene.materials, spec.material_kinds, scene.textures, si.material, si.uv)
    surface = emitted(scene, spec, si) + a * (~blocked)[:, None]
    radiance = jnp.where(si.valid[:, None], surface, background(scene, spec, directions))
    rays = origins.shape[0] + jnp.sum(si.valid)
    return radiance, {"rays": rays}


def normals_radiance(scene: Scene, spec: SceneSpec, key, sample, pixels, origins, directions, t_min):
    """Shading normals mapped to colours, ``(n + 1) / 2``; black where nothing is hit."""
    hit = closest_hit(scene.accel, origins, directions, t_min, primary_t_max(scene.camera, directions))
    si = interaction(scene, spec, hit, directions, origins)
    radiance = jnp.where(si.valid[:, None], 0.5 * (si.ns + 1.0), 0.0)
    return radiance, {"rays": jnp.asarray(origins.shape[0])}
