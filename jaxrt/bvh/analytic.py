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

__all__ = ["WithAnalytic"]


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
