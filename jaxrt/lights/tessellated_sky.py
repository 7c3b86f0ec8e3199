"""The sky as a tessellated sphere of constant-radiance spherical triangles.

The lecture's alternative to sampling an environment image pixel by pixel: cover
the sphere of directions with triangles (a subdivided icosahedron, nearly equal
in size) and give each the *average* environment radiance over its solid angle.
The sky then becomes a small set of large, uniformly bright emitters, which an
integrator can sample like area lights (or sum in closed form for diffuse
surfaces).  The price is blur: detail smaller than a triangle (a sun) is smeared
over its triangle.

Everything here is host side (numpy); the radiance lookups run through the jitted
:func:`jaxrt.lights.envmap.env_radiance` (or any direction -> radiance function).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import numpy as np

__all__ = ["tessellate_sky", "spherical_triangle_solid_angle", "triangle_strata"]


def spherical_triangle_solid_angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Solid angle (sr) of spherical triangles with unit vertices (..., 3) each.

    Van Oosterom & Strackee (1983):
    ``tan(omega / 2) = |a . (b x c)| / (1 + a.b + b.c + c.a)``; ``arctan2`` keeps
    the right branch for triangles larger than a hemisphere.
    """
    triple = np.abs(np.einsum("...i,...i->...", a, np.cross(b, c)))
    denom = 1 + np.einsum("...i,...i->...", a, b) + np.einsum("...i,...i->...", b, c) + np.einsum("...i,...i->...", c, a)
    return 2 * np.arctan2(triple, denom)


def triangle_strata(k: int) -> np.ndarray:
    """(k^2, 3) barycentric centroids of the k^2 equal-area sub-triangles of a
    triangle cut into k parts per edge: stratified, equally weighted area samples."""
    pts = []
    for i in range(k):
        for j in range(k - i):
            pts.append(((i + 1 / 3) / k, (j + 1 / 3) / k))  # upward sub-triangle
            if i + j <= k - 2:
                pts.append(((i + 2 / 3) / k, (j + 2 / 3) / k))  # downward one
    b = np.asarray(pts)
    return np.concatenate([b, 1 - b.sum(axis=1, keepdims=True)], axis=1)


_ENV_RADIANCE = None
_CUBE_RADIANCE = None


def _radiance_function(env) -> Callable:
    if callable(env):
        return env
    from jaxrt.lights.cubemap import CubeMap, cube_radiance
    from jaxrt.lights.envmap import EnvironmentMap, env_radiance

    global _ENV_RADIANCE, _CUBE_RADIANCE
    # Jitted once per process (the map is an argument, so new maps of the same
    # shape reuse the compiled lookup).
    if _ENV_RADIANCE is None:
        _ENV_RADIANCE, _CUBE_RADIANCE = jax.jit(env_radiance), jax.jit(cube_radiance)

    if isinstance(env, EnvironmentMap):
        return lambda d: _ENV_RADIANCE(env, d)
    if isinstance(env, CubeMap):
        return lambda d: _CUBE_RADIANCE(env, d)
    raise TypeError(f"expected an EnvironmentMap, a CubeMap or a callable, got {type(env).__name__}")


def tessellate_sky(
    env, subdivisions: int = 3, samples_per_edge: int = 8, batch: int = 1 << 18
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Average the environment's radiance over the triangles of an icosphere.

    **Arguments:**

    - `env`: an :class:`~jaxrt.lights.envmap.EnvironmentMap`, a
      :class:`~jaxrt.lights.cubemap.CubeMap`, or a function ``(n, 3) world
      directions -> (n, 3) radiance``.
    - `subdivisions`: icosphere subdivisions (``20 * 4**subdivisions`` triangles).
    - `samples_per_edge`: k; each triangle is supersampled with k^2 stratified
      directions.
    - `batch`: directions per radiance call.

    **Returns:** ``(directions, radiance, solid_angle)``: (T, 3, 3) unit vertex
    directions of every spherical triangle, (T, 3) its average radiance
    (W / (sr m^2)) over its solid angle, and (T,) its solid angle (sr, exact; they
    sum to 4 pi).

    The average is over solid angle: the stratified points are equal-area on the
    flat triangle, and each is weighted by the projection's Jacobian
    ``d omega / d A = |n . p| / |p|^3`` (n the flat triangle's unit normal, p the
    point on it), so that every direction counts by the solid angle it stands for.
    """
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    verts = np.asarray(sphere.vertices, np.float64)
    verts /= np.linalg.norm(verts, axis=1, keepdims=True)
    tri = verts[np.asarray(sphere.faces)]  # (T, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)

    bary = triangle_strata(samples_per_edge)  # (S, 3)
    points = np.einsum("sk,tkc->tsc", bary, tri)  # (T, S, 3) on the flat triangles
    dist = np.linalg.norm(points, axis=-1)
    jac = np.abs(np.einsum("tsc,tc->ts", points, normal)) / dist**3
    dirs = (points / dist[..., None]).reshape(-1, 3).astype(np.float32)

    radiance_fn = _radiance_function(env)
    values = np.concatenate(
        [np.asarray(radiance_fn(dirs[i : i + batch]), np.float64) for i in range(0, len(dirs), batch)]
    ).reshape(points.shape[0], points.shape[1], 3)
    weight = jac / jac.sum(axis=1, keepdims=True)
    radiance = np.einsum("ts,tsc->tc", weight, values)
    solid_angle = spherical_triangle_solid_angle(tri[:, 0], tri[:, 1], tri[:, 2])
    return tri, radiance, solid_angle
