"""Host-side scene description: what a scene file says, validated, in numpy.

The loader (:mod:`jaxrt.scene.load`) turns a YAML file into a :class:`SceneDescription`;
:mod:`jaxrt.scene.compile` turns that into the device pytree plus its static structure
spec.  Everything here is plain numpy / Python so it can be inspected and tested without
JAX.  All geometry is already in world space (shape transforms applied on the host).

Units: lengths in scene units, angles in degrees in the file and in these records,
radiance in W/(sr m^2) per RGB channel, intensity in W/sr, irradiance in W/m^2.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class CameraDesc:
    """A camera. Camera space: +z looks forward, +y is up, +x is image *left*
    (Mitsuba's convention, so that a right-handed frame looks the natural way)."""

    kind: str  # "pinhole" | "thinlens"
    world_from_camera: np.ndarray  # (4, 4) float64, rigid (no scale)
    fov: float  # full field of view in degrees along `fov_axis`
    fov_axis: str  # "x" | "y"
    near_clip: float = 1e-4  # primary rays start at this camera-space depth (a plane z = near_clip)
    far_clip: float = float("inf")  # and end at this depth (> near_clip); secondary rays are not clipped
    aperture_radius: float = 0.0  # thin lens only, scene units
    focus_distance: float = 1.0  # thin lens only, distance of the in-focus plane along +z
    aperture: str = "disc"  # "disc" | "ngon"
    blades: int = 6  # n-gon only
    aperture_rotation: float = 0.0  # n-gon only, degrees


@dataclasses.dataclass(frozen=True)
class FilmDesc:
    width: int
    height: int
    spp: int
    filter: str = "box"  # "box" | "gaussian" (Mitsuba 3's, sampled: see jaxrt.film.filters)
    filter_stddev: float = 0.5  # gaussian only: standard deviation in pixels (radius 4 stddev)
    filter_method: str = "importance"  # "importance" | "splat" (Mitsuba's estimator: see jaxrt.film.splat)


@dataclasses.dataclass(frozen=True)
class TextureDesc:
    """A bitmap texture, decoded to linear float32 (H, W, 3), addressed by mesh UVs
    with (0, 0) at the bottom-left of the image and repeat wrapping."""

    file: str
    pixels: np.ndarray  # (H, W, 3) float32, linear
    filter: str = "bilinear"


@dataclasses.dataclass(frozen=True)
class MaterialDesc:
    """A named material.

    `params` by kind (RGB values are length-3 float arrays; a texture replaces an RGB):

    - diffuse: ``reflectance`` (RGB or TextureDesc)
    - conductor: ``eta`` (RGB), ``k`` (RGB), ``roughness`` (float, GGX alpha; 0 = smooth),
      ``specular_reflectance`` (RGB, multiplier, default 1)
    - dielectric: ``int_ior``, ``ext_ior`` (floats), ``roughness`` (float)
    - plastic: ``reflectance`` (RGB or TextureDesc, diffuse base), ``int_ior``,
      ``ext_ior``, ``roughness``
    """

    name: str
    kind: str
    params: dict[str, Any]
    two_sided: bool = False
    key: str = ""  # key path in the scene file, for later error messages


@dataclasses.dataclass(frozen=True)
class EmitterDesc:
    """An emitter. `params` by kind:

    - area: ``radiance`` (RGB), attached to a mesh; emits on the side its normal faces
      (both sides when ``two_sided``)
    - point: ``position`` (3,), ``intensity`` (RGB, W/sr)
    - spot: ``position`` (3,), ``direction`` (3,, unit, the axis the light points
      along), ``intensity`` (RGB, W/sr on the axis), ``inner_angle``, ``outer_angle``
      (degrees from the axis: full intensity inside the inner cone, none outside the
      outer one), ``falloff`` (``smoothstep`` or ``mitsuba``, see jaxrt.lights.spot)
    - projector: ``position``, ``direction``, ``up`` (3,), ``intensity`` (RGB, W/sr per
      unit pixel value), ``image`` (H, W, 3) linear RGB, ``file``, ``fov`` and ``fov_y``
      (degrees, full angles; ``fov_y`` None: from the aspect ratio)
    - directional: ``direction`` (3,, unit, the way the light travels), ``irradiance`` (RGB)
    - constant: ``radiance`` (RGB), an environment seen by every escaping ray
    - envmap: ``image`` (H, 2H, 3) linear RGB, ``file``, ``scale`` (RGB),
      ``convention`` ("mitsuba" or "lecture"), ``to_world`` (3, 3) rotation
    - skybox: ``faces`` (6, S, S, 3) linear RGB (+x, -x, +y, -y, +z, -z), ``folder``,
      ``scale`` (RGB)
    """

    kind: str
    params: dict[str, Any]
    two_sided: bool = False
    key: str = ""


@dataclasses.dataclass(frozen=True)
class MeshDesc:
    """One triangle mesh in world space."""

    name: str
    vertices: np.ndarray  # (V, 3) float64, world space
    faces: np.ndarray  # (F, 3) int64, counter-clockwise seen from the front
    normals: np.ndarray | None  # (V, 3) float64 world-space unit vertex normals, or None
    uvs: np.ndarray | None  # (V, 2) float64, or None
    material: str  # name of a MaterialDesc
    emitter: EmitterDesc | None  # an area emitter, or None
    source: str = ""  # file it came from ("" for built-ins)
    key: str = ""  # key path in the scene file, e.g. "shapes[3]"
    # (center (3,), radius) of a sphere shape whose transform kept it a sphere: every
    # vertex lies on it, so the mesh is inside it (sphere lights sample its cone).
    sphere: tuple[tuple[float, float, float], float] | None = None
    # An analytic sphere (``sphere`` is its centre and radius): rendered as the true
    # sphere, not as these triangles, which only record its placement.  ``inward``:
    # its normals point into the sphere (flip_normals, or a mirroring transform).
    analytic: bool = False
    inward: bool = False
    # An analytic disk (``analytic`` is True, ``sphere`` None): ``(center (3,), axes
    # (3, 3), to_local (3, 3), flip_v)`` from :func:`jaxrt.bvh.disks.disk_frames`;
    # ``flip_v``: its polar UVs' v is mirrored (``flip_tex_coords``).
    disk: tuple | None = None


@dataclasses.dataclass(frozen=True)
class IntegratorDesc:
    kind: str  # one of INTEGRATOR_KINDS
    params: dict[str, Any]


@dataclasses.dataclass(frozen=True)
class SceneDescription:
    file: str  # the scene file (absolute path), "" for scenes built in code
    camera: CameraDesc
    film: FilmDesc
    materials: dict[str, MaterialDesc]  # insertion-ordered
    meshes: tuple[MeshDesc, ...]
    emitters: tuple[EmitterDesc, ...]  # non-area emitters (area ones live on meshes)
    integrator: IntegratorDesc
    # Key path -> element id, for scenes imported from Mitsuba XML (jaxrt.scene.parameters
    # names their parameters by these ids).
    ids: dict[str, str] = dataclasses.field(default_factory=dict)
