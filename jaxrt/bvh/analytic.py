"""A triangle query structure plus the scene's analytic shapes.

Primitive ids run over the triangles first (0 .. N-1), then the analytic spheres
(:mod:`jaxrt.bvh.spheres`, N .. N+S-1), then the analytic disks
(:mod:`jaxrt.bvh.disks`, N+S .. N+S+K-1), so per-primitive arrays (material,
area emission) simply run on past the triangles.  The ray queries of
:mod:`jaxrt.bvh.traverse` test the triangles, then every sphere and every disk in
one pass each, and the nearest hit wins (ties go to the earlier kind).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxrt.vecmath import component_any, first_minimum

__all__ = ["WithAnalytic", "nearest_shape"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class WithAnalytic:
    """A :class:`~jaxrt.bvh.traverse.BVH` or
    :class:`~jaxrt.bvh.triangle_list.TriangleList` (``triangles``) plus
    :class:`~jaxrt.bvh.spheres.Spheres` and :class:`~jaxrt.bvh.disks.Disks`
    (either None when the scene has none); the ray queries accept it wherever they
    accept the former."""

    triangles: object
    spheres: object = None
    disks: object = None


def nearest_shape(dist: jax.Array, first_prim: int, any_hit: bool):
    """From (K, n) distances of each ray's hit with each of K shapes (inf for none):
    the nearest ``(t, prim)`` ((n,) each; inf and -1 on a miss; ties to the lower
    index), or with `any_hit` whether any shape is hit.  Over the few shapes one by
    one, not as reductions (see :mod:`jaxrt.vecmath`: XLA:CPU makes each reduction
    a library call that splits the fusion around it)."""
    if any_hit:
        return component_any(jnp.moveaxis(dist < jnp.inf, 0, -1))
    t, k = first_minimum(dist)
    return t, jnp.where(t < jnp.inf, first_prim + k, -1)
