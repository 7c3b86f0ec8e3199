"""Host-side 4x4 homogeneous transforms (numpy, float64).

Matrices act on column vectors: ``p_world = M @ [x, y, z, 1]``.  A list of
operations is composed so that each later one left-multiplies the result of the
earlier ones, i.e. ``compose([A, B, C]) == C @ B @ A``: the first listed operation is
applied to the points first.  Angles are in degrees; rotations are right-handed
(counter-clockwise when looking down the axis towards the origin).

These functions raise :class:`ValueError` for degenerate input (a zero rotation axis,
a look-at whose origin equals its target, ...); the scene loader turns that into a
:class:`~jaxrt.errors.SceneError` that names the key.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

__all__ = [
    "identity",
    "translate",
    "scale",
    "rotate",
    "look_at",
    "matrix",
    "compose",
    "transform_points",
    "transform_vectors",
    "transform_normals",
]


def _vec3(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return a


def identity() -> np.ndarray:
    """The (4, 4) identity."""
    return np.eye(4)


def translate(v) -> np.ndarray:
    """Translation by `v` (3,)."""
    m = np.eye(4)
    m[:3, 3] = _vec3(v, "translation")
    return m


def scale(s) -> np.ndarray:
    """Scale by a scalar `s` (uniform) or per axis by `s` (3,). Negative factors mirror."""
    a = np.asarray(s, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(3, float(a))
    a = _vec3(a, "scale")
    return np.diag([a[0], a[1], a[2], 1.0])


def rotate(axis, angle_deg: float) -> np.ndarray:
    """Right-handed rotation by `angle_deg` degrees about `axis` (3,, any length > 0),
    through the origin (Rodrigues' formula)."""
    k = _vec3(axis, "rotation axis")
    length = np.linalg.norm(k)
    if length == 0.0:
        raise ValueError("rotation axis must be non-zero")
    k = k / length
    theta = np.deg2rad(float(angle_deg))
    if not np.isfinite(theta):
        raise ValueError(f"rotation angle must be finite, got {angle_deg}")
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    r = np.eye(3) + np.sin(theta) * cross + (1.0 - np.cos(theta)) * (cross @ cross)
    m = np.eye(4)
    m[:3, :3] = r
    return m


def look_at(origin, target, up) -> np.ndarray:
    """World-from-camera frame at `origin` looking at `target` (Mitsuba's convention).

    The camera's +z points at the target, +y is as close to `up` as possible and
    +x = cross(up, dir), which is the image *left* for a viewer looking along +z.
    Columns of the result: ``[left, new_up, dir, origin]``. Rigid (no scale).
    """
    o = _vec3(origin, "look_at origin")
    t = _vec3(target, "look_at target")
    u = _vec3(up, "look_at up")
    d = t - o
    dist = np.linalg.norm(d)
    if dist == 0.0:
        raise ValueError("look_at origin and target coincide")
    d = d / dist
    left = np.cross(u, d)
    n = np.linalg.norm(left)
    if n < 1e-9 * max(np.linalg.norm(u), 1e-300):
        raise ValueError("look_at up is zero or parallel to the viewing direction")
    left = left / n
    new_up = np.cross(d, left)
    m = np.eye(4)
    m[:3, 0] = left
    m[:3, 1] = new_up
    m[:3, 2] = d
    m[:3, 3] = o
    return m


def matrix(m) -> np.ndarray:
    """A general matrix from 16 numbers in row-major order or a 4x4 nested list.

    The bottom row must be ``[0, 0, 0, 1]``: projective transforms are not meaningful
    for geometry here.
    """
    a = np.asarray(m, dtype=np.float64)
    if a.shape == (16,):
        a = a.reshape(4, 4)
    if a.shape != (4, 4):
        raise ValueError(f"matrix must be 16 numbers or 4x4, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("matrix entries must be finite")
    if not np.allclose(a[3], [0.0, 0.0, 0.0, 1.0], rtol=0.0, atol=1e-12):
        raise ValueError(f"matrix bottom row must be [0, 0, 0, 1], got {a[3].tolist()}")
    a = a.copy()
    a[3] = [0.0, 0.0, 0.0, 1.0]
    return a


def compose(ops: Iterable[np.ndarray]) -> np.ndarray:
    """Compose (4, 4) matrices so the first is applied first: ``ops[-1] @ ... @ ops[0]``."""
    out = np.eye(4)
    for op in ops:
        out = np.asarray(op, dtype=np.float64) @ out
    return out


def _check(m: np.ndarray) -> np.ndarray:
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"transform must be (4, 4), got {m.shape}")
    return m


def transform_points(m: np.ndarray, points: Sequence) -> np.ndarray:
    """Apply `m` (4, 4) to points (..., 3) (affine: translation included). Returns (..., 3)."""
    m = _check(m)
    p = np.asarray(points, dtype=np.float64)
    return p @ m[:3, :3].T + m[:3, 3]


def transform_vectors(m: np.ndarray, vectors: Sequence) -> np.ndarray:
    """Apply the linear part of `m` to direction vectors (..., 3). Not renormalised."""
    m = _check(m)
    return np.asarray(vectors, dtype=np.float64) @ m[:3, :3].T


def transform_normals(m: np.ndarray, normals: Sequence) -> np.ndarray:
    """Transform surface normals (..., 3) by the inverse transpose of `m`'s linear part,
    so they stay perpendicular to transformed tangents. Not renormalised."""
    m = _check(m)
    inv = np.linalg.inv(m[:3, :3])
    # n' = inv(M)^T n, written for row vectors.
    return np.asarray(normals, dtype=np.float64) @ inv
