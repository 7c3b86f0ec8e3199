"""A scene's few-triangle shapes in a triangle list, beside a BVH of its meshes.

A room's floor and walls (rectangles, cubes: 2-12 triangles each) put in the same BVH
as its detailed meshes make the BVH's root box the whole room, so every ray walks
the tree.  Tested apart, against every ray in one fused pass like a small scene's
:class:`~jaxrt.bvh.triangle_list.TriangleList`, they leave the BVH the box of the
meshes alone, and the walk's root-box filter (``wanted`` in
:func:`jaxrt.bvh.traverse._traverse`) skips the rays that never enter it
(measured on spot-point: experiments/results/bvh.md, "Walk design").

The list is queried first; the walk then only looks for hits nearer than the
list's (its interval ends at the list's hit, so a tie at exactly equal t goes to the
list), and an occlusion query walks only the rays the list left unoccluded.
Primitive ids are the scene's: the BVH's ``prim_ids`` and the list's ``ids`` map
their own triangle orders back to the input order.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from jaxrt.bvh.traverse import BVH, bvh_from_triangles
from jaxrt.bvh.triangle_list import TriangleList, triangle_list
from jaxrt.xla.upload import to_device

__all__ = ["SIMPLE_SHAPE_TRIANGLES", "SplitTriangles", "split_triangles"]

# Shapes of at most this many triangles go to the list (a cube has 12).
SIMPLE_SHAPE_TRIANGLES = 12


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SplitTriangles:
    """``mesh``: a :class:`~jaxrt.bvh.traverse.BVH` whose ``prim_ids`` are scene
    triangle ids; ``simple``: a :class:`TriangleList`; ``ids`` (M,) int32: the scene
    triangle id of each of the list's triangles."""

    mesh: BVH
    simple: TriangleList
    ids: jax.Array


def split_triangles(triangles: np.ndarray, simple: np.ndarray, **build) -> SplitTriangles:
    """`triangles` (N, 3, 3); `simple` (N,) bool, the triangles that go to the list
    (some, not all); `build`: :func:`~jaxrt.bvh.traverse.bvh_from_triangles`'s
    options for the BVH of the rest."""
    simple = np.asarray(simple, bool)
    if simple.all() or not simple.any():
        raise ValueError("a split needs triangles on both sides")
    triangles = np.asarray(triangles)
    ids = np.arange(len(triangles), dtype=np.int32)
    mesh = bvh_from_triangles(triangles[~simple], **build)
    mesh = dataclasses.replace(mesh, prim_ids=to_device(ids[~simple][np.asarray(mesh.prim_ids)]))
    return SplitTriangles(mesh=mesh, simple=triangle_list(triangles[simple]), ids=to_device(ids[simple]))
