"""Warps from the unit square to sampling domains, each with its pdf and its inverse.

Names follow Mitsuba's family convention: ``square_to_X`` maps a uniform sample
`u` in [0, 1)^2 to a point of X, ``square_to_X_pdf`` is the density of that point
with respect to the domain's own measure (area for discs and polygons, solid angle
for spheres and hemispheres), and ``X_to_square`` is the inverse.

Everything is plain ``jax.numpy``: batched over leading dimensions (the last axis is
the coordinate axis), jittable, float32-friendly.  Where a square root or a division
can see zero (the disc centre, the hemisphere rim) we use the double-``where``
pattern, so forward values are exact and gradients stay finite.

Every warp here is checked against its pdf by the chi-square harness in
:mod:`jaxrt.testing.chi2` (``tests/test_warp.py``).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from jaxrt.vecmath import atan2, dot, safe_sqrt, sincos

__all__ = [
    "square_to_uniform_disk_concentric",
    "square_to_uniform_disk_concentric_pdf",
    "uniform_disk_to_square_concentric",
    "square_to_uniform_ngon",
    "square_to_uniform_ngon_pdf",
    "uniform_ngon_to_square",
    "ngon_area",
    "square_to_cosine_hemisphere",
    "square_to_cosine_hemisphere_pdf",
    "cosine_hemisphere_to_square",
    "square_to_uniform_sphere",
    "square_to_uniform_sphere_pdf",
    "uniform_sphere_to_square",
    "square_to_uniform_hemisphere",
    "square_to_uniform_hemisphere_pdf",
    "uniform_hemisphere_to_square",
    "coordinate_system",
    "to_world",
    "to_local",
]

_INV_PI = 1.0 / math.pi
_INV_TWO_PI = 0.5 / math.pi
_INV_FOUR_PI = 0.25 / math.pi

# Points produced on a boundary (the unit circle, an n-gon edge) land a few float32
# ulps outside it; the pdfs accept them, so a sample never has pdf 0 and the
# chi-square harness's integration nodes on a boundary count as inside.
_EDGE_EPS = 1e-6


def _as_float(x: ArrayLike) -> Array:
    x = jnp.asarray(x)
    return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(jnp.float32)


# --------------------------------------------------------------------------- disc


def square_to_uniform_disk_concentric(u: Float[ArrayLike, "... 2"]) -> Float[Array, "... 2"]:
    """Shirley-Chiu concentric map from the square to the unit disc.

    Concentric squares go to concentric circles, so strata stay compact and
    low-distortion (unlike the polar map ``r = sqrt(u0)``).

    **Arguments:**

    - `u`: (..., 2) uniform samples in [0, 1)^2.

    **Returns:** (..., 2) points uniformly distributed on the unit disc.
    """
    u = _as_float(u)
    x = 2 * u[..., 0] - 1
    y = 2 * u[..., 1] - 1
    # Above/below the diagonals the radius is |y| and the angle is measured from +y.
    steep = jnp.abs(x) < jnp.abs(y)
    r = jnp.where(steep, y, x)
    rp = jnp.where(steep, x, y)
    # |r| >= |rp|, so r == 0 only at the centre; there the angle is irrelevant.
    centre = r == 0
    phi = (math.pi / 4) * rp / jnp.where(centre, 1, r)
    phi = jnp.where(steep, math.pi / 2 - phi, phi)
    sin, cos = sincos(phi)
    return jnp.stack([r * cos, r * sin], axis=-1)


def square_to_uniform_disk_concentric_pdf(p: Float[ArrayLike, "... 2"]) -> Float[Array, "..."]:
    """Density of :func:`square_to_uniform_disk_concentric`: 1/pi on the unit disc, 0 outside.

    **Arguments:**

    - `p`: (..., 2) points of the plane.

    **Returns:** (...) density per unit area.
    """
    p = _as_float(p)
    inside = p[..., 0] ** 2 + p[..., 1] ** 2 <= 1 + _EDGE_EPS
    return inside.astype(p.dtype) * _INV_PI


def uniform_disk_to_square_concentric(p: Float[ArrayLike, "... 2"]) -> Float[Array, "... 2"]:
    """Inverse of :func:`square_to_uniform_disk_concentric`.

    **Arguments:**

    - `p`: (..., 2) points on the unit disc.

    **Returns:** (..., 2) the samples in [0, 1]^2 that map to `p`.
    """
    p = _as_float(p)
    x, y = p[..., 0], p[..., 1]
    # Left/right of the diagonals the forward map used r = x (angle from the x axis).
    flat = jnp.abs(x) > jnp.abs(y)
    r_sign = jnp.where(flat, x, y)
    s = jnp.where(r_sign < 0, -1.0, 1.0).astype(p.dtype)
    r2 = x * x + y * y
    nonzero = r2 > 0
    r = s * jnp.where(nonzero, jnp.sqrt(jnp.where(nonzero, r2, 1)), 0)
    # Multiplying by the sign folds the point into the half-plane the map's angle lives in.
    phi = atan2(jnp.where(nonzero, y * s, 0), jnp.where(nonzero, x * s, 1))
    t = (4 / math.pi) * phi
    t = jnp.where(flat, t, 2 - t) * r
    a = jnp.where(flat, r, t)
    b = jnp.where(flat, t, r)
    return jnp.stack([(a + 1) * 0.5, (b + 1) * 0.5], axis=-1)


# -------------------------------------------------------------------------- n-gon


def _check_blades(blades: int) -> None:
    if isinstance(blades, bool) or not isinstance(blades, int) or blades < 3:
        raise ValueError(f"blades must be a Python int >= 3 (it is static), got {blades!r}")


def ngon_area(blades: int) -> float:
    """Area of the regular `blades`-gon inscribed in the unit circle: n/2 sin(2 pi / n)."""
    _check_blades(blades)
    return 0.5 * blades * math.sin(2 * math.pi / blades)


def square_to_uniform_ngon(
    u: Float[ArrayLike, "... 2"], blades: int, rotation: Float[ArrayLike, ""] = 0.0
) -> Float[Array, "... 2"]:
    """Uniform point on the regular n-gon inscribed in the unit circle.

    The n-gon is split into `blades` equal triangles (centre, vertex k, vertex k+1);
    `u[0]` picks the triangle and its fractional remainder is reused as the radial
    sample of the uniform triangle warp ``p = sqrt(a) ((1 - b) v_k + b v_{k+1})``.

    **Arguments:**

    - `u`: (..., 2) uniform samples in [0, 1)^2.
    - `blades`: number of vertices, a static Python int >= 3.
    - `rotation`: () angle of vertex 0 in radians (vertex k sits at
      ``rotation + 2 pi k / blades``).

    **Returns:** (..., 2) points uniformly distributed on the n-gon.
    """
    _check_blades(blades)
    u = _as_float(u)
    rotation = jnp.asarray(rotation, dtype=u.dtype)
    scaled = u[..., 0] * blades
    # u[0] == 1 (allowed by the inverse's closed range) stays in the last triangle.
    k = jnp.clip(jnp.floor(scaled), 0, blades - 1)
    a = scaled - k
    b = u[..., 1]
    theta0 = rotation + k * (2 * math.pi / blades)
    theta1 = theta0 + 2 * math.pi / blades
    s = safe_sqrt(a)
    s0, c0 = sincos(theta0)
    s1, c1 = sincos(theta1)
    x = s * ((1 - b) * c0 + b * c1)
    y = s * ((1 - b) * s0 + b * s1)
    return jnp.stack([x, y], axis=-1)


def _ngon_edge_normals(blades: int, rotation: Array) -> Array:
    """(blades, 2) outward unit normals of the n-gon's edges (edge k joins vertex k, k+1)."""
    angle = rotation + (2 * jnp.arange(blades, dtype=rotation.dtype) + 1) * (math.pi / blades)
    sin, cos = sincos(angle)
    return jnp.stack([cos, sin], axis=-1)


def square_to_uniform_ngon_pdf(
    p: Float[ArrayLike, "... 2"], blades: int, rotation: Float[ArrayLike, ""] = 0.0
) -> Float[Array, "..."]:
    """Density of :func:`square_to_uniform_ngon`: 1/area on the n-gon, 0 outside.

    **Arguments:**

    - `p`: (..., 2) points of the plane.
    - `blades`, `rotation`: as for :func:`square_to_uniform_ngon`.

    **Returns:** (...) density per unit area.
    """
    area = ngon_area(blades)
    p = _as_float(p)
    rotation = jnp.asarray(rotation, dtype=p.dtype)
    # Convex polygon: inside iff within the apothem along every edge normal.
    proj = jnp.einsum("...i,ki->...k", p, _ngon_edge_normals(blades, rotation))
    inside = jnp.max(proj, axis=-1) <= math.cos(math.pi / blades) + _EDGE_EPS
    return inside.astype(p.dtype) * (1.0 / area)


def uniform_ngon_to_square(
    p: Float[ArrayLike, "... 2"], blades: int, rotation: Float[ArrayLike, ""] = 0.0
) -> Float[Array, "... 2"]:
    """Inverse of :func:`square_to_uniform_ngon`.

    On the seams between triangles (a measure-zero set) float rounding may pick the
    neighbouring triangle; that is an equally valid preimage of the same point.

    **Arguments:**

    - `p`: (..., 2) points on the n-gon.
    - `blades`, `rotation`: as for :func:`square_to_uniform_ngon`.

    **Returns:** (..., 2) samples in [0, 1]^2 that map to `p`.
    """
    _check_blades(blades)
    p = _as_float(p)
    rotation = jnp.asarray(rotation, dtype=p.dtype)
    x, y = p[..., 0], p[..., 1]
    nonzero = x * x + y * y > 0
    angle = atan2(jnp.where(nonzero, y, 0), jnp.where(nonzero, x, 1))
    alpha = jnp.mod(angle - rotation, 2 * math.pi)
    k = jnp.clip(jnp.floor(alpha * (blades / (2 * math.pi))), 0, blades - 1)
    theta0 = rotation + k * (2 * math.pi / blades)
    theta1 = theta0 + 2 * math.pi / blades
    (s0, c0), (s1, c1) = sincos(theta0), sincos(theta1)
    # p = wa v_k + wb v_{k+1}; the 2x2 determinant is sin(2 pi / blades) > 0.
    inv_det = 1.0 / math.sin(2 * math.pi / blades)
    wa = (x * s1 - y * c1) * inv_det
    wb = (y * c0 - x * s0) * inv_det
    s = wa + wb
    b = jnp.where(s > 0, wb / jnp.where(s > 0, s, 1), 0)
    return jnp.stack([(k + s * s) / blades, b], axis=-1)


# ------------------------------------------------------------- spheres and hemispheres


def square_to_cosine_hemisphere(u: Float[ArrayLike, "... 2"]) -> Float[Array, "... 3"]:
    """Cosine-weighted direction on the +z hemisphere (Malley: lift the concentric disc).

    **Arguments:**

    - `u`: (..., 2) uniform samples in [0, 1)^2.

    **Returns:** (..., 3) unit vectors with z >= 0, density cos(theta)/pi per steradian.
    """
    p = square_to_uniform_disk_concentric(u)
    z = safe_sqrt(1 - p[..., 0] ** 2 - p[..., 1] ** 2)
    return jnp.concatenate([p, z[..., None]], axis=-1)


def square_to_cosine_hemisphere_pdf(v: Float[ArrayLike, "... 3"]) -> Float[Array, "..."]:
    """Density of :func:`square_to_cosine_hemisphere`: max(z, 0)/pi per steradian.

    **Arguments:**

    - `v`: (..., 3) unit vectors.

    **Returns:** (...) density per unit solid angle.
    """
    v = _as_float(v)
    return jnp.maximum(v[..., 2], 0) * _INV_PI


def cosine_hemisphere_to_square(v: Float[ArrayLike, "... 3"]) -> Float[Array, "... 2"]:
    """Inverse of :func:`square_to_cosine_hemisphere`: project to the disc, then invert it.

    **Arguments:**

    - `v`: (..., 3) unit vectors with z >= 0.

    **Returns:** (..., 2) samples in [0, 1]^2.
    """
    v = _as_float(v)
    return uniform_disk_to_square_concentric(v[..., :2])


def square_to_uniform_sphere(u: Float[ArrayLike, "... 2"]) -> Float[Array, "... 3"]:
    """Uniform direction on the unit sphere (Archimedes: z uniform in [-1, 1]).

    **Arguments:**

    - `u`: (..., 2) uniform samples in [0, 1)^2; `u[0]` drives the azimuth, `u[1]` z.

    **Returns:** (..., 3) unit vectors, density 1/(4 pi) per steradian.
    """
    u = _as_float(u)
    z = 1 - 2 * u[..., 1]
    r = safe_sqrt(1 - z * z)
    sin, cos = sincos((2 * math.pi) * u[..., 0])
    return jnp.stack([r * cos, r * sin, z], axis=-1)


def square_to_uniform_sphere_pdf(v: Float[ArrayLike, "... 3"]) -> Float[Array, "..."]:
    """Density of :func:`square_to_uniform_sphere`: 1/(4 pi) per steradian.

    **Arguments:**

    - `v`: (..., 3) unit vectors.

    **Returns:** (...) density per unit solid angle.
    """
    v = _as_float(v)
    return jnp.full(v.shape[:-1], _INV_FOUR_PI, dtype=v.dtype)


def uniform_sphere_to_square(v: Float[ArrayLike, "... 3"]) -> Float[Array, "... 2"]:
    """Inverse of :func:`square_to_uniform_sphere`.

    **Arguments:**

    - `v`: (..., 3) unit vectors.

    **Returns:** (..., 2) samples in [0, 1]^2.
    """
    v = _as_float(v)
    x, y = v[..., 0], v[..., 1]
    nonzero = x * x + y * y > 0
    phi = atan2(jnp.where(nonzero, y, 0), jnp.where(nonzero, x, 1))
    u0 = jnp.mod(phi * _INV_TWO_PI, 1.0)
    return jnp.stack([u0, (1 - v[..., 2]) * 0.5], axis=-1)


def square_to_uniform_hemisphere(u: Float[ArrayLike, "... 2"]) -> Float[Array, "... 3"]:
    """Uniform direction on the +z hemisphere.

    Lifts the concentric disc with z = 1 - r^2 (area-preserving up to the constant
    factor 2), so it keeps the concentric map's stratification.

    **Arguments:**

    - `u`: (..., 2) uniform samples in [0, 1)^2.

    **Returns:** (..., 3) unit vectors with z >= 0, density 1/(2 pi) per steradian.
    """
    p = square_to_uniform_disk_concentric(u)
    r2 = p[..., 0] ** 2 + p[..., 1] ** 2
    # Rim samples may have r2 a few ulps above 1; clamping keeps them on the hemisphere.
    z = jnp.maximum(1 - r2, 0)
    scale = safe_sqrt(1 + z)
    return jnp.concatenate([p * scale[..., None], z[..., None]], axis=-1)


def square_to_uniform_hemisphere_pdf(v: Float[ArrayLike, "... 3"]) -> Float[Array, "..."]:
    """Density of :func:`square_to_uniform_hemisphere`: 1/(2 pi) for z >= 0, else 0.

    **Arguments:**

    - `v`: (..., 3) unit vectors.

    **Returns:** (...) density per unit solid angle.
    """
    v = _as_float(v)
    return (v[..., 2] >= 0).astype(v.dtype) * _INV_TWO_PI


def uniform_hemisphere_to_square(v: Float[ArrayLike, "... 3"]) -> Float[Array, "... 2"]:
    """Inverse of :func:`square_to_uniform_hemisphere`.

    **Arguments:**

    - `v`: (..., 3) unit vectors with z >= 0.

    **Returns:** (..., 2) samples in [0, 1]^2.
    """
    v = _as_float(v)
    # 1 + z >= 1 on the hemisphere, so the division is safe.
    scale = 1 / jnp.sqrt(1 + jnp.maximum(v[..., 2], 0))
    return uniform_disk_to_square_concentric(v[..., :2] * scale[..., None])


# ------------------------------------------------------------------------- frames


def coordinate_system(n: Float[ArrayLike, "... 3"]) -> tuple[Float[Array, "... 3"], Float[Array, "... 3"]]:
    """Orthonormal tangents of a unit normal (Duff et al. 2017, branchless).

    `(s, t, n)` is a right-handed orthonormal frame (``cross(s, t) == n``), continuous
    everywhere except across the z = 0 plane.

    **Arguments:**

    - `n`: (..., 3) unit vectors.

    **Returns:** ``(s, t)``, each (..., 3).
    """
    n = _as_float(n)
    nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    sign = jnp.copysign(jnp.ones_like(nz), nz)
    # |sign + nz| >= 1, so this never divides by zero.
    a = -1 / (sign + nz)
    b = nx * ny * a
    s = jnp.stack([1 + sign * nx * nx * a, sign * b, -sign * nx], axis=-1)
    t = jnp.stack([b, sign + ny * ny * a, -ny], axis=-1)
    return s, t


def to_world(v: Float[ArrayLike, "... 3"], n: Float[ArrayLike, "... 3"]) -> Float[Array, "... 3"]:
    """Express local vectors `v` (z along `n`) in world space.

    **Arguments:**

    - `v`: (..., 3) vectors in the frame of :func:`coordinate_system` ``(s, t, n)``.
    - `n`: (..., 3) unit normals (same leading shape as `v`).

    **Returns:** (..., 3) world-space vectors.
    """
    v = _as_float(v)
    n = _as_float(n)
    s, t = coordinate_system(n)
    return v[..., 0:1] * s + v[..., 1:2] * t + v[..., 2:3] * n


def to_local(v: Float[ArrayLike, "... 3"], n: Float[ArrayLike, "... 3"]) -> Float[Array, "... 3"]:
    """Express world vectors `v` in the local frame ``(s, t, n)`` of `n` (inverse of :func:`to_world`).

    **Arguments:**

    - `v`: (..., 3) world-space vectors.
    - `n`: (..., 3) unit normals (same leading shape as `v`).

    **Returns:** (..., 3) local vectors (z = component along `n`).
    """
    v = _as_float(v)
    n = _as_float(n)
    s, t = coordinate_system(n)
    return jnp.stack([dot(v, s), dot(v, t), dot(v, n)], axis=-1)
