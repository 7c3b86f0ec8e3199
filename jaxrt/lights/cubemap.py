"""Cube-map skybox: radiance at infinity read from six square face images.

A skybox is a function of direction alone (it is infinitely far away, so where the
camera stands does not matter): :func:`cube_radiance` takes directions only, and
any positive multiple of a direction reads the same texel.

Face selection and face coordinates follow the OpenGL cube map convention (OpenGL
4.6 specification, table 8.19): the component of largest magnitude, the major axis
``ma``, selects the face, and two other components give the face coordinates::

    face  index  major axis  sc    tc    ma
    +X    0      +x          -z    -y    x
    -X    1      -x          +z    -y    x
    +Y    2      +y          +x    +z    y
    -Y    3      -y          +x    -z    y
    +Z    4      +z          +x    -y    z
    -Z    5      -z          -x    -y    z

    s = (sc / |ma| + 1) / 2,   t = (tc / |ma| + 1) / 2

``s`` runs along a face image's columns (left to right) and ``t`` along its rows
from the first stored row (top row with the usual top-left origin).  So for the
four side faces the top row looks up (+Y), and the +Y face's top row looks towards
-Z.

Lookup is **bilinear** between texel centres within one face, clamped at the face's
edge (no filtering across faces: the seam error is at most half a texel).  Ties
between axes (|x| == |y|, cube edges) go to x over y over z.
"""

from __future__ import annotations

import dataclasses
import os

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from jaxrt.color import luminance
from jaxrt.image_io.ldr import read_ldr
from jaxrt.xla.upload import to_device

__all__ = ["FACE_NAMES", "CubeMap", "cube_map", "cube_mean_luminance", "load_cube_map", "direction_to_face_uv", "cube_radiance"]

FACE_NAMES = ("posx", "negx", "posy", "negy", "posz", "negz")
# The four faces around the horizon (Y up), which the Humus files store upside down.
SIDE_FACES = (0, 1, 4, 5)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CubeMap:
    """Six faces of linear RGB radiance, W / (sr m^2).

    **Fields:**

    - `faces`: (6, S, S, 3) float32, in the order of :data:`FACE_NAMES`, each with
      row 0 = t = 0 (see the module docstring).
    - `scale`: (3,) float32 factor on the radiance.
    """

    faces: Float[Array, "6 S S 3"]
    scale: Float[Array, " 3"]


def cube_map(faces: ArrayLike, scale: ArrayLike = 1.0) -> CubeMap:
    """A :class:`CubeMap` from (6, S, S, 3) linear faces in :data:`FACE_NAMES` order."""
    f = np.asarray(faces, np.float32)
    if f.ndim != 4 or f.shape[0] != 6 or f.shape[1] != f.shape[2] or f.shape[3] != 3:
        raise ValueError(f"faces must be (6, S, S, 3), got {f.shape}")
    return CubeMap(faces=to_device(f), scale=to_device(np.broadcast_to(np.asarray(scale, np.float32), (3,))))


def load_cube_map(folder: str | os.PathLike, flip_sides: bool = False, scale: ArrayLike = 1.0) -> CubeMap:
    """Read ``posx.jpg`` .. ``negz.jpg`` from `folder`, decoded from sRGB to linear
    (:func:`jaxrt.image_io.ldr.read_ldr`).

    **Arguments:**

    - `folder`: directory with the six face images (all S x S).
    - `flip_sides`: flip the four side faces (+-X, +-Z) vertically.  The Humus
      faces shipped with magnum (``scenes/lights/cubemap``) store
      them upside down (sky in the bottom rows); pass ``True`` for those, so that
      their top row looks up as the OpenGL convention wants.  The +-Y faces are
      stored in the OpenGL orientation already and are never flipped.
    - `scale`: scalar or RGB factor on the radiance.
    """

    faces = []
    for k, name in enumerate(FACE_NAMES):
        rgb = read_ldr(os.path.join(os.fspath(folder), name + ".jpg"), transfer="srgb")
        faces.append(rgb[::-1] if flip_sides and k in SIDE_FACES else rgb)
    return cube_map(np.stack(faces), scale)


def direction_to_face_uv(d: Float[ArrayLike, "n 3"]) -> tuple[Int[Array, " n"], Float[Array, "n 2"]]:
    """Face index (n,) and face coordinates ``(s, t)`` (n, 2) in [0, 1] of directions
    (any positive length), by the table in the module docstring."""
    d = jnp.asarray(d, jnp.float32)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax, ay, az = jnp.abs(x), jnp.abs(y), jnp.abs(z)
    use_x = (ax >= ay) & (ax >= az)
    use_y = ~use_x & (ay >= az)
    face = jnp.where(use_x, jnp.where(x > 0, 0, 1), jnp.where(use_y, jnp.where(y > 0, 2, 3), jnp.where(z > 0, 4, 5)))
    sc = jnp.select(
        [face == 0, face == 1, face == 2, face == 3, face == 4], [-z, z, x, x, x], -x
    )
    tc = jnp.select([face == 2, face == 3], [z, -z], -y)
    ma = jnp.where(use_x, ax, jnp.where(use_y, ay, az))
    ma = jnp.where(ma > 0, ma, 1.0)  # d = 0: any face, no NaN
    st = jnp.stack([(sc / ma + 1) * 0.5, (tc / ma + 1) * 0.5], axis=-1)
    return face.astype(jnp.int32), st


def cube_radiance(cube: CubeMap, d: Float[ArrayLike, "n 3"]) -> Float[Array, "n 3"]:
    """Radiance (n, 3), W / (sr m^2), of the skybox along directions `d` (n, 3)."""
    face, st = direction_to_face_uv(d)
    size = cube.faces.shape[1]
    # Bilinear between texel centres, clamped to the face.
    x = st[:, 0] * size - 0.5
    y = st[:, 1] * size - 0.5
    x0 = jnp.floor(x)
    y0 = jnp.floor(y)
    fx = (x - x0)[:, None]
    fy = (y - y0)[:, None]
    xa = jnp.clip(x0.astype(jnp.int32), 0, size - 1)
    xb = jnp.clip(x0.astype(jnp.int32) + 1, 0, size - 1)
    ya = jnp.clip(y0.astype(jnp.int32), 0, size - 1)
    yb = jnp.clip(y0.astype(jnp.int32) + 1, 0, size - 1)
    f = cube.faces
    top = f[face, ya, xa] * (1 - fx) + f[face, ya, xb] * fx
    bottom = f[face, yb, xa] * (1 - fx) + f[face, yb, xb] * fx
    return (top * (1 - fy) + bottom * fy) * cube.scale


def cube_mean_luminance(cube: CubeMap) -> float:
    """Mean luminance of the cube map's texels (host)."""
    return float(luminance(np.asarray(cube.faces, np.float64) * np.asarray(cube.scale, np.float64)).mean())
