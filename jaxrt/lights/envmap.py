"""Equirectangular (latitude-longitude) environment light with importance sampling.

Radiance arriving from direction ``d`` (W / (sr m^2), linear RGB) is read from a
2:1 image at the direction's ``(u, v)``; ``u`` runs along the image width, ``v``
down the image height, both in [0, 1).  Two conventions map directions to (u, v):

``"mitsuba"`` (Mitsuba 3's ``envmap``), +Y up::

    u = atan2(d.x, -d.z) / (2 pi)   wrapped to [0, 1)
    v = acos(d.y) / pi
    d = (sin(pi v) sin(2 pi u), cos(pi v), -sin(pi v) cos(2 pi u))

``"lecture"`` (the course's azimuth -> u, elevation -> v mapping), with
``u' = 2 u`` in [0, 2)::

    theta = pi (u' - 1),  phi = pi v
    D = (sin(phi) sin(theta), cos(phi), -sin(phi) cos(theta))
    u' = 1 + atan2(D.x, -D.z) / pi,  v = acos(D.y) / pi

  so ``u_lecture = u_mitsuba + 1/2 (mod 1)``: the same v, and u turned by half a
  turn (the image's centre column looks along +Z in "lecture", along -Z in
  "mitsuba").

The polar angle is computed as ``atan2(sqrt(x^2 + z^2), y)`` rather than
``acos(y)``: equal for unit vectors, accurate near the poles, and independent of
the length of `d`.

A map has its own frame: ``to_world`` (3x3 rotation, world <- map) places it in the
scene, so a world direction is rotated by ``to_world^T`` before the lookup.

Importance sampling (next event estimation) draws (u, v) from a density
proportional to the bilinear interpolation of ``luminance * sin(theta)`` at the
texels (:mod:`jaxrt.sampling.bilinear2d`), the knots sitting exactly where the
radiance lookup puts the texels: the sine is the solid angle per unit (u, v) area,
so the density follows the power the lookup blends between texels.  This is how
Mitsuba 3's ``envmap`` samples (its ``Hierarchical2D`` warp over the same knots); a
piecewise-constant density over the pixels spreads a small sun's samples evenly over
a cell where the looked-up radiance is a tent, and was measured 1.22x Mitsuba's
relMSE on ``scenes/mitsuba/envmap-sun.xml``.
"""

from __future__ import annotations

import dataclasses
import math
import os

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from jaxrt.color import REC709_LUMINANCE, luminance
from jaxrt.image_io import read_image
from jaxrt.sampling.bilinear2d import Bilinear2D, build_bilinear_2d, pdf_bilinear_2d, sample_bilinear_2d
from jaxrt.vecmath import atan2, dot, mat_vec, safe_sqrt, sincos
from jaxrt.xla.fusion import materialize
from jaxrt.xla.upload import to_device

__all__ = [
    "CONVENTIONS",
    "direction_to_uv",
    "uv_to_direction",
    "EnvironmentMap",
    "environment_map",
    "load_environment_map",
    "env_radiance",
    "sample_env",
    "env_pdf",
    "PDF_FLOOR",
    "sampling_knots",
    "envmap_mean_luminance",
]

CONVENTIONS = ("mitsuba", "lecture")

# Relative floor on the sampling value of every knot whose texel has some radiance
# (any channel > 0): at least PDF_FLOOR times the mean knot value times sin(theta).  Without it a
# texel whose luminance is 0 or negative (colour channels of mixed sign) but which
# still has radiance, or one on a pole row (sin(theta) = 0 there), could leave a patch
# with radiance but density 0, and NEE alone would miss it (biased).  The looked-up
# radiance in a patch blends only its four corner texels, so a positive corner is
# enough.  1e-4 costs at most 0.01 % of the samples.
PDF_FLOOR = 1e-4

_ONE_MINUS_EPS = float(np.nextafter(np.float32(1), np.float32(0)))
# u offset of each convention from Mitsuba's.
_U_OFFSET = {"mitsuba": 0.0, "lecture": 0.5}


def _check_convention(convention: str) -> None:
    if convention not in CONVENTIONS:
        raise ValueError(f"unknown convention {convention!r}; expected one of {CONVENTIONS}")


def direction_to_uv(d: Float[ArrayLike, "... 3"], convention: str = "mitsuba") -> Float[Array, "... 2"]:
    """Map-frame directions (any positive length) -> (..., 2) ``(u, v)`` in [0, 1)."""
    _check_convention(convention)
    d = jnp.asarray(d, jnp.float32)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    u = jnp.mod(atan2(x, -z) * (0.5 / math.pi) + _U_OFFSET[convention], 1.0)
    # safe_sqrt: a pole or a masked lane's zero direction would give reverse mode 0 * inf.
    v = atan2(safe_sqrt(x * x + z * z), y) * (1.0 / math.pi)
    # mod can return exactly 1.0 for tiny negative inputs in float32.
    return jnp.stack([jnp.minimum(u, _ONE_MINUS_EPS), jnp.minimum(v, _ONE_MINUS_EPS)], axis=-1)


def uv_to_direction(uv: Float[ArrayLike, "... 2"], convention: str = "mitsuba") -> Float[Array, "... 3"]:
    """(..., 2) ``(u, v)`` -> (..., 3) unit map-frame directions (inverse of
    :func:`direction_to_uv`)."""
    _check_convention(convention)
    uv = jnp.asarray(uv, jnp.float32)
    azimuth = (2 * math.pi) * (uv[..., 0] - _U_OFFSET[convention])
    polar = math.pi * uv[..., 1]
    s, c = sincos(polar)
    sin_a, cos_a = sincos(azimuth)
    return jnp.stack([s * sin_a, c, -s * cos_a], axis=-1)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class EnvironmentMap:
    """An equirectangular environment light.

    **Fields:**

    - `image`: (H, W, 3) float32 linear RGB radiance, W / (sr m^2) before `scale`.
    - `to_world`: (3, 3) float32 rotation, world <- map frame.
    - `scale`: (3,) float32 factor on the radiance (a scalar is broadcast).
    - `dist`: the :class:`Bilinear2D` over ``(u - 1/(2W), v)`` used by NEE (see
      :func:`sampling_knots`).
    - `convention`: static, ``"mitsuba"`` or ``"lecture"``.
    """

    image: Float[Array, "H W 3"]
    to_world: Float[Array, "3 3"]
    scale: Float[Array, " 3"]
    dist: Bilinear2D
    convention: str = dataclasses.field(default="mitsuba", metadata=dict(static=True))


def sampling_knots(
    image: ArrayLike, scale: ArrayLike = 1.0, convention: str = "mitsuba", compensation: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Host-side knots of the NEE density: ``(values, row_y)``, an (R, W + 1) array of
    ``luminance * sin(theta)`` (floored, see :data:`PDF_FLOOR`) and its (R,) knot
    heights in v.

    With `compensation` c > 0 the knots are MIS-compensated (Karlík et al. 2019,
    "MIS compensation: optimizing sampling techniques in multiple importance
    sampling"): ``max(luminance - c * mean, 0) * sin(theta)``, where `mean` is the
    knots' luminance averaged over the sphere (weighted by sin(theta)).  BSDF
    sampling, which MIS combines with this density, already covers the map's
    low-frequency part; giving NEE only what rises above the mean spends its samples
    on the bright regions.  No floor is applied: where the density is 0 an
    escaping BSDF sample's MIS weight is 1 (the other technique cannot produce it),
    so the estimator stays unbiased wherever BSDF sampling reaches, which is every
    direction a non-delta BSDF scatters into.  c = 1 is the paper's choice.
    Raises ``ValueError`` when nothing is left (a map no brighter than c times its
    mean anywhere: a constant map, for one).

    The knots are the texels where :func:`_bilinear` places them.  Columns: texel i
    sits at ``u = (i + 1/2) / W``, so knot column c is texel ``c mod W`` at
    ``u' = u - 1/(2W) = c / W`` (the last column repeats the first: the map wraps).
    Rows: with Mitsuba's layout texel row j sits at ``v = j / (H - 1)`` (the first and
    last rows are the poles); with the centred layout at ``v = (j + 1/2) / H``, and
    the lookup clamps beyond the first and last centres, so the pole knots at v = 0
    and v = 1 repeat the first and last rows.
    """
    img = np.asarray(image, np.float64) * np.broadcast_to(np.asarray(scale, np.float64), (3,))
    h, w = img.shape[:2]
    if convention == "mitsuba":
        rows = np.arange(h) if h > 1 else np.zeros(2, int)
        row_y = np.linspace(0.0, 1.0, rows.size)
    else:
        rows = np.concatenate([[0], np.arange(h), [h - 1]])
        row_y = np.concatenate([[0.0], (np.arange(h) + 0.5) / h, [1.0]])
    texels = img[rows][:, np.arange(w + 1) % w]  # (R, W + 1, 3)
    lum = np.maximum(texels @ np.asarray(REC709_LUMINANCE, np.float64), 0.0)
    sin_theta = np.sin(math.pi * row_y)
    if compensation > 0:
        # The last knot column repeats the first (the wrap): leave it out of the mean.
        weights = np.broadcast_to(sin_theta[:, None], lum[:, :-1].shape)
        delta = compensation * float(np.average(lum[:, :-1], weights=weights)) if weights.sum() > 0 else 0.0
        excess = lum - delta
        # A float32 map's texels carry ~1e-7 relative rounding: within that of the
        # constant is at it (else a constant map would keep a rounding-noise table).
        excess = np.where(excess > 1e-6 * delta, excess, 0.0)
        values = excess * sin_theta[:, None]
        if not np.any(values > 0):
            raise ValueError(
                f"MIS compensation by {compensation:g} x the mean luminance leaves nothing to sample: the map is "
                "nowhere brighter than that"
            )
        return values, row_y
    values = lum * sin_theta[:, None]
    mean = values.mean()
    if mean > 0:
        # The floor goes as the solid angle too (sin(theta)), except on the pole rows,
        # where it takes the next row's sine rather than 0.
        floor = PDF_FLOOR * mean * np.maximum(sin_theta, sin_theta[1])[:, None]
        has_radiance = np.any(texels > 0, axis=-1)
        values = np.where(has_radiance, np.maximum(values, floor), values)
    return values, row_y


def environment_map(
    image: ArrayLike,
    convention: str = "mitsuba",
    to_world: ArrayLike | None = None,
    scale: ArrayLike = 1.0,
    compensation: float = 0.0,
) -> EnvironmentMap:
    """Build an :class:`EnvironmentMap` from a linear RGB (H, W, 3) image (host side).

    **Arguments:**

    - `image`: (H, W, 3) linear radiance, row 0 = top (v = 0, +Y in the map frame).
    - `convention`: ``"mitsuba"`` or ``"lecture"`` (see the module docstring).
    - `to_world`: (3, 3) rotation, world <- map frame; identity by default.
    - `scale`: scalar or RGB factor on the radiance.
    - `compensation`: MIS compensation of the NEE density, as a multiple of the
      map's mean luminance (0: none; see :func:`sampling_knots`).  Only the sampling
      table changes, not its shape, so a compensated map runs the same program.
    """
    _check_convention(convention)
    img = np.asarray(image, np.float32)
    if img.ndim != 3 or img.shape[-1] != 3 or img.shape[0] < 1 or img.shape[1] < 1:
        raise ValueError(f"image must be (H, W, 3), got {img.shape}")
    if not np.all(np.isfinite(img)):
        raise ValueError("image must be finite")
    rot = np.eye(3) if to_world is None else np.asarray(to_world, np.float64)
    if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-5):
        raise ValueError("to_world must be a 3x3 rotation matrix")
    scale3 = np.broadcast_to(np.asarray(scale, np.float32), (3,))
    return EnvironmentMap(
        image=to_device(img),
        to_world=to_device(rot, jnp.float32),
        scale=to_device(scale3),
        dist=build_bilinear_2d(*sampling_knots(img, scale3, convention, compensation)),
        convention=convention,
    )


def load_environment_map(path: str | os.PathLike, **kwargs) -> EnvironmentMap:
    """Read an equirectangular .hdr or .exr and build it with :func:`environment_map`
    (keyword arguments are passed on)."""

    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in (".hdr", ".exr"):
        raise ValueError(f"unsupported environment map extension {ext!r}; expected .hdr or .exr")
    return environment_map(read_image(path), **kwargs)


def _to_map(env: EnvironmentMap, d: Array) -> Array:
    # d_map = to_world^T d_world, written out (a (n, 3) x (3, 3) product is a library
    # call on XLA:CPU, see jaxrt.vecmath.mat_vec).
    return mat_vec(env.to_world.T, jnp.asarray(d, jnp.float32))


def _half_texel(env: EnvironmentMap) -> float:
    return 0.5 / env.image.shape[1]


def _to_knot_frame(env: EnvironmentMap, uv: Array) -> Array:
    """Map (u, v) -> the NEE density's (u - 1/(2W) mod 1, v)."""
    return jnp.stack([jnp.mod(uv[..., 0] - _half_texel(env), 1.0), uv[..., 1]], axis=-1)


def _bilinear(image: Array, uv: Array, rows_span_poles: bool = False) -> Array:
    """Bilinear interpolation wrapping in u, clamping in v.

    Columns sit at pixel centres (u = (i + 1/2) / W).  Rows sit at pixel centres too,
    except with `rows_span_poles`, Mitsuba 3's layout, where row j sits at
    v = j / (H - 1): the first and last rows are the poles (Mitsuba's ``envmap``
    scales v by H - 1, so its lookup differs from the centred one by up to half a row
    near the poles and not at all at the horizon).
    """
    h, w = image.shape[:2]
    x = uv[..., 0] * w - 0.5
    y = uv[..., 1] * (h - 1) if rows_span_poles else uv[..., 1] * h - 0.5
    x0 = jnp.floor(x)
    y0 = jnp.floor(y)
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    x0 = x0.astype(jnp.int32)
    y0 = y0.astype(jnp.int32)
    xa, xb = jnp.mod(x0, w), jnp.mod(x0 + 1, w)
    ya, yb = jnp.clip(y0, 0, h - 1), jnp.clip(y0 + 1, 0, h - 1)
    top = image[ya, xa] * (1 - fx) + image[ya, xb] * fx
    bottom = image[yb, xa] * (1 - fx) + image[yb, xb] * fx
    return top * (1 - fy) + bottom * fy


def _map_uv(env: EnvironmentMap, d: Array) -> tuple[Array, Array]:
    """Map-frame directions and their (u, v), as buffers: XLA would copy the whole
    chain that makes `d` (for NEE: the map's sampling, sin, cos, atan2) into each of
    the texel gathers of the lookup and of the density."""
    dm = _to_map(env, d)
    return materialize((dm, direction_to_uv(dm, env.convention)))


def _radiance_at(env: EnvironmentMap, uv: Array) -> Array:
    return _bilinear(env.image, uv, rows_span_poles=env.convention == "mitsuba") * env.scale


def _pdf_at(env: EnvironmentMap, dm: Array, uv: Array) -> Array:
    norm = jnp.sqrt(dot(dm, dm))
    # sin(theta) from the direction itself: exact near the poles, unlike sin(pi v).
    sin_theta = jnp.sqrt(dm[..., 0] ** 2 + dm[..., 2] ** 2) / norm
    ok = sin_theta > 0
    pdf_uv = pdf_bilinear_2d(env.dist, _to_knot_frame(env, uv))
    return jnp.where(ok, pdf_uv / ((2 * math.pi**2) * jnp.where(ok, sin_theta, 1.0)), 0.0)


def env_radiance(env: EnvironmentMap, d: Float[ArrayLike, "n 3"]) -> Float[Array, "n 3"]:
    """Radiance (n, 3), W / (sr m^2), arriving along world directions `d` (from the
    environment towards the scene, looked up at the direction `d` points to)."""
    return _radiance_at(env, _map_uv(env, d)[1])


def env_pdf(env: EnvironmentMap, d: Float[ArrayLike, "n 3"]) -> Float[Array, " n"]:
    """Density per steradian (n,) with which :func:`sample_env` picks world
    directions `d` (for MIS of BSDF-sampled rays that escape).

    Jacobian of (u, v) -> direction: the azimuth is 2 pi u and the polar angle
    theta = pi v, so the solid angle element is
    ``d omega = sin(theta) d theta d azimuth = sin(theta) (pi dv) (2 pi du)
    = 2 pi^2 sin(theta) du dv``, hence ``pdf_omega = pdf_uv / (2 pi^2 sin(theta))``.
    At the poles (sin(theta) = 0, a set of measure zero) the density is 0.
    """
    return _pdf_at(env, *_map_uv(env, d))


def sample_env(
    env: EnvironmentMap, u: Float[ArrayLike, "n 2"]
) -> tuple[Float[Array, "n 3"], Float[Array, "n 3"], Float[Array, " n"]]:
    """Importance-sample directions towards the environment.

    **Arguments:**

    - `env`: the map.
    - `u`: (n, 2) uniforms in [0, 1).

    **Returns:** ``(direction, radiance, pdf)``: (n, 3) unit world directions, (n, 3)
    radiance arriving along them (W / (sr m^2)), and (n,) density per steradian,
    equal to :func:`env_pdf` of the returned directions (it is computed the same
    way from them, so the two agree bit for bit even on pixel boundaries).
    """
    knot_uv, _ = sample_bilinear_2d(env.dist, u)
    u_map = jnp.mod(knot_uv[:, 0] + _half_texel(env), 1.0)
    # v = 0 exactly would be the pole itself (density 0); keep it a hair inside.
    uv = jnp.stack([jnp.minimum(u_map, _ONE_MINUS_EPS), jnp.maximum(knot_uv[:, 1], 1e-7)], axis=-1)
    d = mat_vec(env.to_world, uv_to_direction(uv, env.convention))
    # The lookup's (u, v) once for the radiance and the density (as env_pdf computes it).
    dm, uv_d = _map_uv(env, d)
    return d, _radiance_at(env, uv_d), _pdf_at(env, dm, uv_d)


def envmap_mean_luminance(env: EnvironmentMap) -> float:
    """Mean luminance of the map's radiance over the sphere (host; rows weighted by
    the solid angle of their latitude band)."""
    image = np.asarray(env.image, np.float64) * np.asarray(env.scale, np.float64)
    h = image.shape[0]
    sin_theta = np.sin((np.arange(h) + 0.5) / h * math.pi)
    return float(np.average(luminance(image).mean(axis=1), weights=sin_theta))
