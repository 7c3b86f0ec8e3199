"""Compile a scene description into a device pytree plus its static structure
(:mod:`jaxrt.scene.types` defines both)."""

from __future__ import annotations

import dataclasses
import time

import jax.numpy as jnp
import numpy as np

from jaxrt.bsdfs import check_supported
from jaxrt.bvh.analytic import WithAnalytic
from jaxrt.bvh.build import DEFAULT_LEAF_SIZE
from jaxrt.bvh.disks import disks
from jaxrt.bvh.spheres import spheres
from jaxrt.bvh.split import SIMPLE_SHAPE_TRIANGLES, split_triangles
from jaxrt.bvh.traverse import bvh_from_triangles
from jaxrt.bvh.triangle_list import MAX_TRIANGLES, triangle_list
from jaxrt.camera import camera_from_desc
from jaxrt.errors import SceneError
from jaxrt.integrators import optimal_mis
from jaxrt.lights import build_light_table
from jaxrt.lights.cubemap import cube_map
from jaxrt.lights.envmap import environment_map
from jaxrt.lights.ies import ies_table
from jaxrt.lights.projector import projector
from jaxrt.lights.spot import FALLOFF_CODES
from jaxrt.lights.tessellated_sky import tessellated_sky_sampler
from jaxrt.materials import pack_materials, shared_choices
from jaxrt.scene.description import SceneDescription
from jaxrt.scene.types import CompiledScene, Emitters, Geometry, Scene, SceneSpec
from jaxrt.vocabulary import EMITTER_KINDS, ENVIRONMENT_KINDS, MIS_MODES, MIS_TECHNIQUES, RR_MODES
from jaxrt.xla.upload import to_device

ACCELERATORS = ("auto", "bvh", "list")


#: A shape narrower than this many float32 spacings at its position has collapsed:
#: its vertices round to a handful of points and it renders as nothing.
COLLAPSE_SPACINGS = 4


def _check_float32_extent(desc: SceneDescription, m) -> None:
    """Refuse a shape that float32 cannot resolve where it stands (a 0.46-wide light
    1e7 from the origin, where float32's spacing is 1, rendered black)."""
    if m.name == "_placeholder" or not len(m.faces):
        return
    v = np.asarray(m.vertices, np.float64)
    extent = float(np.max(v.max(axis=0) - v.min(axis=0)))
    far = float(np.max(np.abs(v)))
    spacing = float(np.spacing(np.float32(far)))
    if extent < COLLAPSE_SPACINGS * spacing:
        raise SceneError(
            f"the shape is {extent:.3g} wide at {far:.3g} from the origin, where float32 resolves only "
            f"{spacing:.3g}: it would collapse; move the scene nearer the origin or scale it up",
            file=desc.file or None, key=m.key or m.name,
        )


def compile_scene(
    desc: SceneDescription, *, leaf_size: int = DEFAULT_LEAF_SIZE, accel: str = "auto"
) -> CompiledScene:
    """Turn a validated :class:`SceneDescription` into a :class:`CompiledScene`.

    `accel` picks the ray-query structure: ``"bvh"``, ``"list"`` (every ray tested
    against every triangle, :mod:`jaxrt.bvh.triangle_list`), or ``"auto"``: the list
    for scenes of at most :data:`~jaxrt.bvh.triangle_list.MAX_TRIANGLES` triangles,
    where it is faster, else the BVH, with the shapes of at most
    :data:`~jaxrt.bvh.split.SIMPLE_SHAPE_TRIANGLES` triangles (rectangles, cubes) in
    a list beside it (:mod:`jaxrt.bvh.split`) when there are some and they fit a
    list.  All give the same hits (ties between two triangles at exactly equal t
    aside).
    """
    if accel not in ACCELERATORS:
        raise ValueError(f"accel must be one of {ACCELERATORS}, got {accel!r}")
    start = time.perf_counter()
    # Primitive order: triangles, analytic spheres, analytic disks.
    analytic_spheres = [m for m in desc.meshes if m.analytic and m.disk is None]
    analytic_disks = [m for m in desc.meshes if m.analytic and m.disk is not None]
    analytic = analytic_spheres + analytic_disks
    meshes = [m for m in desc.meshes if not m.analytic]
    if sum(len(m.faces) for m in meshes) == 0:
        if not analytic:
            raise SceneError("the scene has no triangles; add at least one shape", file=desc.file or None, key="shapes")
        # The triangle structures need one triangle: a degenerate one, which no ray hits.
        c = np.asarray(analytic[0].sphere[0] if analytic[0].disk is None else analytic[0].disk[0], float)
        meshes = [dataclasses.replace(analytic[0], vertices=c[None], faces=np.zeros((1, 3), np.int64),
                                      normals=None, uvs=None, emitter=None, analytic=False, sphere=None, disk=None,
                                      name="_placeholder")]
    names = list(desc.materials)
    for m in meshes + analytic:
        if m.material not in desc.materials:
            raise SceneError(
                f"unknown material {m.material!r}; defined: {', '.join(names)}", file=desc.file or None, key=m.key
            )

    for m in meshes:
        _check_float32_extent(desc, m)
    tris = np.concatenate([m.vertices[m.faces] for m in meshes]).astype(np.float32)
    if not np.isfinite(tris).all():
        raise SceneError("geometry contains NaN or infinite coordinates", file=desc.file or None, key="shapes")
    has_normals = any(m.normals is not None for m in meshes)
    has_uvs = any(m.uvs is not None for m in meshes)

    def per_mesh_normals(m):
        if m.normals is not None:
            return m.normals[m.faces]
        v = m.vertices[m.faces]
        ng = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        ng /= np.maximum(np.linalg.norm(ng, axis=-1, keepdims=True), 1e-300)
        return np.repeat(ng[:, None], 3, axis=1)

    normals = np.concatenate([per_mesh_normals(m) for m in meshes]) if has_normals else None
    uvs = (
        np.concatenate([m.uvs[m.faces] if m.uvs is not None else np.zeros((len(m.faces), 3, 2)) for m in meshes])
        if has_uvs
        else None
    )
    material = np.concatenate([np.full(len(m.faces), names.index(m.material)) for m in meshes])
    material = np.concatenate([material, [names.index(m.material) for m in analytic]]).astype(np.int32)
    table, kinds, atlas = pack_materials([desc.materials[n] for n in names])
    choices = shared_choices([desc.materials[n] for n in names])

    emitters, counts = _pack_emitters(desc, meshes + analytic)
    camera, camera_spec = camera_from_desc(desc.camera, desc.film)
    # The triangles of few-triangle shapes (a room's floor and walls), for "auto".
    simple = np.concatenate([np.full(len(m.faces), len(m.faces) <= SIMPLE_SHAPE_TRIANGLES) for m in meshes])
    if accel == "list" or (accel == "auto" and len(tris) <= MAX_TRIANGLES):
        bvh = triangle_list(tris)
    elif accel == "auto" and 0 < simple.sum() <= MAX_TRIANGLES:
        bvh = split_triangles(tris, simple, leaf_size=leaf_size)
    else:
        bvh = bvh_from_triangles(tris, leaf_size=leaf_size)
    sphere_fields = {}
    if analytic:
        bvh = WithAnalytic(triangles=bvh)
    if analytic_spheres:
        center = np.asarray([m.sphere[0] for m in analytic_spheres], np.float32)
        radius = np.asarray([m.sphere[1] for m in analytic_spheres], np.float32)
        bvh = dataclasses.replace(bvh, spheres=spheres(center, radius, len(tris)))
        sphere_fields = dict(
            sphere_center=to_device(center),
            sphere_radius=to_device(radius),
            sphere_inward=to_device([m.inward for m in analytic_spheres]),
        )
    if analytic_disks:
        center = np.asarray([m.disk[0] for m in analytic_disks], np.float32)
        axes = np.asarray([m.disk[1] for m in analytic_disks], np.float32)
        to_local = np.asarray([m.disk[2] for m in analytic_disks], np.float32)
        bvh = dataclasses.replace(bvh, disks=disks(center, to_local, len(tris) + len(analytic_spheres)))
        sphere_fields.update(
            disk_center=to_device(center),
            disk_axes=to_device(axes),
            disk_to_local=to_device(to_local),
            disk_flip_v=to_device([bool(m.disk[3]) for m in analytic_disks]),
        )
    integrator, max_depth = _integrator_arrays(desc)
    scene = Scene(
        accel=bvh,
        geometry=Geometry(
            vertices=to_device(tris),
            normals=None if normals is None else to_device(normals, jnp.float32),
            uvs=None if uvs is None else to_device(uvs, jnp.float32),
            material=to_device(material, jnp.int32),
            **sphere_fields,
        ),
        materials=table,
        textures=atlas,
        emitters=emitters,
        camera=camera,
        integrator=integrator,
    )
    optimal_components = 0
    if desc.integrator.kind == "path":
        lights = build_light_table(
            scene.emitters,
            scene.geometry,
            desc.integrator.params["light_selection"],
            environment_strategy=environment_strategy(desc) or "uniform",
        )
        scene = dataclasses.replace(scene, lights=lights)
        if desc.integrator.params["mis"] == "optimal":
            reason = optimal_mis.check_supported(lights, camera_spec)
            if reason is not None:
                raise SceneError(f"mis: optimal {reason}", file=desc.file or None, key="integrator.mis")
            # Each pixel's optimal weights, solved by the render between passes (0: balance).
            optimal_components = optimal_mis.components(lights)
            alpha = to_device(np.zeros((camera_spec.width * camera_spec.height, optimal_components, 3), np.float32))
            scene = dataclasses.replace(scene, integrator={**scene.integrator, "mis_alpha": alpha})
    spec = SceneSpec(
        material_kinds=kinds,
        emitter_kinds=tuple(k for k, _ in counts),
        emitter_counts=counts,
        n_triangles=int(tris.shape[0]),
        n_materials=len(names),
        has_textures=atlas is not None,
        has_shading_normals=has_normals,
        has_uvs=has_uvs,
        camera=camera_spec,
        integrator=desc.integrator.kind,
        max_depth=max_depth,
        n_spheres=len(analytic_spheres),
        n_disks=len(analytic_disks),
        material_choices=choices,
        nee_samples=int(desc.integrator.params.get("nee_samples", 1)),
        optimal_mis=optimal_components,
    )
    if desc.integrator.kind == "path":
        check_supported(spec.material_kinds)
    return CompiledScene(scene=scene, spec=spec, description=desc, build_seconds=time.perf_counter() - start)


def _integrator_arrays(desc: SceneDescription) -> tuple[dict, int]:
    """The integrator's sweepable parameters as arrays (strategies as integer codes,
    so changing one does not recompile) and its static loop bound."""
    params = desc.integrator.params
    if desc.integrator.kind != "path":
        arrays = {k: to_device(v, jnp.float32) for k, v in params.items() if isinstance(v, (int, float))}
        return arrays, 0
    arrays = {
        # Optimal MIS weights the first vertex by its own code (SceneSpec.optimal_mis)
        # and every later one by the balance heuristic.
        "mis": to_device(MIS_MODES.index("balance" if params["mis"] == "optimal" else params["mis"]), jnp.int32),
        "mis_beta": to_device(params["mis_beta"], jnp.float32),
        "technique": to_device(MIS_TECHNIQUES.index(params.get("technique", "all")), jnp.int32),
        "rr": to_device(RR_MODES.index(params["rr"]), jnp.int32),
        "rr_p": to_device(params["rr_p"], jnp.float32),
        "rr_depth": to_device(params["rr_depth"], jnp.int32),
    }
    return arrays, int(params["max_depth"])


def environment_strategy(desc: SceneDescription) -> str | None:
    """How NEE samples the scene's environment (None without one): the
    integrator's ``env_sampling`` with ``auto`` resolved (importance for an envmap,
    tessellated for a skybox, uniform for a constant)."""
    kinds = [e.kind for e in desc.emitters if e.kind in ENVIRONMENT_KINDS]
    if not kinds:
        return None
    mode = desc.integrator.params.get("env_sampling", "auto")
    if mode == "auto":
        return {"envmap": "importance", "skybox": "tessellated", "constant": "uniform"}[kinds[0]]
    if mode in ("importance", "compensated") and kinds[0] != "envmap":
        raise SceneError(
            f"env_sampling: {mode} needs an envmap emitter (this scene's environment is a {kinds[0]}); "
            "use tessellated or uniform",
            file=desc.file or None,
            key="integrator.env_sampling",
        )
    if mode == "compensated":
        return "importance"  # the same sampler and program; only its table differs (environment_compensation)
    if mode in ("tessellated", "tessellated_average") and kinds[0] == "constant":
        return "uniform"  # a constant sky is uniform: its tessellation (and its averages) would be too
    return mode


def environment_compensation(desc: SceneDescription) -> float:
    """The MIS compensation of the environment map's NEE density, as a multiple of
    its mean luminance (0 unless ``env_sampling: compensated``;
    :func:`jaxrt.lights.envmap.sampling_knots`)."""
    params = desc.integrator.params
    return float(params.get("env_compensation", 1.0)) if params.get("env_sampling") == "compensated" else 0.0


def _index_of(mesh, meshes) -> int:
    """Position of `mesh` in `meshes` by identity (-1 if absent): mesh descriptions
    hold arrays, so ``==`` between two of them is not a truth value."""
    return next((i for i, m in enumerate(meshes) if m is mesh), -1)


def _pack_emitters(desc: SceneDescription, shapes: list) -> tuple[Emitters, tuple[tuple[str, int], ...]]:
    """Emitter arrays; `shapes` are the meshes in primitive order (triangle meshes,
    then analytic spheres and disks, one primitive each)."""
    fields = {}
    counts = {}
    prims = lambda m: 1 if m.analytic else len(m.faces)  # noqa: E731
    emissive = [m for m in shapes if m.emitter is not None]
    if emissive:
        radiance = np.concatenate(
            [
                np.broadcast_to(np.asarray(m.emitter.params["radiance"], float) if m.emitter else 0.0, (prims(m), 3))
                for m in shapes
            ]
        )
        two_sided = np.concatenate(
            [np.full(prims(m), bool(m.emitter and m.emitter.two_sided)) for m in shapes]
        )
        fields["area_radiance"] = to_device(radiance, jnp.float32)
        fields["area_two_sided"] = to_device(two_sided)
        # Which emissive shape each primitive belongs to: selection that treats a
        # shape as one emitter (light_selection: uniform_emitter) needs it.
        fields["area_emitter"] = to_device(
            np.concatenate([np.full(prims(m), _index_of(m, emissive)) for m in shapes]), jnp.int32
        )
        counts["area"] = len(emissive)
        sphere_lights = [m for m in emissive if m.sphere is not None]
        if sphere_lights:
            owner = np.concatenate(
                [np.full(prims(m), _index_of(m, sphere_lights)) for m in shapes]
            )
            fields["sphere_center"] = to_device([m.sphere[0] for m in sphere_lights], jnp.float32)
            fields["sphere_radius"] = to_device([m.sphere[1] for m in sphere_lights], jnp.float32)
            fields["sphere_of_triangle"] = to_device(owner, jnp.int32)
    by_kind = {k: [e for e in desc.emitters if e.kind == k] for k in EMITTER_KINDS}
    if by_kind["point"]:
        points = by_kind["point"]
        fields["point_position"] = to_device([e.params["position"] for e in points], jnp.float32)
        fields["point_intensity"] = to_device([e.params["intensity"] for e in points], jnp.float32)
        if any("ies" in e.params for e in points):
            fields["point_ies"] = tuple(
                ies_table(e.params["ies"], e.params["ies_scale"]) if "ies" in e.params else None for e in points
            )
            fields["point_ies_frame"] = to_device(
                [e.params.get("ies_frame", np.eye(3)) for e in points], jnp.float32
            )
            # Flux over that of an isotropic 1 cd source (4 pi lm), for light selection.
            fields["point_flux_factor"] = to_device(
                [e.params["ies_flux_lm"] / (4 * np.pi) if "ies" in e.params else 1.0 for e in points], jnp.float32
            )
    if by_kind["spot"]:
        spots = by_kind["spot"]
        inner = np.radians([e.params["inner_angle"] for e in spots])
        outer = np.radians([e.params["outer_angle"] for e in spots])
        f32 = jnp.float32
        fields["spot_position"] = to_device([e.params["position"] for e in spots], f32)
        fields["spot_direction"] = to_device([e.params["direction"] for e in spots], f32)
        fields["spot_intensity"] = to_device([e.params["intensity"] for e in spots], f32)
        fields["spot_cos_inner"] = to_device(np.cos(inner), f32)
        fields["spot_cos_outer"] = to_device(np.cos(outer), f32)
        fields["spot_inner"] = to_device(inner, f32)
        fields["spot_outer"] = to_device(outer, f32)
        fields["spot_falloff"] = to_device([FALLOFF_CODES[e.params["falloff"]] for e in spots], jnp.int32)
        if any("ies" in e.params for e in spots):
            # Selection's power integrates the table itself (jaxrt.lights.spot.spot_power).
            fields["spot_ies"] = tuple(
                ies_table(e.params["ies"], e.params["ies_scale"]) if "ies" in e.params else None for e in spots
            )
            fields["spot_ies_frame"] = to_device([e.params.get("ies_frame", np.eye(3)) for e in spots], f32)
    if by_kind["projector"]:
        fields["projectors"] = tuple(
            projector(e.params["position"], e.params["direction"], e.params["up"], e.params["intensity"],
                      e.params["image"], e.params["fov"], e.params["fov_y"])
            for e in by_kind["projector"]
        )
    if by_kind["directional"]:
        d = np.asarray([e.params["direction"] for e in by_kind["directional"]], float)
        fields["directional_direction"] = to_device(d / np.linalg.norm(d, axis=-1, keepdims=True), jnp.float32)
        fields["directional_irradiance"] = to_device(
            [e.params["irradiance"] for e in by_kind["directional"]], jnp.float32
        )
    if by_kind["constant"]:
        fields["constant_radiance"] = to_device(
            np.sum([np.broadcast_to(e.params["radiance"], (3,)) for e in by_kind["constant"]], axis=0), jnp.float32
        )
    if by_kind["envmap"]:
        e = by_kind["envmap"][0].params
        compensation = environment_compensation(desc)
        try:
            fields["envmap"] = environment_map(
                e["image"], convention=e["convention"], to_world=e["to_world"], scale=e["scale"],
                compensation=compensation,
            )
        except ValueError as err:
            if not compensation:
                raise
            raise SceneError(f"{err}; lower env_compensation or use env_sampling: importance",
                             file=desc.file or None, key="integrator.env_compensation") from None
    if by_kind["skybox"]:
        e = by_kind["skybox"][0].params
        fields["skybox"] = cube_map(e["faces"], scale=e["scale"])
    strategy = environment_strategy(desc)
    if strategy in ("tessellated", "tessellated_average"):
        fields["sky_sampler"] = tessellated_sky_sampler(fields.get("envmap") or fields["skybox"])
    for k in ("point", "spot", "projector", "directional", "constant", "envmap", "skybox"):
        if by_kind[k]:
            counts[k] = len(by_kind[k])
    ordered = tuple((k, counts[k]) for k in EMITTER_KINDS if k in counts)
    return Emitters(**fields), ordered
