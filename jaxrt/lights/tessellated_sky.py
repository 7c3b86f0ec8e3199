"""The sky as a tessellated sphere of constant-radiance spherical triangles.

The lecture's alternative to sampling an environment image pixel by pixel: cover
the sphere of directions with triangles (a subdivided icosahedron, nearly equal
in size) and give each the *average* environment radiance over its solid angle.
The sky then becomes a small set of large, uniformly bright emitters, which an
integrator can sample like area lights (or sum in closed form for diffuse
surfaces).  The price is blur: detail smaller than a triangle (a sun) is smeared
over its triangle.

The averages are built on the host (numpy); the radiance lookups run through the
jitted :func:`jaxrt.lights.envmap.env_radiance` (or any direction -> radiance
function).  :class:`TessellatedSky` turns them into a jittable NEE sampler.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.color import luminance
from jaxrt.lights.area import sample_triangle
from jaxrt.lights.cubemap import CubeMap, cube_radiance
from jaxrt.lights.envmap import EnvironmentMap, direction_to_uv, env_radiance, uv_to_direction
from jaxrt.sampling.discrete import DiscreteDistribution, build_discrete, sample_discrete
from jaxrt.xla.upload import to_device

__all__ = ["tessellate_sky", "spherical_triangle_solid_angle", "triangle_strata", "sample_tessellated_sky_triangle"]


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


# ----------------------------------------------------------- as a sampling strategy
#
# The lecture lights the scene with the triangles themselves, each carrying its
# average colour, which replaces the sky by an approximation.  jaxrt uses the
# tessellation only to choose directions: a triangle in proportion to its power
# (luminance of its average radiance x solid angle), then a point uniform on the
# flat triangle, projected to the unit sphere; the sample is weighted by the true
# sky radiance along it over the exact density, so the estimate stays unbiased and
# only its variance depends on how well the triangles follow the sky.
#
# Density of a direction w from flat triangle t (area A_t, unit normal n_t), with the
# point p = w |p| on it: p(w) = P(t) |p|^2 / (A_t |n_t . w|).  For MIS weights a
# BSDF-sampled ray that escapes needs the density of its direction too; finding its
# triangle among T would cost T tests per ray, so both techniques' MIS weights use a
# tabulated density instead (the exact one at the centre of each cell of a lat-long
# grid).  MIS only needs its weights to sum to one over the techniques, which holds
# when both sides use the same function; the NEE estimate itself divides by the
# exact density.


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TessellatedSky:
    """Device arrays of the tessellated-sky sampler (see above): ``corners`` (T, 3, 3)
    flat-triangle vertices on the unit sphere, ``area`` (T,), ``normal`` (T, 3), the
    triangle choice ``dist``, ``mis_pdf`` (H, W) the tabulated density per sr
    over a lat-long grid (Mitsuba's convention, world frame), and ``radiance``
    (T, 3) each triangle's average radiance (the lecture's light, for
    ``env_sampling: tessellated_average``)."""

    corners: jax.Array
    area: jax.Array
    normal: jax.Array
    dist: DiscreteDistribution
    mis_pdf: jax.Array
    radiance: jax.Array


_MIS_GRID = (128, 256)


def tessellated_sky_sampler(env, subdivisions: int = 3) -> TessellatedSky:
    """Build the sampler for an environment (anything :func:`tessellate_sky`
    accepts).  A floor of 1e-3 of the mean triangle power keeps every direction
    reachable (the sky may be brighter there than its average says)."""

    tri, radiance, solid_angle = tessellate_sky(env, subdivisions)
    power = np.maximum(luminance(radiance), 0.0) * solid_angle
    power = np.maximum(power, 1e-3 * max(power.mean(), 1e-30))
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    dist = build_discrete(power)
    # Tabulated density: the exact density at each grid centre's direction.
    h, w = _MIS_GRID
    v, u = np.meshgrid((np.arange(h) + 0.5) / h, (np.arange(w) + 0.5) / w, indexing="ij")
    d = np.asarray(uv_to_direction(jnp.asarray(np.stack([u, v], -1).reshape(-1, 2), jnp.float32)), np.float64)
    grid = _exact_pdf(tri, normal, area, np.asarray(dist.pmf, np.float64), d)
    f32 = jnp.float32
    return TessellatedSky(
        corners=to_device(tri, f32),
        area=to_device(area, f32),
        normal=to_device(normal, f32),
        dist=dist,
        mis_pdf=to_device(grid.reshape(h, w), f32),
        radiance=to_device(radiance, f32),
    )


def _exact_pdf(tri, normal, area, pmf, d) -> np.ndarray:
    """Density per sr of directions `d` (m, 3) (host, float64).  The triangle that
    contains a direction is among those whose normals it is closest to (the
    icosphere's triangles are nearly regular): the best 8 are tested."""
    d = np.asarray(d, np.float64)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    offset = np.sum(normal * tri[:, 0], axis=1)  # (T,) plane offsets n . v0
    candidates = np.argpartition(-(d @ normal.T), 8, axis=1)[:, :8]  # (m, 8)
    pdf = np.zeros(len(d))
    found = np.zeros(len(d), bool)
    for c in range(candidates.shape[1]):
        t = candidates[:, c]
        nd = np.sum(normal[t] * d, axis=1)
        s = offset[t] / np.where(nd > 0, nd, 1.0)  # the ray along d meets t's plane at s d
        p = s[:, None] * d
        inside = (nd > 0) & ~found
        for k in range(3):
            edge = np.cross(tri[t, (k + 1) % 3] - tri[t, k], p - tri[t, k])
            inside &= np.sum(edge * normal[t], axis=1) >= -1e-9
        pdf[inside] = pmf[t[inside]] * s[inside] ** 2 / (area[t[inside]] * nd[inside])
        found |= inside
    return pdf


def tessellated_sky_pdf(sky: TessellatedSky, d) -> np.ndarray:
    """The exact density per sr (m,) with which :func:`sample_tessellated_sky`
    draws directions `d` (m, 3) (host, numpy; for tests and tables)."""
    as64 = lambda x: np.asarray(x, np.float64)  # noqa: E731
    return _exact_pdf(as64(sky.corners), as64(sky.normal), as64(sky.area), as64(sky.dist.pmf), d)


def sample_tessellated_sky(sky: TessellatedSky, u_triangle, u_point):
    """Directions (n, 3) and their exact density per sr (n,), for uniforms (n,) and
    (n, 2)."""
    w, pdf, _ = sample_tessellated_sky_triangle(sky, u_triangle, u_point)
    return w, pdf


def sample_tessellated_sky_triangle(sky: TessellatedSky, u_triangle, u_point):
    """:func:`sample_tessellated_sky` and the index (n,) of the triangle each
    direction was drawn from."""

    t, pmf, _ = sample_discrete(sky.dist, u_triangle)
    p, _, _ = sample_triangle(sky.corners[t], u_point)
    r2 = jnp.sum(p * p, axis=-1)
    w = p / jnp.sqrt(r2)[:, None]
    cos = jnp.abs(jnp.sum(sky.normal[t] * w, axis=-1))
    return w, pmf * r2 / (sky.area[t] * jnp.maximum(cos, 1e-12)), t


def tessellated_sky_mis_pdf(sky: TessellatedSky, d):
    """The tabulated density (n,) used in MIS weights, by nearest grid cell."""

    h, w = sky.mis_pdf.shape
    uv = direction_to_uv(d)
    i = jnp.clip((uv[:, 1] * h).astype(jnp.int32), 0, h - 1)
    j = jnp.clip((uv[:, 0] * w).astype(jnp.int32), 0, w - 1)
    return sky.mis_pdf[i, j]
