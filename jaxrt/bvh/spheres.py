"""Analytic spheres as ray-query primitives, beside a scene's triangles.

A tessellated sphere fine enough to stand in for a true one (Mitsuba's spheres are
analytic) costs 81,920 triangles and a BVH walk of ~30 steps per ray; the quadratic
costs a few dozen flops.  Scenes have few spheres, so every ray is tested against
every sphere in one fused pass (no hierarchy), after the triangle query, and the
nearer hit wins.

Primitive ids: the scene's N triangles are primitives 0 .. N-1 and sphere ``s`` is
primitive ``N + s`` (``first_prim = N``), so per-primitive arrays (material, area
emission) simply run on past the triangles.  A sphere hit's barycentrics are 0: the
hit point is recomputed from the ray (:func:`sphere_hit_point`).

Precision.  The quadratic is solved in the robust form of pbrt-v4 (Pharr et al.,
4th ed., 6.8.2): the discriminant as ``a (r - l)(r + l)`` with ``l`` the distance of
the ray's closest approach (Hearn and Baker), which keeps it accurate for rays
passing far from the centre, and the two roots as ``q / a`` and ``c / q`` without
cancellation.  A hit point is then projected back onto the sphere, so its error is
tangential plus the rounding of ``c + r n``.
:func:`jaxrt.float_error.sphere_point_error` bounds that, beside the
triangles' bounds, and :func:`jaxrt.float_error.offset_ray_origin` moves a
new ray's origin past it, so a ray leaving a sphere never finds the point it left
(tested at the origin and at 1e4).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxrt.bvh.analytic import nearest_shape
from jaxrt.vecmath import dot, normalize
from jaxrt.xla.upload import to_device

__all__ = ["Spheres", "spheres", "sphere_query", "sphere_hit_point"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Spheres:
    """Device arrays of the analytic spheres (a pytree).

    - ``center`` (S, 3) float32, ``radius`` (S,) float32 (> 0), world space.
    - ``first_prim``: static, the primitive id of sphere 0 (the scene's triangle
      count).
    """

    center: Float[Array, "S 3"]
    radius: Float[Array, " S"]
    first_prim: int = dataclasses.field(metadata=dict(static=True))


def spheres(center: np.ndarray, radius: np.ndarray, first_prim: int) -> Spheres:
    """Upload (S, 3) centres and (S,) radii as :class:`Spheres` with ids from `first_prim`."""
    center = np.asarray(center, np.float32).reshape(-1, 3)
    radius = np.asarray(radius, np.float32).reshape(-1)
    if center.shape[0] != radius.shape[0] or center.shape[0] == 0:
        raise ValueError(f"need one radius per centre and at least one sphere, got {center.shape[0]} and {radius.shape[0]}")
    if not (radius > 0).all():
        raise ValueError("sphere radii must be > 0")
    return Spheres(center=to_device(center), radius=to_device(radius), first_prim=int(first_prim))


def _distances(sph: Spheres, origins, directions, t_min, t_max):
    """(S, n) distance of each ray's first hit with each sphere in ``[t_min, t_max)``,
    inf where there is none."""
    c = sph.center[:, None, :]
    r = sph.radius[:, None]
    f = origins[None] - c
    d = directions[None]
    a = dot(d, d)
    b = dot(f, d)  # half the linear coefficient
    safe_a = jnp.where(a > 0, a, 1.0)
    closest = f - (b / safe_a)[..., None] * d
    l = jnp.sqrt(dot(closest, closest))
    disc = a * (r - l) * (r + l)  # b^2 - a c, without its cancellation
    root = jnp.sqrt(jnp.where(disc >= 0, disc, 0.0))
    q = -(b + jnp.where(b < 0, -root, root))
    cc = dot(f, f) - r * r
    t0 = q / safe_a
    t1 = cc / jnp.where(q != 0, q, 1.0)
    t1 = jnp.where(q != 0, t1, t0)
    near, far = jnp.minimum(t0, t1), jnp.maximum(t0, t1)
    inside = lambda t: (t >= t_min[None]) & (t < t_max[None])  # noqa: E731
    t = jnp.where(inside(near), near, jnp.where(inside(far), far, jnp.inf))
    return jnp.where((disc >= 0) & (a > 0), t, jnp.inf)


def sphere_query(sph: Spheres, origins, directions, t_min, t_max, any_hit: bool):
    """Closest sphere hit ``(t, prim)`` ((n,) each; inf and -1 on a miss) or, with
    `any_hit`, whether any sphere is hit, for rays (n, 3) with ``t_min <= t <
    t_max`` ((n,) each).  Directions need not be unit length; a zero one hits
    nothing."""
    return nearest_shape(_distances(sph, origins, directions, t_min, t_max), sph.first_prim, any_hit)


def sphere_hit_point(center, radius, origins, directions, t):
    """The hit point ``o + t d`` projected onto its sphere, and the outward unit
    normal there: ``(p (n, 3), n (n, 3))``.  The projection removes the error of the
    root along the normal (the dangerous direction for a new ray's origin)."""
    n = normalize((origins - center) + t[:, None] * directions)
    return center + radius[:, None] * n, n

