"""Ray-query test cases shared by the BVH and triangle-list tests (and usable by
benchmarks): a closed cube of exactly representable grid triangles, and ray sets
that stress the hard cases of a watertight test (axis-aligned rays, rays through
vertices and edges, rays leaving surfaces)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.bvh.triangle import intersect_triangles, permute_axes, shear_ray

__all__ = ["box_grid", "query_rays", "pairwise_t"]


def box_grid(n: int = 8) -> np.ndarray:
    """A closed cube [-1,1]^3 whose faces are n x n grids: many coplanar triangles
    and exactly representable axis-aligned edges."""
    g = np.linspace(-1.0, 1.0, n + 1)
    tris = []
    for axis in range(3):
        for side in (-1.0, 1.0):
            for i in range(n):
                for j in range(n):
                    quad = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = np.zeros(3)
                        p[axis] = side
                        p[(axis + 1) % 3] = g[i + di]
                        p[(axis + 2) % 3] = g[j + dj]
                        quad.append(p)
                    a, b, c, d = quad
                    if side < 0:
                        b, d = d, b
                    tris += [(a, b, c), (a, c, d)]
    return np.asarray(tris, dtype=np.float32)


def query_rays(tris: np.ndarray, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, dict[str, slice]]:
    """(n, 3) origins and directions of test rays for the (N, 3, 3) triangles
    `tris`, and the slice of each kind: ``aimed`` at surface points from outside,
    ``random`` directions from outside, ``axis``-aligned directions (zero components
    of either sign), aimed exactly at a ``vertex`` or an ``edge`` midpoint, and rays
    leaving ``surface`` points."""
    rng = np.random.default_rng(seed)
    lo, hi = tris.reshape(-1, 3).min(0), tris.reshape(-1, 3).max(0)
    centre, size = 0.5 * (lo + hi), (hi - lo).max()
    kinds = ["aimed", "random", "axis", "vertex", "edge", "surface"]
    counts = [n // 5 * 2, n // 10 * 2, n // 10, n // 10, n // 10]
    counts.append(n - sum(counts))
    origins, dirs, slices, start = [], [], {}, 0

    def outside(m):
        return centre + rng.normal(size=(m, 3)) * size

    def surface_points(m):
        t = tris[rng.integers(0, len(tris), m)]
        r1, r2 = rng.random((2, m, 1))
        s = np.sqrt(r1)
        return (1 - s) * t[:, 0] + s * (1 - r2) * t[:, 1] + s * r2 * t[:, 2]

    for kind, m in zip(kinds, counts):
        if kind == "aimed":
            o = outside(m)
            d = surface_points(m) - o
        elif kind == "random":
            o = outside(m)
            d = rng.normal(size=(m, 3))
        elif kind == "axis":
            o = outside(m) * 0.3
            d = np.zeros((m, 3))
            # One, two or three zero components, either sign.
            mask = rng.random((m, 3)) < 0.5
            mask[np.arange(m), rng.integers(0, 3, m)] = True
            d[mask] = rng.choice([-1.0, 1.0], size=mask.sum()) * rng.uniform(0.5, 2, mask.sum())
            keep_one = rng.random(m) < 0.5
            single = np.zeros((m, 3))
            single[np.arange(m), rng.integers(0, 3, m)] = rng.choice([-1.0, 1.0], size=m)
            d = np.where(keep_one[:, None], single, d)
            # Axis rays through the centre plane of the box hit its grid edges exactly.
            o = np.where(rng.random((m, 1)) < 0.3, np.round(o * 4) / 4, o)
        elif kind in ("vertex", "edge"):
            t = tris[rng.integers(0, len(tris), m)]
            e = rng.integers(0, 3, m)
            a, b = t[np.arange(m), e], t[np.arange(m), (e + 1) % 3]
            # Edge midpoints are exact for the box's axis-aligned edges.
            p = a if kind == "vertex" else 0.5 * (a + b)
            # Come in along the outward radial line, so that for the closed convex
            # meshes the line enters the interior (a line that only touches a convex
            # corner may legitimately miss once its direction is rounded).
            o = p + (p - centre) * rng.uniform(0.5, 3.0, (m, 1))
            d = p - o
        else:
            o = surface_points(m)
            d = rng.normal(size=(m, 3))
        origins.append(o)
        dirs.append(d)
        slices[kind] = slice(start, start + m)
        start += m
    return np.concatenate(origins).astype(np.float32), np.concatenate(dirs).astype(np.float32), slices


@jax.jit
def pairwise_t(tris, origins, dirs) -> jax.Array:
    """(n,) t of ray i against triangle i alone (inf on a miss; `tris` (n, 3, 3)),
    by the traversal's watertight test, jitted like the traversal so that XLA's
    float contraction is the same as there: whether a tie is real (two triangles
    hit at exactly the same t)."""
    ray = shear_ray(origins, dirs)
    t3 = jnp.asarray(tris, jnp.float32).reshape(-1, 3, 3)
    tri = jnp.concatenate([permute_axes(t3[:, i], ray.kz) for i in range(3)], axis=-1)
    n = dirs.shape[0]
    hit, t, _, _ = intersect_triangles(tri, ray, jnp.zeros(n), jnp.full(n, jnp.inf))
    return jnp.where(hit, t, jnp.inf)
