"""Analytic disks as ray-query primitives, beside a scene's triangles and spheres.

Mitsuba's ``disk`` is analytic: the unit disk ``x^2 + y^2 <= 1`` in the plane z = 0
of its object space, placed by an affine ``to_world`` (which may scale it into an
ellipse).  A fan of triangles standing in for it is a poor BVH citizen: its slivers
all meet at the centre, so their boxes overlap there and a ray near the centre
walks many of them (a 256-segment floor made envmap-sun's renders 1.13x slower
than 8 segments did, and put glass-caustic's disk light, 256 triangles, in a BVH
instead of the triangle list).  Scenes have few disks, so every ray is tested
against every disk in one fused pass, like the spheres (:mod:`jaxrt.bvh.spheres`).

A disk is stored as its centre ``c`` and the rows of ``to_local``, the inverse of
the world-from-object matrix ``A = [a_u, a_v, n]`` whose columns are the images
of object x and y and the unit normal (the side lights emit towards, flips
included).  Because ``n`` is a unit vector orthogonal to ``a_u`` and ``a_v``,
the third row of ``to_local`` is ``n`` itself: the local z of a point is its
signed distance from the plane, in world units.

A ray is tested in local coordinates: ``o_l = to_local (o - c)``,
``d_l = to_local d``, ``t = -o_l.z / d_l.z``, a hit where ``x^2 + y^2 <= 1`` at
that t (Mitsuba's test).  Subtracting the centre first keeps the test accurate far
from the world origin: near 1e4 the difference is exact for a ray origin close to
the disk.

Primitive ids: disks follow the triangles and spheres, disk ``k`` is primitive
``first_prim + k``.  Its barycentrics are 0: the hit point is recomputed from
the ray (:func:`disk_surface`).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxrt.bvh.analytic import nearest_shape
from jaxrt.float_error import disk_point_error
from jaxrt.vecmath import atan2, dot
from jaxrt.xla.upload import to_device

__all__ = ["Disks", "disks", "disk_frames", "disk_query", "disk_surface"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Disks:
    """Device arrays of the analytic disks (a pytree).

    - ``center`` (K, 3) float32, world space.
    - ``to_local`` (K, 3, 3) float32: rows map ``p - center`` to the disk's
      object x, y (the unit disk) and the signed distance along its unit normal.
    - ``first_prim``: static, the primitive id of disk 0.
    """

    center: Float[Array, "K 3"]
    to_local: Float[Array, "K 3 3"]
    first_prim: int = dataclasses.field(metadata=dict(static=True))


def disk_frames(world_from_object: np.ndarray, flip: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Host side: a disk's ``(center (3,), axes (3, 3), to_local (3, 3))`` from its
    (4, 4) affine world-from-object transform and whether its normal is flipped.

    ``axes`` rows are ``a_u, a_v, n``: the images of object x and y, and the unit
    normal, which is the transformed object +z normal (inverse transpose, as for
    a mesh's normals; so a mirroring transform keeps the normal on the side the
    object's +z maps to) negated when `flip`.

    **Raises:** ``ValueError`` for a transform that flattens the disk.
    """
    m = np.asarray(world_from_object, np.float64)
    linear = m[:3, :3]
    if not abs(np.linalg.det(linear)) > 0:
        raise ValueError("the disk's transform is singular (it flattens the disk to a line or a point)")
    a_u, a_v = linear[:, 0], linear[:, 1]
    normal = np.linalg.inv(linear).T @ np.array([0.0, 0.0, 1.0])
    normal = normal / np.linalg.norm(normal) * (-1.0 if flip else 1.0)
    axes = np.stack([a_u, a_v, normal])
    # Columns a_u, a_v, n: its inverse's rows are the local coordinates.
    to_local = np.linalg.inv(axes.T)
    return m[:3, 3].copy(), axes, to_local


def disks(center: np.ndarray, to_local: np.ndarray, first_prim: int) -> Disks:
    """Upload (K, 3) centres and (K, 3, 3) ``to_local`` matrices (:func:`disk_frames`)."""
    center = np.asarray(center, np.float32).reshape(-1, 3)
    to_local = np.asarray(to_local, np.float32).reshape(-1, 3, 3)
    if center.shape[0] != to_local.shape[0] or center.shape[0] == 0:
        raise ValueError(f"need one to_local per centre and at least one disk, got {center.shape[0]} and {to_local.shape[0]}")
    return Disks(center=to_device(center), to_local=to_device(to_local), first_prim=int(first_prim))


def _local_ray(center, to_local, origins, directions):
    """Ray origin and direction in disk coordinates: ``(x, y, z)`` of each, as
    lists of arrays broadcast over the leading axes of `center` and the rays."""
    f = origins - center
    rows = [to_local[..., i, :] for i in range(3)]
    return [dot(f, r) for r in rows], [dot(directions, r) for r in rows]


def _hit_t(o_l, d_l):
    """``(t, x, y, crosses)``: where the ray crosses the plane, the local point
    there, and whether it crosses at all (``d_l.z != 0``)."""
    crosses = d_l[2] != 0
    t = -o_l[2] / jnp.where(crosses, d_l[2], 1.0)
    return t, o_l[0] + t * d_l[0], o_l[1] + t * d_l[1], crosses


def _distances(dsk: Disks, origins, directions, t_min, t_max):
    """(K, n) distance of each ray's hit with each disk in ``[t_min, t_max)``, inf
    where there is none."""
    o_l, d_l = _local_ray(dsk.center[:, None, :], dsk.to_local[:, None], origins[None], directions[None])
    t, x, y, crosses = _hit_t(o_l, d_l)
    hit = crosses & (x * x + y * y <= 1.0) & (t >= t_min[None]) & (t < t_max[None])
    return jnp.where(hit, t, jnp.inf)


def disk_query(dsk: Disks, origins, directions, t_min, t_max, any_hit: bool):
    """Closest disk hit ``(t, prim)`` ((n,) each; inf and -1 on a miss) or, with
    `any_hit`, whether any disk is hit, for rays (n, 3) with ``t_min <= t < t_max``
    ((n,) each).  Directions need not be unit length; a zero one hits nothing."""
    return nearest_shape(_distances(dsk, origins, directions, t_min, t_max), dsk.first_prim, any_hit)


def disk_surface(center, axes, to_local, origins, directions, t):
    """Hit points of rays on their disks, per ray (n,): ``(p (n, 3), normal (n, 3),
    uv (n, 2), p_error (n, 3))``.

    The point is rebuilt from the local coordinates of ``o + t d``, so it lies on
    the disk's plane up to the rounding of ``c + x a_u + y a_v``, which
    ``p_error`` bounds.  UVs are Mitsuba's polar ones: ``u = r`` (0 at the centre,
    1 on the rim) and ``v = phi / (2 pi)`` in [0, 1), phi from object +x towards +y.

    **Arguments:** `center` (n, 3), `axes` (n, 3, 3), `to_local` (n, 3, 3) of each
    ray's disk; `origins`, `directions` (n, 3); `t` (n,).
    """
    o_l, d_l = _local_ray(center, to_local, origins, directions)
    x = o_l[0] + t * d_l[0]
    y = o_l[1] + t * d_l[1]
    xu, yv = x[:, None] * axes[:, 0], y[:, None] * axes[:, 1]
    p = center + xu + yv
    # At the centre sqrt and arctan2 have infinite derivatives, which a masking
    # `where` downstream turns into NaN gradients (lanes not on a disk arrive with
    # t = 0, possibly at a centre): evaluate both off the centre there.
    centre = (x == 0) & (y == 0)
    xs, ys = jnp.where(centre, 1.0, x), jnp.where(centre, 0.0, y)
    phi = atan2(ys, xs) / (2 * math.pi)
    r = jnp.where(centre, 0.0, jnp.sqrt(xs * xs + ys * ys))
    uv = jnp.stack([r, jnp.where(phi < 0, phi + 1.0, phi)], axis=-1)
    return p, axes[:, 2], uv, disk_point_error(center, xu, yv, axes)
