"""The compiled scene: a device pytree (:class:`Scene`) plus its static structure
(:class:`SceneSpec`); :func:`jaxrt.scene.compile.compile_scene` builds them.

`Scene` holds only arrays (a pytree, passed to jitted stages as an argument, never
closed over, so XLA does not constant-fold megabytes of geometry into the program).
`SceneSpec` is frozen and hashable: which material and emitter kinds exist, how many,
which optional attributes (UVs, shading normals, textures) are present, the camera's
structure and the integrator.  Jitted stages take the spec as a static argument, so
the compiled program contains code only for what the scene has; changing any array
(a light's radiance, a material's colour) reuses the compiled program.
"""

from __future__ import annotations

import dataclasses

import jax

from jaxrt.bvh.analytic import WithAnalytic
from jaxrt.bvh.split import SplitTriangles
from jaxrt.bvh.traverse import BVH
from jaxrt.bvh.triangle_list import TriangleList
from jaxrt.camera import CameraParams, CameraSpec
from jaxrt.lights.cubemap import CubeMap
from jaxrt.lights.envmap import EnvironmentMap
from jaxrt.lights.ies import IESTable
from jaxrt.lights.projector import Projector
from jaxrt.lights.selection import LightTable
from jaxrt.lights.tessellated_sky import TessellatedSky
from jaxrt.materials import MaterialTable, TextureAtlas
from jaxrt.scene.description import SceneDescription

__all__ = ["CompiledScene", "Emitters", "Geometry", "Scene", "SceneSpec"]


@dataclasses.dataclass(frozen=True)
class SceneSpec:
    """Static structure of a scene (hashable; jit specialises on it)."""

    material_kinds: tuple[str, ...]
    emitter_kinds: tuple[str, ...]
    emitter_counts: tuple[tuple[str, int], ...]
    n_triangles: int
    n_materials: int
    has_textures: bool
    has_shading_normals: bool
    has_uvs: bool
    camera: CameraSpec
    integrator: str
    max_depth: int = 0  # path segments (path integrator; a static loop bound)
    n_spheres: int = 0  # analytic spheres, primitives n_triangles .. n_triangles + n_spheres - 1
    n_disks: int = 0  # analytic disks, the primitives after the spheres
    # (kind, key, value): BSDF choices every row of a kind shares, traced as constants
    # (jaxrt.materials.shared_choices).
    material_choices: tuple[tuple[str, str, bool | int], ...] = ()
    nee_samples: int = 1  # light samples per path vertex (path integrator; unrolled)
    # mis: optimal's techniques with a weight each, K (jaxrt.integrators.optimal_mis); 0: off.
    optimal_mis: int = 0

    @property
    def width(self) -> int:
        return self.camera.width

    @property
    def height(self) -> int:
        return self.camera.height


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Geometry:
    """Per-primitive attributes.  Primitives are the N triangles, in input order,
    then the S analytic spheres (primitive ``N + s``), then the K analytic disks
    (primitive ``N + S + k``).

    - ``vertices`` (N, 3, 3), ``normals`` (N, 3, 3) unit shading normals per vertex
      (None without any), ``uvs`` (N, 3, 2) (None without any): triangles only.
    - ``material`` (N + S,) int32.
    - ``sphere_center`` (S, 3), ``sphere_radius`` (S,), ``sphere_inward`` (S,) bool
      (normals point into the sphere): None without analytic spheres.
    - ``disk_center`` (K, 3), ``disk_axes`` (K, 3, 3) (rows: the images of object
      x and y, and the unit normal), ``disk_to_local`` (K, 3, 3), ``disk_flip_v``
      (K,) bool (see :mod:`jaxrt.bvh.disks`): None without analytic disks.
    """

    vertices: jax.Array
    normals: jax.Array | None
    uvs: jax.Array | None
    material: jax.Array
    sphere_center: jax.Array | None = None
    sphere_radius: jax.Array | None = None
    sphere_inward: jax.Array | None = None
    disk_center: jax.Array | None = None
    disk_axes: jax.Array | None = None
    disk_to_local: jax.Array | None = None
    disk_flip_v: jax.Array | None = None


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Emitters:
    """Emitter parameters by kind; a field is None when the scene has no such kind.

    - ``area_radiance`` (N + S + K, 3): per-primitive (triangle, analytic sphere, disk)
      emitted radiance (0 for non-emitters), ``area_two_sided`` (N + S + K,) bool,
      ``area_emitter`` (N + S + K,) int32: the emissive shape a primitive belongs to
      (an index among the scene's emissive shapes), -1 for non-emitters.
    - ``point_position``, ``point_intensity`` (P, 3); with IES profiles,
      ``point_ies`` (a profile table or None per light), ``point_ies_frame``
      (P, 3, 3) rows x, y, z of each light's space, and ``point_flux_factor`` (P,)
      (profile flux / 4 pi, for light selection).
    - ``spot_position``, ``spot_direction`` (unit axis), ``spot_intensity`` (S, 3);
      ``spot_cos_inner``, ``spot_cos_outer``, ``spot_inner``, ``spot_outer`` (S,)
      (half-angles in radians); ``spot_falloff`` (S,) int32 law code
      (:mod:`jaxrt.lights.spot`); with IES profiles, ``spot_ies`` (a profile table
      or None per spot) and ``spot_ies_frame`` (S, 3, 3), as for point lights (z is
      the spot's axis).
    - ``directional_direction`` (D, 3) unit, the way light travels;
      ``directional_irradiance`` (D, 3).
    - ``constant_radiance`` (3,): the constant environment.
    - ``envmap`` (an equirectangular map), ``skybox`` (a cube map), and
      ``sky_sampler`` (the tessellated-sky NEE sampler, when ``env_sampling`` is
      ``tessellated`` or ``tessellated_average``); at most one environment emitter per scene.
    - ``sphere_center`` (L, 3), ``sphere_radius`` (L,): emissive sphere shapes
      (analytic, or tessellated with every vertex on that sphere), sampled for NEE by
      the cone of directions they subtend; ``sphere_of_triangle`` (N + S + K,) int32: the
      sphere light a primitive (triangle, analytic sphere or disk) belongs to, -1 for none.
    """

    area_radiance: jax.Array | None = None
    area_two_sided: jax.Array | None = None
    area_emitter: jax.Array | None = None
    point_position: jax.Array | None = None
    point_intensity: jax.Array | None = None
    point_ies: tuple[IESTable | None, ...] | None = None  # per point light
    point_ies_frame: jax.Array | None = None
    point_flux_factor: jax.Array | None = None
    projectors: tuple[Projector, ...] | None = None
    spot_position: jax.Array | None = None
    spot_direction: jax.Array | None = None
    spot_intensity: jax.Array | None = None
    spot_cos_inner: jax.Array | None = None
    spot_cos_outer: jax.Array | None = None
    spot_inner: jax.Array | None = None
    spot_outer: jax.Array | None = None
    spot_falloff: jax.Array | None = None
    spot_ies: tuple[IESTable | None, ...] | None = None  # per spot
    spot_ies_frame: jax.Array | None = None
    directional_direction: jax.Array | None = None
    directional_irradiance: jax.Array | None = None
    constant_radiance: jax.Array | None = None
    envmap: EnvironmentMap | None = None
    skybox: CubeMap | None = None
    sky_sampler: TessellatedSky | None = None  # env_sampling: tessellated, tessellated_average
    sphere_center: jax.Array | None = None
    sphere_radius: jax.Array | None = None
    sphere_of_triangle: jax.Array | None = None


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Scene:
    """Everything a render reads, as device arrays.  ``accel`` is the ray-query
    structure (:mod:`jaxrt.bvh.query` answers queries of any of them): a :class:`BVH`, or for a scene of at most
    :data:`jaxrt.bvh.triangle_list.MAX_TRIANGLES` triangles a :class:`TriangleList`
    (see :func:`compile_scene`), or both, a BVH of the meshes and a list of the
    few-triangle shapes, in a :class:`~jaxrt.bvh.split.SplitTriangles`; wrapped with
    the analytic spheres and disks in a :class:`~jaxrt.bvh.analytic.WithAnalytic`
    when the scene has any."""

    accel: BVH | TriangleList | SplitTriangles | WithAnalytic
    geometry: Geometry
    materials: MaterialTable
    textures: TextureAtlas | None
    emitters: Emitters
    camera: CameraParams
    integrator: dict
    lights: LightTable | None = None  # the path integrator's light selection, else None


@dataclasses.dataclass(frozen=True)
class CompiledScene:
    """A loaded scene: device arrays, static spec, the description it came from, and
    how long building took (seconds)."""

    scene: Scene
    spec: SceneSpec
    description: SceneDescription
    build_seconds: float
