"""Projective spotlight: a rectangular beam whose intensity per direction is read
from an image, as a slide projector (the lecture's "projector").

Light space: rows ``right``, ``up``, ``forward`` of ``frame`` (world coordinates),
``forward`` the direction the projector points.  A direction w (unit, world) with
local coordinates (x, y, z) = frame w, z > 0, lands on the slide at

    s = x / (z tan(fov_x / 2)),  t = y / (z tan(fov_y / 2))     (both in [-1, 1])
    u = (s + 1) / 2,  v = (1 - t) / 2                           (image column, row)

so the image's top row is projected upwards and its left column to the left, as
seen from behind the projector looking along ``forward``: a slide on a wall facing
the projector appears the right way up and not mirrored to a viewer standing
behind it.  The intensity is ``intensity`` (RGB, W/sr) times the pixel's linear
value (nearest pixel), and zero outside the frustum.  ``fov_y`` follows from
``fov_x`` and the image's aspect ratio unless given.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.color import luminance


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Projector:
    """Device arrays of one projector: ``position`` (3,), ``frame`` (3, 3) rows
    right, up, forward, ``tan_half`` (2,) tangents of the half fields of view (x, y),
    ``intensity`` (3,), ``image`` (H, W, 3) linear RGB."""

    position: jax.Array
    frame: jax.Array
    tan_half: jax.Array
    intensity: jax.Array
    image: jax.Array


def projector_frame(direction, up) -> np.ndarray:
    """Rows right, up, forward: forward = `direction`, up = `up` made perpendicular
    to it, and right = forward x up, which points to the viewer's right when
    looking along forward with up up (as OpenGL's camera: looking down -z with +y
    up, right is +x)."""
    f = np.asarray(direction, np.float64)
    f = f / np.linalg.norm(f)
    u = np.asarray(up, np.float64) - np.dot(up, f) * f
    n = np.linalg.norm(u)
    if not n > 1e-9:
        raise ValueError("up must not be parallel to direction")
    u = u / n
    r = np.cross(f, u)  # looking along f with u up, f x u points to the right
    return np.stack([r, u, f])


def projector(position, direction, up, intensity, image, fov_x_deg: float, fov_y_deg: float | None = None) -> Projector:
    """Build a :class:`Projector` (host side); `image` (H, W, 3) linear RGB."""
    image = np.asarray(image, np.float32)
    h, w = image.shape[:2]
    tx = math.tan(math.radians(fov_x_deg) / 2)
    ty = math.tan(math.radians(fov_y_deg) / 2) if fov_y_deg is not None else tx * h / w
    f32 = jnp.float32
    return Projector(
        position=jnp.asarray(position, f32),
        frame=jnp.asarray(projector_frame(direction, up), f32),
        tan_half=jnp.asarray([tx, ty], f32),
        intensity=jnp.broadcast_to(jnp.asarray(intensity, f32), (3,)),
        image=jnp.asarray(image, f32),
    )


def projector_intensity(proj: Projector, w: jax.Array) -> jax.Array:
    """Intensity (n, 3) in W/sr sent along unit world directions `w` (n, 3) (from the
    projector towards the lit point)."""
    local = w @ proj.frame.T
    z = local[:, 2]
    safe_z = jnp.where(z > 0, z, 1.0)
    s = local[:, 0] / (safe_z * proj.tan_half[0])
    t = local[:, 1] / (safe_z * proj.tan_half[1])
    inside = (z > 0) & (jnp.abs(s) <= 1.0) & (jnp.abs(t) <= 1.0)
    h, wid = proj.image.shape[:2]
    col = jnp.clip(((s + 1.0) * 0.5 * wid).astype(jnp.int32), 0, wid - 1)
    row = jnp.clip(((1.0 - t) * 0.5 * h).astype(jnp.int32), 0, h - 1)
    return jnp.where(inside[:, None], proj.image[row, col] * proj.intensity, 0.0)


def projector_power(proj: Projector) -> float:
    """Power estimate (luminance W) for light selection: the image's mean luminance
    times the intensity's over the frustum's solid angle (host)."""
    tx, ty = (float(x) for x in np.asarray(proj.tan_half))
    solid_angle = 4 * math.asin(tx * ty / math.sqrt((1 + tx * tx) * (1 + ty * ty)))

    mean = float(luminance(np.asarray(proj.image, np.float64)).mean() * luminance(np.asarray(proj.intensity, np.float64)))
    return mean * solid_angle
