"""Primary-ray generation: pinhole and thin-lens cameras.

Camera space (Mitsuba's convention): +z looks forward, +y is up and +x is image
*left*, so that the frame is right-handed.  Film coordinates are continuous pixels:
(0, 0) is the top-left corner of the top-left pixel, x grows to the right and y
downwards, so a box pixel filter samples ``pixel_index + u``; a Gaussian filter
samples ``pixel_index + 0.5 + offset`` with the offset drawn from the filter
(:mod:`jaxrt.film.filters`), so a sample may land in a neighbouring pixel's area but
still counts in its own pixel.  With ``film.filter_method: splat`` the Gaussian is
applied as Mitsuba does instead: positions are uniform in the pixel (as for the box)
and the film splats each sample over its neighbours (:mod:`jaxrt.film.splat`).

Primary rays cover camera depths (camera-space z) from ``near_clip`` to
``far_clip`` (Mitsuba's clip planes): ``t_min = near_clip / d_z`` and
``t_max = far_clip / d_z`` along the unit direction (:func:`primary_t_max`).
Secondary rays are not clipped.

The thin lens follows the lecture's construction (Advanced Graphics, "Depth of
Field"): the virtual screen is placed at the focus distance F, scaled so the field of
view is unchanged, a point is drawn on the lens (a disc or a regular n-gon in the
z = 0 plane) and the ray runs from it through the pixel's point on that screen.
Every ray through one film point therefore meets the others on the focal plane
(in focus), while a point at depth z spreads over a copy of the aperture of radius
``lens_radius * |z - F| / z`` measured on the focal plane (the circle of confusion).

The structure (pinhole or thin lens, aperture shape, film size) is a static
:class:`CameraSpec`; everything an experiment may sweep (field of view, aperture,
focus) lives in the :class:`CameraParams` pytree, so changing it never retraces.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from jaxrt.errors import JaxrtInputError
from jaxrt.film.filters import FILTERS, filter_table, sample_filter_offset
from jaxrt.film.splat import splat_reach
from jaxrt.sampling.rng import Purpose, uniforms
from jaxrt.sampling.warp import square_to_uniform_disk_concentric, square_to_uniform_ngon
from jaxrt.scene.description import CameraDesc, FilmDesc
from jaxrt.vecmath import dot, mat_vec
from jaxrt.xla.upload import to_device

__all__ = ["CameraSpec", "CameraParams", "camera_from_desc", "generate_rays", "primary_t_max", "project_to_film"]

CAMERA_KINDS = ("pinhole", "thinlens")
APERTURES = ("disc", "ngon")


@dataclasses.dataclass(frozen=True)
class CameraSpec:
    """Static, hashable structure of a camera (jit specialises on it).

    **Fields:**

    - `kind`: ``"pinhole"`` or ``"thinlens"``.
    - `aperture`: ``"disc"`` or ``"ngon"`` (the lens shape; a pinhole has ``"disc"``).
    - `blades`: number of n-gon vertices (>= 3); 0 for a disc so that equal cameras
      share one compiled program.
    - `width`, `height`: film size in pixels.
    - `filter`: the pixel filter, ``"box"`` or ``"gaussian"`` (its table is in
      :class:`CameraParams`).
    - `filter_method`: ``"importance"`` (samples drawn from the filter, each in its
      own pixel) or ``"splat"`` (Gaussian only: uniform positions splatted over the
      filter's footprint, :mod:`jaxrt.film.splat`).  A box filter always has
      ``"importance"``: both are the same estimator there.
    - `splat_reach`: pixels a splat reaches on each side of its own pixel
      (:func:`jaxrt.film.splat.splat_reach`); 0 unless splatting.
    """

    kind: str
    aperture: str
    blades: int
    width: int
    height: int
    filter: str = "box"
    filter_method: str = "importance"
    splat_reach: int = 0

    def __post_init__(self):
        if self.kind not in CAMERA_KINDS:
            raise ValueError(f"camera kind must be one of {CAMERA_KINDS}, got {self.kind!r}")
        if self.aperture not in APERTURES:
            raise ValueError(f"aperture must be one of {APERTURES}, got {self.aperture!r}")
        if self.aperture == "ngon" and (not isinstance(self.blades, int) or self.blades < 3):
            raise ValueError(f"an n-gon aperture needs blades >= 3, got {self.blades!r}")
        if not (isinstance(self.width, int) and isinstance(self.height, int) and self.width > 0 and self.height > 0):
            raise ValueError(f"film size must be positive ints, got {self.width!r} x {self.height!r}")
        if self.filter not in FILTERS:
            raise ValueError(f"filter must be one of {FILTERS}, got {self.filter!r}")
        if self.filter_method not in ("importance", "splat") or (self.filter_method == "splat" and self.filter != "gaussian"):
            raise ValueError(f"filter_method must be 'importance', or 'splat' with a gaussian filter, got {self.filter_method!r}")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CameraParams:
    """Camera parameters, a pytree of float32 arrays.

    **Fields:**

    - `world_from_camera`: (4, 4) rigid transform (no scale) acting on column vectors.
    - `tan_half_fov`: (2,) tangent of half the field of view along film x and y.
    - `lens_radius`: () aperture radius in scene units (the n-gon's circumradius).
    - `focus_distance`: () distance of the in-focus plane along +z (> 0).
    - `aperture_rotation`: () radians; n-gon vertex k lies at angle
      ``aperture_rotation + 2 pi k / blades`` from camera +x towards +y.
    - `near_clip`: () depth (camera z) at which primary rays start.
    - `far_clip`: () depth (camera z) at which primary rays end (inf: never).
    - `filter_pdf`, `filter_cdf`: (TABLE_SEGMENTS + 1,) the tabulated 1-D filter
      density and CDF (:func:`jaxrt.film.filters.filter_table`), and `filter_radius`
      () its radius in pixels; None for the box filter.
    - `filter_stddev`: () the Gaussian's standard deviation in pixels (the splatting
      film's weights); None for the box filter.
    """

    world_from_camera: Float[Array, "4 4"]
    tan_half_fov: Float[Array, "2"]
    lens_radius: Float[Array, ""]
    focus_distance: Float[Array, ""]
    aperture_rotation: Float[Array, ""]
    near_clip: Float[Array, ""]
    far_clip: Float[Array, ""] = dataclasses.field(default_factory=lambda: jnp.float32(jnp.inf))
    filter_pdf: Float[Array, "m"] | None = None
    filter_cdf: Float[Array, "m"] | None = None
    filter_radius: Float[Array, ""] | None = None
    filter_stddev: Float[Array, ""] | None = None


def camera_from_desc(desc: CameraDesc, film: FilmDesc) -> tuple[CameraParams, CameraSpec]:
    """Build the device camera from its scene description.

    `desc.fov` is the full angle (degrees) along `desc.fov_axis`; the other axis
    follows from the film's aspect ratio with square pixels.  A pinhole gets a zero
    lens radius and the canonical ``aperture="disc", blades=0`` spec.

    **Arguments:**

    - `desc`: the :class:`~jaxrt.scene.description.CameraDesc`.
    - `film`: the :class:`~jaxrt.scene.description.FilmDesc` (for width and height).

    **Returns:** ``(params, spec)``.

    **Raises:** :class:`~jaxrt.errors.JaxrtInputError` naming the offending
    ``camera.*`` / ``film.*`` key.
    """

    def bad(key: str, message: str) -> JaxrtInputError:
        return JaxrtInputError(message, key=key)

    if desc.kind not in CAMERA_KINDS:
        raise bad("camera.kind", f"expected one of {CAMERA_KINDS}, got {desc.kind!r}")
    if desc.fov_axis not in ("x", "y"):
        raise bad("camera.fov_axis", f"expected 'x' or 'y', got {desc.fov_axis!r}")
    if not 0.0 < desc.fov < 180.0:
        raise bad("camera.fov", f"expected a full angle in (0, 180) degrees, got {desc.fov}")
    if film.width <= 0 or film.height <= 0:
        raise bad("film", f"expected a positive size, got {film.width} x {film.height}")
    world_from_camera = np.asarray(desc.world_from_camera, dtype=np.float64)
    if world_from_camera.shape != (4, 4) or not np.all(np.isfinite(world_from_camera)):
        raise bad("camera.world_from_camera", "expected a finite (4, 4) matrix")
    if desc.near_clip < 0.0:
        raise bad("camera.near_clip", f"expected >= 0, got {desc.near_clip}")
    if not desc.far_clip > desc.near_clip:
        raise bad("camera.far_clip", f"expected a depth > near_clip = {desc.near_clip}, got {desc.far_clip}")
    if film.filter not in FILTERS:
        raise bad("film.filter", f"expected one of {FILTERS}, got {film.filter!r}")
    if film.filter == "gaussian" and not (0.0 < film.filter_stddev < math.inf):
        raise bad("film.filter_stddev", f"expected a finite number > 0, got {film.filter_stddev}")
    method = film.filter_method
    if method not in ("importance", "splat"):
        raise bad("film.filter_method", f"expected 'importance' or 'splat', got {method!r}")
    if film.filter != "gaussian":
        method = "importance"  # the box filter's two methods are one estimator

    thin = desc.kind == "thinlens"
    if thin:
        if desc.aperture not in APERTURES:
            raise bad("camera.aperture", f"expected one of {APERTURES}, got {desc.aperture!r}")
        if desc.aperture_radius < 0.0:
            raise bad("camera.aperture_radius", f"expected >= 0, got {desc.aperture_radius}")
        if desc.focus_distance <= 0.0:
            raise bad("camera.focus_distance", f"expected > 0, got {desc.focus_distance}")
        if desc.aperture == "ngon" and desc.blades < 3:
            raise bad("camera.blades", f"expected an int >= 3, got {desc.blades}")
    aperture = desc.aperture if thin else "disc"
    blades = int(desc.blades) if aperture == "ngon" else 0

    tan_axis = math.tan(math.radians(desc.fov) / 2)
    aspect = film.width / film.height
    if desc.fov_axis == "x":
        tan_half_fov = (tan_axis, tan_axis / aspect)
    else:
        tan_half_fov = (tan_axis * aspect, tan_axis)

    f32 = lambda x: to_device(x, dtype=jnp.float32)  # noqa: E731
    params = CameraParams(
        world_from_camera=f32(world_from_camera),
        tan_half_fov=f32(tan_half_fov),
        lens_radius=f32(desc.aperture_radius if thin else 0.0),
        focus_distance=f32(desc.focus_distance),
        aperture_rotation=f32(math.radians(desc.aperture_rotation)),
        near_clip=f32(desc.near_clip),
        far_clip=f32(desc.far_clip),
    )
    if film.filter == "gaussian":
        pdf, cdf, radius = filter_table(film.filter_stddev)
        params = dataclasses.replace(
            params, filter_pdf=f32(pdf), filter_cdf=f32(cdf), filter_radius=f32(radius), filter_stddev=f32(film.filter_stddev)
        )

    spec = CameraSpec(
        kind=desc.kind,
        aperture=aperture,
        blades=blades,
        width=int(film.width),
        height=int(film.height),
        filter=film.filter,
        filter_method=method,
        splat_reach=splat_reach(film.filter_stddev) if method == "splat" else 0,
    )
    return params, spec


def _screen_point(params: CameraParams, spec: CameraSpec, film_xy: Array) -> Array:
    """(n, 3) camera-space point of the film positions on the z = 1 screen."""
    ndc_x = film_xy[:, 0] * (2.0 / spec.width) - 1
    ndc_y = film_xy[:, 1] * (2.0 / spec.height) - 1
    # Film x runs to the right = camera -x; film y runs down = camera -y.
    x = -ndc_x * params.tan_half_fov[0]
    y = -ndc_y * params.tan_half_fov[1]
    return jnp.stack([x, y, jnp.ones_like(x)], axis=-1)


def _lens_point(params: CameraParams, spec: CameraSpec, u_lens: Array) -> Array:
    """(n, 2) point on the aperture in camera xy, scene units."""
    if spec.aperture == "ngon":
        p = square_to_uniform_ngon(u_lens, spec.blades, params.aperture_rotation)
    else:
        p = square_to_uniform_disk_concentric(u_lens)
    return p * params.lens_radius


def generate_rays(
    params: CameraParams,
    spec: CameraSpec,
    film_xy: Float[ArrayLike, "n 2"],
    u_lens: Float[ArrayLike, "n 2"] | None = None,
) -> tuple[Float[Array, "n 3"], Float[Array, "n 3"], Float[Array, "n"]]:
    """World-space primary rays for film positions (and lens samples).

    Jit with `spec` static: ``jax.jit(generate_rays, static_argnums=1)``.

    **Arguments:**

    - `params`, `spec`: the camera.
    - `film_xy`: (n, 2) continuous film positions in pixels ((0, 0) top-left corner,
      x right, y down).
    - `u_lens`: (n, 2) uniform samples in [0, 1)^2 for the lens; ignored (may be
      None) for a pinhole.

    **Returns:** ``(origins, directions, t_min)``: (n, 3) world-space origins (the
    camera position, or the lens point), (n, 3) unit world-space directions, and (n,)
    the ray parameter where the ray crosses the near-clip plane ``z = near_clip`` of
    camera space, i.e. ``near_clip / d_z`` with ``d_z`` the camera-space z of the unit
    direction (a plane, not a sphere, so the clip is the same depth for every pixel).
    """
    film_xy = jnp.asarray(film_xy, dtype=jnp.float32)
    screen = _screen_point(params, spec, film_xy)
    if spec.kind == "pinhole":
        origin = jnp.zeros_like(screen)
        d = screen
    else:
        if u_lens is None:
            raise ValueError("a thin-lens camera needs u_lens samples")
        lens = _lens_point(params, spec, jnp.asarray(u_lens, dtype=jnp.float32))
        origin = jnp.concatenate([lens, jnp.zeros_like(lens[:, :1])], axis=-1)
        # The screen scaled to the focus distance keeps the field of view (lecture).
        d = screen * params.focus_distance - origin
    # d_z is 1 (pinhole) or F > 0 (thin lens), so the length never vanishes.
    d = d / jnp.sqrt(dot(d, d))[:, None]
    t_min = params.near_clip / d[:, 2]

    rotation = params.world_from_camera[:3, :3]
    translation = params.world_from_camera[:3, 3]
    origins = mat_vec(rotation, origin) + translation[None, :]
    directions = mat_vec(rotation, d)
    # Keeps directions unit after float32 rounding of the rotation; for a rigid
    # transform this is a no-op, so t_min stays valid.
    directions = directions / jnp.sqrt(dot(directions, directions))[:, None]
    return origins, directions, t_min


def primary_t_max(params: CameraParams, directions: Float[ArrayLike, "n 3"]) -> Float[Array, "n"]:
    """(n,) ray parameter where camera rays with unit world `directions` reach the
    far-clip plane ``z = far_clip`` of camera space: ``far_clip / d_z`` (inf for an
    infinite far clip).  Like t_min it is measured from the ray origin, which lies in
    the z = 0 plane for both camera kinds, so the clipped interval is exactly the
    depths [near_clip, far_clip] (Mitsuba measures from the near plane instead:
    the same interval)."""
    d_z = dot(jnp.asarray(directions, jnp.float32), params.world_from_camera[None, :3, 2])
    # Camera rays always look forwards (d_z > 0); the guard only keeps it finite.
    return params.far_clip / jnp.where(d_z > 0, d_z, 1.0)


def project_to_film(
    params: CameraParams, spec: CameraSpec, points: Float[ArrayLike, "n 3"]
) -> tuple[Float[Array, "n 2"], Float[Array, "n"]]:
    """Film position of world points seen through the lens centre (the pinhole view).

    For a thin lens this is the centre of a point's circle of confusion.

    **Arguments:**

    - `params`, `spec`: the camera.
    - `points`: (n, 3) world-space points.

    **Returns:** ``(film_xy, depth)``: (n, 2) film positions in pixels (NaN for
    points with depth <= 0) and (n,) camera-space z.
    """
    points = jnp.asarray(points, dtype=jnp.float32)
    rotation = params.world_from_camera[:3, :3]
    translation = params.world_from_camera[:3, 3]
    # Rigid: the inverse rotation is the transpose.
    local = (points - translation[None, :]) @ rotation
    z = local[:, 2]
    front = z > 0
    inv_z = jnp.where(front, 1 / jnp.where(front, z, 1), jnp.nan)
    ndc_x = -(local[:, 0] * inv_z) / params.tan_half_fov[0]
    ndc_y = -(local[:, 1] * inv_z) / params.tan_half_fov[1]
    film_xy = jnp.stack([(ndc_x + 1) * (0.5 * spec.width), (ndc_y + 1) * (0.5 * spec.height)], axis=-1)
    return film_xy, z


def film_offsets(params: CameraParams, spec: CameraSpec, u_film: Float[ArrayLike, "n 2"]) -> Float[Array, "n 2"]:
    """(n, 2) film position of camera samples relative to their pixel's top-left
    corner, from uniforms `u_film` in [0, 1)^2: ``u`` for the box filter; for the
    Gaussian ``0.5 + offset`` with each axis's offset drawn independently from the
    tabulated filter (:func:`jaxrt.film.filters.sample_filter_offset`).  A splatting
    film takes ``u`` too: its filter is applied when the sample is added."""
    u_film = jnp.asarray(u_film, jnp.float32)
    if spec.filter == "box" or spec.filter_method == "splat":
        return u_film

    return 0.5 + sample_filter_offset(params.filter_pdf, params.filter_cdf, params.filter_radius, u_film)


def sample_primary_rays(params: CameraParams, spec: CameraSpec, width: int, key, sample, pixels):
    """Camera rays of (pixel, sample) pairs: a position in or around each pixel drawn
    from its filter (:func:`film_offsets`) and, for a thin lens, a point on the
    aperture, drawn from the render's FILM and LENS streams.  `pixels` (n,) row-major
    indices into a film `width` wide; `sample` a scalar or (n,).  Returns
    :func:`generate_rays`' triple (the far clip is :func:`primary_t_max`)."""

    film_xy = sample_film_positions(params, spec, width, key, sample, pixels)
    u_lens = uniforms(key, sample, 0, Purpose.LENS, pixels, 2) if spec.kind == "thinlens" else None
    return generate_rays(params, spec, film_xy, u_lens)


def sample_film_positions(params: CameraParams, spec: CameraSpec, width: int, key, sample, pixels) -> Float[Array, "n 2"]:
    """(n, 2) continuous film positions of (pixel, sample) pairs, from the render's
    FILM stream: what :func:`sample_primary_rays` traces, recomputable from the
    indices alone (the splatting film needs it when a path ends)."""

    u_film = uniforms(key, sample, 0, Purpose.FILM, pixels, 2)
    corner = jnp.stack([(pixels % width).astype(jnp.float32), (pixels // width).astype(jnp.float32)], axis=-1)
    return corner + film_offsets(params, spec, u_film)
