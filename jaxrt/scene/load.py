"""Load a YAML scene file (or an already-parsed dict) into a :class:`SceneDescription`.

The format is documented in ``docs/scene-format.md``.  Validation is strict: every
problem raises :class:`~jaxrt.errors.SceneError` with the scene file and the key path
of the offending value (``shapes[2].transform[1].rotate.angle``), saying what was
expected and what was found.  Recoverable mesh problems (degenerate triangles, broken
vertex normals) are dropped with a :func:`warnings.warn` naming the file and count.

This module holds the entry point and the section parsers (camera, film, integrator,
shapes, emitters, overrides); the typed value readers and the YAML parser are in
:mod:`jaxrt.scene.fields`, the ``transform`` syntax in :mod:`jaxrt.scene.transform_ops`
and the ``materials`` section in :mod:`jaxrt.scene.material_params`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jaxrt.bvh.disks import disk_frames
from jaxrt.errors import JaxrtInputError, SceneError
from jaxrt.scene import shapes as sh
from jaxrt.scene.description import (
    CameraDesc,
    EmitterDesc,
    FilmDesc,
    IntegratorDesc,
    MaterialDesc,
    MeshDesc,
    SceneDescription,
    TextureDesc,
)
from jaxrt.scene.fields import (
    _bool,
    _choice,
    _Ctx,
    _describe,
    _int,
    _join,
    _list,
    _mapping,
    _number,
    _parse_yaml,
    _path,
    _rgb,
    _suggest,
    _vec3,
)
from jaxrt.scene.material_params import (
    CONDUCTORS,
    IOR_NAMES,
    MATERIAL_KEYS,  # noqa: F401 (defined here before the split)
    _material,
    _materials,
)
from jaxrt.scene.transform_ops import (
    TRANSFORM_OPS,  # noqa: F401 (defined here before the split)
    _shape_transform,
    _transform,
    _transform_op,
)
from jaxrt.vocabulary import (
    ENV_SAMPLING_MODES,
    ENVIRONMENT_KINDS,
    INTEGRATOR_KINDS,
    MIS_MODES,
    RR_MODES,
    SELECTION_MODES,
)

__all__ = ["load_description", "CONDUCTORS", "IOR_NAMES"]

TOP_KEYS = ("camera", "film", "integrator", "materials", "shapes", "emitters")
CAMERA_KEYS = ("type", "fov", "fov_axis", "near_clip", "far_clip", "transform", "look_at")
THINLENS_KEYS = ("aperture_radius", "focus_distance", "aperture")
SHAPE_KEYS = ("type", "name", "material", "transform", "flip_normals", "flip_tex_coords", "emitter")
SHAPE_EXTRA_KEYS = {
    "mesh": ("file", "normals"),
    "rectangle": (),
    "cube": (),
    "sphere": ("center", "radius", "subdivisions", "analytic"),
    "disk": ("segments", "analytic"),
}
EMITTER_KEYS = {
    "point": ("type", "position", "intensity", "ies", "direction", "ies_rotation", "ies_flux"),
    "spot": ("type", "position", "direction", "intensity", "inner_angle", "outer_angle", "falloff"),
    "projector": ("type", "position", "direction", "up", "intensity", "image", "fov", "fov_y", "encoding", "gamma"),
    "directional": ("type", "direction", "irradiance"),
    "constant": ("type", "radiance"),
    "envmap": ("type", "file", "scale", "convention", "transform", "rgbe_decode"),
    "skybox": ("type", "folder", "scale", "flip_sides"),
}
# How NEE samples the environment: `auto` is importance sampling for an envmap, the
# tessellated sky for a skybox and uniform directions for a constant environment.
MAX_SPHERE_SUBDIVISIONS = 8
MIN_DISK_SEGMENTS = 8
MAX_DISK_SEGMENTS = 1 << 16
SPOT_FALLOFFS = ("smoothstep", "mitsuba")
# A mesh file's vertex normals: `file` keeps what the file stores (none if it has
# none); `smooth` computes angle-weighted ones where the file has none (Mitsuba 3's
# behaviour); `flat` ignores them (Mitsuba's face_normals).
MESH_NORMALS = ("file", "smooth", "flat")


# --------------------------------------------------------------------------------------
# camera, film, integrator


def _camera(ctx: _Ctx, v: Any) -> CameraDesc:
    key = "camera"
    if not isinstance(v, Mapping):
        raise ctx.error(key, f"expected a mapping, got {_describe(v)}")
    kind = _choice(ctx, v.get("type", "pinhole"), "camera.type", ("pinhole", "thinlens"))
    allowed = CAMERA_KEYS + (THINLENS_KEYS if kind == "thinlens" else ())
    hint = "" if kind == "thinlens" else f" ({', '.join(THINLENS_KEYS)} need type: thinlens)"
    required = ("aperture_radius", "focus_distance") if kind == "thinlens" else ()
    v = _mapping(ctx, v, key, allowed, required, hint)
    if "transform" in v and "look_at" in v:
        raise ctx.error(
            "camera.look_at", "give either camera.transform or camera.look_at, not both"
        )
    if "look_at" in v:
        world_from_camera = _transform_op(ctx, "look_at", v["look_at"], "camera.look_at")
    elif "transform" in v:
        world_from_camera = _transform(ctx, v["transform"], "camera.transform")
    else:
        world_from_camera = np.eye(4)
    r = world_from_camera[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        which = "camera.look_at" if "look_at" in v else "camera.transform"
        raise ctx.error(
            which,
            "the camera transform must be rigid (rotations and translations only: "
            "no scale, shear or mirror)",
        )
    fields: dict[str, Any] = dict(
        kind=kind,
        world_from_camera=world_from_camera,
        fov=_number(
            ctx, v.get("fov", 40.0), "camera.fov", lo=0.0, lo_open=True, hi=180.0, hi_open=True
        ),
        fov_axis=_choice(ctx, v.get("fov_axis", "x"), "camera.fov_axis", ("x", "y")),
        near_clip=_number(ctx, v.get("near_clip", 1e-4), "camera.near_clip", lo=0.0, lo_open=True),
    )
    fields["far_clip"] = _number(
        ctx, v.get("far_clip", math.inf), "camera.far_clip", lo=fields["near_clip"], lo_open=True, allow_inf=True
    )
    if kind == "thinlens":
        fields["aperture_radius"] = _number(
            ctx, v["aperture_radius"], "camera.aperture_radius", lo=0.0, lo_open=True
        )
        fields["focus_distance"] = _number(
            ctx, v["focus_distance"], "camera.focus_distance", lo=0.0, lo_open=True
        )
        ap = v.get("aperture", {"type": "disc"})
        ap_kind = _choice(
            ctx,
            ap.get("type") if isinstance(ap, Mapping) else ap,
            "camera.aperture.type",
            ("disc", "ngon"),
        )
        if ap_kind == "disc":
            _mapping(ctx, ap, "camera.aperture", ("type",))
        else:
            ap = _mapping(ctx, ap, "camera.aperture", ("type", "blades", "rotation"))
            fields["blades"] = _int(ctx, ap.get("blades", 6), "camera.aperture.blades", lo=3)
            fields["aperture_rotation"] = _number(
                ctx, ap.get("rotation", 0.0), "camera.aperture.rotation"
            )
        fields["aperture"] = ap_kind
    return CameraDesc(**fields)


def _film(ctx: _Ctx, v: Any) -> FilmDesc:
    v = _mapping(ctx, v, "film", ("width", "height", "spp", "filter", "filter_stddev", "filter_method"))
    filt = _choice(ctx, v.get("filter", "box"), "film.filter", ("box", "gaussian"))
    if "filter_stddev" in v and filt != "gaussian":
        raise ctx.error("film.filter_stddev", "only film.filter: gaussian takes a standard deviation")
    return FilmDesc(
        width=_int(ctx, v.get("width", 256), "film.width", lo=1),
        height=_int(ctx, v.get("height", 256), "film.height", lo=1),
        spp=_int(ctx, v.get("spp", 16), "film.spp", lo=1),
        filter=filt,
        filter_stddev=_number(ctx, v.get("filter_stddev", 0.5), "film.filter_stddev", lo=0.0, lo_open=True),
        # With the box filter both methods are the same estimator (accepted, no effect).
        filter_method=_choice(ctx, v.get("filter_method", "importance"), "film.filter_method", ("importance", "splat")),
    )


def _integrator(ctx: _Ctx, v: Any) -> IntegratorDesc:
    if not isinstance(v, Mapping):
        raise ctx.error("integrator", f"expected a mapping, got {_describe(v)}")
    kind = _choice(ctx, v.get("type", "ao"), "integrator.type", INTEGRATOR_KINDS)
    if kind == "ao":
        v = _mapping(ctx, v, "integrator", ("type", "distance"))
        distance = _number(
            ctx,
            v.get("distance", math.inf),
            "integrator.distance",
            lo=0.0,
            lo_open=True,
            allow_inf=True,
        )
        return IntegratorDesc("ao", {"distance": distance})
    if kind == "path":
        v = _mapping(
            ctx,
            v,
            "integrator",
            ("type", "max_depth", "mis", "mis_beta", "rr", "rr_p", "rr_depth", "light_selection", "env_sampling"),
        )
        return IntegratorDesc(
            "path",
            {
                "max_depth": _int(ctx, v.get("max_depth", 8), "integrator.max_depth", lo=1, hi=1024),
                "mis": _choice(ctx, v.get("mis", "power"), "integrator.mis", MIS_MODES),
                "mis_beta": _number(ctx, v.get("mis_beta", 2.0), "integrator.mis_beta", lo=0.0, lo_open=True),
                "rr": _choice(ctx, v.get("rr", "mitsuba"), "integrator.rr", RR_MODES),
                "rr_p": _number(ctx, v.get("rr_p", 0.5), "integrator.rr_p", lo=0.0, lo_open=True, hi=1.0),
                "rr_depth": _int(ctx, v.get("rr_depth", 5), "integrator.rr_depth", lo=1),
                "light_selection": _choice(
                    ctx, v.get("light_selection", "power"), "integrator.light_selection", SELECTION_MODES
                ),
                "env_sampling": _choice(
                    ctx, v.get("env_sampling", "auto"), "integrator.env_sampling", ENV_SAMPLING_MODES
                ),
            },
        )
    _mapping(ctx, v, "integrator", ("type",))
    return IntegratorDesc("normals", {})


# --------------------------------------------------------------------------------------
# shapes and emitters


def _object_mesh(ctx: _Ctx, kind: str, v: Mapping, key: str, analytic: bool = False) -> tuple[sh.MeshArrays, str]:
    if kind == "rectangle":
        return sh.rectangle(), ""
    if kind == "cube":
        return sh.cube(), ""
    if kind == "sphere":
        center = _vec3(ctx, v.get("center", [0.0, 0.0, 0.0]), _join(key, "center"))
        radius = _number(ctx, v.get("radius", 1.0), _join(key, "radius"), lo=0.0, lo_open=True)
        if analytic:
            if "subdivisions" in v:
                raise ctx.error(_join(key, "subdivisions"), "an analytic sphere has no subdivisions; drop one of the two keys")
            # Rendered as the true sphere; the coarse icosphere only carries the
            # transform, so that its vertices give the world-space centre, radius and
            # orientation (and show a non-uniform scale).
            return sh.sphere(center, radius, 1), ""
        subdivisions = _int(
            ctx,
            v.get("subdivisions", 4),
            _join(key, "subdivisions"),
            lo=0,
            hi=MAX_SPHERE_SUBDIVISIONS,
        )
        return sh.sphere(center, radius, subdivisions), ""
    if kind == "disk":
        if analytic:
            if "segments" in v:
                raise ctx.error(_join(key, "segments"), "an analytic disk has no segments; drop one of the two keys")
            # Rendered as the true disk (its transform is kept); the coarse fan only
            # carries the placement, like an analytic sphere's icosphere.
            return sh.disk(MIN_DISK_SEGMENTS), ""
        segments = _int(
            ctx, v.get("segments", 256), _join(key, "segments"), lo=MIN_DISK_SEGMENTS, hi=MAX_DISK_SEGMENTS
        )
        return sh.disk(segments), ""
    path = _path(ctx, v["file"], _join(key, "file"))
    if path not in ctx.meshes:
        try:
            ctx.meshes[path] = sh.read_mesh_file(path)
        except sh.MeshFileError as e:
            raise ctx.error(_join(key, "file"), str(e)) from e
    return ctx.meshes[path], str(path)


def _shape(ctx: _Ctx, v: Any, key: str, materials: dict[str, MaterialDesc]) -> MeshDesc:
    if not isinstance(v, Mapping):
        raise ctx.error(key, f"expected a shape mapping with a type, got {_describe(v)}")
    if "type" not in v:
        raise ctx.error(
            _join(key, "type"),
            f"missing required key 'type' (one of {', '.join(SHAPE_EXTRA_KEYS)})",
        )
    kind = _choice(ctx, v["type"], _join(key, "type"), tuple(SHAPE_EXTRA_KEYS))
    required = ("type", "material") + (("file",) if kind == "mesh" else ())
    v = _mapping(ctx, v, key, SHAPE_KEYS + SHAPE_EXTRA_KEYS[kind], required)
    name = key
    if "name" in v:
        if not isinstance(v["name"], str) or not v["name"]:
            raise ctx.error(
                _join(key, "name"), f"expected a non-empty string, got {_describe(v['name'])}"
            )
        name = v["name"]

    mat = v["material"]
    mat_key = _join(key, "material")
    if isinstance(mat, Mapping):
        material = _material(ctx, mat_key, mat, mat_key)
        materials[mat_key] = material
    elif isinstance(mat, str):
        if mat not in materials:
            defined = ", ".join(n for n in materials if "." not in n) or "(none)"
            raise ctx.error(
                mat_key,
                f"unknown material '{mat}'{_suggest(mat, list(materials))}; "
                f"defined materials: {defined}",
            )
        material = materials[mat]
    else:
        raise ctx.error(
            mat_key, f"expected a material name or an inline material mapping, got {_describe(mat)}"
        )

    world_from_object = _shape_transform(ctx, v.get("transform", []), _join(key, "transform"))
    flip = _bool(ctx, v.get("flip_normals", False), _join(key, "flip_normals"))
    emitter = None
    if "emitter" in v:
        e_key = _join(key, "emitter")
        e = v["emitter"]
        if isinstance(e, Mapping) and e.get("type") in EMITTER_KEYS:
            raise ctx.error(
                _join(e_key, "type"),
                f"only area emitters attach to shapes; put a "
                f"{e['type']} emitter in the top-level emitters list",
            )
        e = _mapping(ctx, e, e_key, ("type", "radiance", "two_sided"), ("type", "radiance"))
        _choice(ctx, e["type"], _join(e_key, "type"), ("area",))
        emitter = EmitterDesc(
            kind="area",
            params={"radiance": _rgb(ctx, e["radiance"], _join(e_key, "radiance"))},
            two_sided=_bool(ctx, e.get("two_sided", False), _join(e_key, "two_sided")),
            key=e_key,
        )

    analytic = kind in ("sphere", "disk") and _bool(ctx, v.get("analytic", False), _join(key, "analytic"))
    mesh, source = _object_mesh(ctx, kind, v, key, analytic)
    where = _join(key, "file") if kind == "mesh" else key
    label = source or f"{kind} {key}"
    try:
        mesh, report = sh.clean_mesh(mesh, label)
    except sh.MeshFileError as err:
        raise ctx.error(where, str(err)) from err
    prefix = f"{ctx.file}: {where}" if ctx.file else where
    if report.degenerate_triangles:
        warnings.warn(
            f"{prefix}: dropped {report.degenerate_triangles} degenerate (zero-area) "
            f"triangle(s) from {label}",
            stacklevel=4,
        )
    for attribute, why in (("vertex normals", report.dropped_normals), ("UVs", report.dropped_uvs)):
        if why:
            warnings.warn(f"{prefix}: ignoring the {attribute} of {label}: {why}", stacklevel=4)
    if kind == "mesh":
        normals = _choice(ctx, v.get("normals", "file"), _join(key, "normals"), MESH_NORMALS)
        if normals == "flat":
            mesh = dataclasses.replace(mesh, normals=None)
        elif normals == "smooth" and mesh.normals is None:
            mesh = dataclasses.replace(mesh, normals=sh.smooth_vertex_normals(mesh.vertices, mesh.faces))
    flip_tex = _bool(ctx, v.get("flip_tex_coords", False), _join(key, "flip_tex_coords"))
    if flip_tex and mesh.uvs is not None:
        mesh = dataclasses.replace(mesh, uvs=np.stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]], axis=1))
    mesh = sh.transform_mesh(mesh, world_from_object)
    if flip:
        mesh = sh.flip_mesh(mesh)
    textured = any(isinstance(p, TextureDesc) for p in material.params.values())
    if textured and mesh.uvs is None:
        raise ctx.error(
            mat_key, f"material '{material.name}' uses a texture but {label} has no UVs"
        )
    bounding = _bounding_sphere(mesh.vertices) if kind == "sphere" else None
    inward = False
    disk = None
    if analytic and kind == "disk":
        center, axes, to_local = disk_frames(world_from_object, flip)
        disk = (center, axes, to_local, flip_tex)
    elif analytic:
        if bounding is None:
            raise ctx.error(
                _join(key, "transform"), "an analytic sphere's transform may only scale uniformly (this one makes an ellipsoid)"
            )
        # Which way the (possibly flipped or mirrored) surface faces: that of the
        # icosphere's first triangle relative to the centre.
        tri = mesh.vertices[mesh.faces[0]]
        winding = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        inward = bool(np.dot(winding, tri.mean(axis=0) - np.asarray(bounding[0])) < 0)
    return MeshDesc(
        sphere=bounding,
        analytic=analytic,
        disk=disk,
        inward=inward,
        name=name,
        vertices=mesh.vertices,
        faces=mesh.faces,
        normals=mesh.normals,
        uvs=None if mesh.uvs is None else mesh.uvs.copy(),  # the file cache keeps its own
        material=material.name,
        emitter=emitter,
        source=source,
        key=key,
    )


def _bounding_sphere(vertices: np.ndarray):
    """The sphere an icosphere's world-space vertices lie on, or None when its
    transform (a non-uniform scale) made it an ellipsoid.  Icosphere vertices come
    in antipodal pairs, so their mean is the centre."""
    center = vertices.mean(axis=0)
    distance = np.linalg.norm(vertices - center, axis=1)
    radius = float(distance.max())
    if not radius > 0 or float(distance.min()) < radius * (1 - 1e-6):
        return None
    return (tuple(float(c) for c in center), radius)


def _emitter(ctx: _Ctx, v: Any, key: str) -> EmitterDesc:
    if not isinstance(v, Mapping):
        raise ctx.error(key, f"expected an emitter mapping with a type, got {_describe(v)}")
    if v.get("type") == "area":
        raise ctx.error(
            _join(key, "type"),
            "area emitters attach to shapes: give the shape an "
            "'emitter: {type: area, radiance: ...}' key",
        )
    if "type" not in v:
        raise ctx.error(
            _join(key, "type"), f"missing required key 'type' (one of {', '.join(EMITTER_KEYS)})"
        )
    kind = _choice(ctx, v["type"], _join(key, "type"), tuple(EMITTER_KEYS))
    optional = ("falloff", "scale", "convention", "transform", "flip_sides", "ies", "ies_rotation", "ies_flux", "rgbe_decode")
    optional += ("up", "intensity", "fov_y", "encoding", "gamma") if kind == "projector" else ()
    if kind == "point":
        optional += ("direction",)
    v = _mapping(ctx, v, key, EMITTER_KEYS[kind], tuple(x for x in EMITTER_KEYS[kind] if x not in optional))
    k = lambda sub: _join(key, sub)  # noqa: E731
    if kind == "point":
        params = {
            "position": _vec3(ctx, v["position"], k("position")),
            "intensity": _rgb(ctx, v["intensity"], k("intensity")),
        }
        if "ies" in v:
            params.update(_ies_params(ctx, v, key))
        else:
            for extra in ("direction", "ies_rotation", "ies_flux"):
                if extra in v:
                    raise ctx.error(k(extra), "only a point light with an 'ies' profile takes this key")
    elif kind == "spot":
        d = _vec3(ctx, v["direction"], k("direction"), nonzero=True)
        outer = _number(ctx, v["outer_angle"], k("outer_angle"), lo=0.0, lo_open=True, hi=180.0)
        inner = _number(ctx, v["inner_angle"], k("inner_angle"), lo=0.0, hi=outer)
        params = {
            "position": _vec3(ctx, v["position"], k("position")),
            "direction": d / np.linalg.norm(d),
            "intensity": _rgb(ctx, v["intensity"], k("intensity")),
            "inner_angle": inner,
            "outer_angle": outer,
            "falloff": _choice(ctx, v.get("falloff", "smoothstep"), k("falloff"), SPOT_FALLOFFS),
        }
    elif kind == "directional":
        d = _vec3(ctx, v["direction"], k("direction"), nonzero=True)
        params = {
            "direction": d / np.linalg.norm(d),
            "irradiance": _rgb(ctx, v["irradiance"], k("irradiance")),
        }
    elif kind == "projector":
        d = _vec3(ctx, v["direction"], k("direction"), nonzero=True)
        up = _vec3(ctx, v.get("up", [0.0, 1.0, 0.0]), k("up"), nonzero=True)
        if np.linalg.norm(np.cross(d, up)) < 1e-6 * np.linalg.norm(d) * np.linalg.norm(up):
            raise ctx.error(k("up"), "expected a vector not parallel to direction")
        params = {
            "position": _vec3(ctx, v["position"], k("position")),
            "direction": d / np.linalg.norm(d),
            "up": up,
            "intensity": _rgb(ctx, v.get("intensity", 1.0), k("intensity")),
            "fov": _number(ctx, v["fov"], k("fov"), lo=0.0, lo_open=True, hi=179.0),
            "fov_y": _number(ctx, v["fov_y"], k("fov_y"), lo=0.0, lo_open=True, hi=179.0) if "fov_y" in v else None,
        }
        encoding = _choice(ctx, v.get("encoding", "srgb"), k("encoding"), ("srgb", "gamma", "linear"))
        gamma = _number(ctx, v.get("gamma", 2.2), k("gamma"), lo=0.0, lo_open=True)
        path = _path(ctx, v["image"], k("image"))
        params["file"] = str(path)
        params["image"] = _read_slide(ctx, path, k("image"), encoding, gamma)
    elif kind == "envmap":
        from jaxrt.lights.envmap import CONVENTIONS

        path = _path(ctx, v["file"], k("file"))
        world_from_map = _shape_transform(ctx, v.get("transform", []), k("transform"))
        rotation = world_from_map[:3, :3]
        if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0 or np.any(world_from_map[:3, 3] != 0):
            raise ctx.error(k("transform"), "expected rotations only (an environment is infinitely far: no scale, mirror or translation)")
        params = {
            "image": _read_environment_image(
                ctx, path, k("file"),
                _choice(ctx, v.get("rgbe_decode", "radiance"), k("rgbe_decode"), ("radiance", "mitsuba")),
            ),
            "file": str(path),
            "scale": _rgb(ctx, v.get("scale", 1.0), k("scale")),
            "convention": _choice(ctx, v.get("convention", "mitsuba"), k("convention"), CONVENTIONS),
            "to_world": rotation,
        }
    elif kind == "skybox":
        from jaxrt.lights.cubemap import load_cube_map

        folder = _path(ctx, v["folder"], k("folder"))
        flip = _bool(ctx, v.get("flip_sides", False), k("flip_sides"))
        try:
            faces = np.asarray(load_cube_map(folder, flip_sides=flip).faces)
        except (JaxrtInputError, OSError, ValueError) as err:
            raise ctx.error(k("folder"), f"cannot read the cube map faces posx..negz.jpg: {err}") from err
        params = {"faces": faces, "folder": str(folder), "scale": _rgb(ctx, v.get("scale", 1.0), k("scale"))}
    else:
        params = {"radiance": _rgb(ctx, v["radiance"], k("radiance"))}
    return EmitterDesc(kind=kind, params=params, key=key)


def _ies_params(ctx: _Ctx, v: Mapping, key: str) -> dict:
    """An IES profile on a point light: the parsed profile, its frame (rows x, y, z
    of light space in world coordinates: z = `direction`, the profile's nadir; C = 0
    along x, turned by `ies_rotation` degrees about z) and its scale."""
    from jaxrt.lights.ies import ies_flux, normalize_to_flux, parse_ies

    k = lambda sub: _join(key, sub)  # noqa: E731
    path = _path(ctx, v["ies"], k("ies"))
    try:
        profile = parse_ies(path)
    except JaxrtInputError as err:
        raise ctx.error(k("ies"), str(err)) from err
    z = _vec3(ctx, v.get("direction", [0.0, -1.0, 0.0]), k("direction"), nonzero=True)
    z = z / np.linalg.norm(z)
    # C = 0 along the world axis least aligned with the nadir, projected.
    ref = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = ref - np.dot(ref, z) * z
    x /= np.linalg.norm(x)
    angle = math.radians(_number(ctx, v.get("ies_rotation", 0.0), k("ies_rotation")))
    y = np.cross(z, x)
    x, y = math.cos(angle) * x + math.sin(angle) * y, -math.sin(angle) * x + math.cos(angle) * y
    scale = 1.0
    if "ies_flux" in v:
        scale = normalize_to_flux(profile, _number(ctx, v["ies_flux"], k("ies_flux"), lo=0.0, lo_open=True))
    return {"ies": profile, "ies_frame": np.stack([x, y, z]), "ies_scale": scale, "ies_flux_lm": ies_flux(profile) * scale}


def _read_slide(ctx: _Ctx, path, key: str, encoding: str, gamma: float) -> np.ndarray:
    """A projector's slide as linear RGB: LDR files decoded by `encoding` (sRGB, a
    power `gamma`, or linear values / 255), .hdr / .exr as stored."""
    from jaxrt.image_io import read_image

    try:
        return np.asarray(read_image(path, transfer=encoding, gamma=gamma), np.float32)
    except JaxrtInputError as err:
        raise ctx.error(key, f"cannot read the slide: {err}") from err


def _read_environment_image(ctx: _Ctx, path, key: str, rgbe_decode: str = "radiance") -> np.ndarray:
    """The map's pixels; a .hdr's mantissas are decoded at their bin centre as
    Radiance does (`rgbe_decode: radiance`) or without the + 1/2 as Mitsuba 3,
    pbrt-v4 and stb_image do (`mitsuba`, 0.2-0.4 % darker)."""
    from jaxrt.image_io import read_image
    from jaxrt.image_io.rgbe import read_hdr

    if path.suffix.lower() not in (".hdr", ".exr"):
        raise ctx.error(key, f"expected an equirectangular .hdr or .exr file, got {path.name}")
    try:
        if path.suffix.lower() == ".hdr":
            image = np.asarray(read_hdr(path, bin_centre=rgbe_decode == "radiance"), np.float32)
        else:
            image = np.asarray(read_image(path), np.float32)
    except JaxrtInputError as err:  # the readers name the file
        raise ctx.error(key, str(err)) from err
    if image.shape[1] != 2 * image.shape[0]:
        raise ctx.error(key, f"expected a 2:1 latitude-longitude image, got {image.shape[1]}x{image.shape[0]} pixels")
    if not np.all(np.isfinite(image)) or np.any(image < 0):
        raise ctx.error(key, "the environment image has negative, NaN or infinite pixels")
    return image


# --------------------------------------------------------------------------------------
# overrides and entry point

_KEY_PATH = re.compile(r"[^.\[\]]+(\[\d+\])*(\.[^.\[\]]+(\[\d+\])*)*")
_KEY_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def _apply_override(ctx: _Ctx, raw: dict, path: str, value: Any) -> None:
    if not _KEY_PATH.fullmatch(path):
        raise ctx.error(path, "override keys must look like 'film.spp' or 'shapes[2].material'")
    tokens = [name if name else int(index) for name, index in _KEY_TOKEN.findall(path)]
    node: Any = raw
    for i, tok in enumerate(tokens):
        if isinstance(tok, int):
            if not isinstance(node, list) or tok >= len(node):
                raise ctx.error(
                    path, f"override path does not exist in the scene (no list item [{tok}])"
                )
        elif not isinstance(node, dict):
            raise ctx.error(
                path, f"override path does not exist in the scene ('{tok}' is not inside a mapping)"
            )
        if i == len(tokens) - 1:
            node[tok] = value
        else:
            if isinstance(tok, str) and tok not in node:
                node[tok] = {}
            node = node[tok]


def load_description(
    path_or_dict: str | Path | Mapping,
    *,
    base_dir: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> SceneDescription:
    """Load and validate a scene.

    **Arguments:**

    - `path_or_dict`: a YAML scene file, or an already-parsed mapping with the same
      structure (for tests and programmatic scenes).
    - `base_dir`: folder that relative paths (meshes, textures) resolve against;
      defaults to the scene file's folder, or the current directory for a mapping.
    - `overrides`: ``{"film.spp": 64, "shapes[2].material": "gold", ...}``: values set
      at dotted key paths before validation (missing mappings are created; list items
      must exist). Values are validated like file content.

    **Returns:** a :class:`SceneDescription` with world-space geometry.

    **Raises:** :class:`SceneError` (file + key path) for any invalid input.
    """
    if isinstance(path_or_dict, Mapping):
        file, abs_file = None, ""
        raw = copy.deepcopy(dict(path_or_dict))
        base = Path(base_dir) if base_dir is not None else Path.cwd()
    else:
        path = Path(path_or_dict)
        if path.suffix.lower() == ".xml":
            return _load_mitsuba(path, base_dir, overrides)
        file, abs_file = str(path), str(path.resolve())
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError as e:
            raise SceneError("scene file does not exist", file=file) from e
        except (OSError, UnicodeDecodeError) as e:
            raise SceneError(
                f"cannot read scene file: {' '.join(str(e).split())}", file=file
            ) from e
        raw = _parse_yaml(text, file)
        base = Path(base_dir) if base_dir is not None else path.resolve().parent
    ctx = _Ctx(file, base.resolve())
    return _load_mapping(ctx, raw, abs_file, overrides)


def _load_mitsuba(path: Path, base_dir, overrides) -> SceneDescription:
    """A Mitsuba 3 XML scene: converted to a mapping, then validated like YAML.

    Override keys ``$name`` set the file's parameters; the others apply to the
    converted mapping.  Errors found after conversion are re-keyed to the XML line
    of the element they came from.
    """
    from jaxrt.scene.mitsuba_import import locate, mitsuba_to_mapping

    params = {k[1:]: v for k, v in (overrides or {}).items() if str(k).startswith("$")}
    rest = {k: v for k, v in (overrides or {}).items() if not str(k).startswith("$")}
    raw, lines = mitsuba_to_mapping(path, params)
    base = Path(base_dir) if base_dir is not None else path.resolve().parent
    ctx = _Ctx(str(path), base.resolve())
    try:
        return _load_mapping(ctx, raw, str(path.resolve()), rest)
    except SceneError as e:
        line = locate(lines, e.key)
        if line is None or e.file != str(path):
            raise
        raise SceneError(e.message, file=e.file, key=f"line {line} ({e.key})") from None


def _load_mapping(ctx: _Ctx, raw: Any, abs_file: str, overrides) -> SceneDescription:
    if not isinstance(raw, dict):
        raise ctx.error(
            "",
            f"the top level of a scene must be a mapping with keys {', '.join(TOP_KEYS)}, "
            f"got {_describe(raw)}",
        )
    for key, value in (overrides or {}).items():
        _apply_override(ctx, raw, str(key), value)
    raw = _mapping(ctx, raw, "", TOP_KEYS, ("camera", "shapes"))

    camera = _camera(ctx, raw["camera"])
    film = _film(ctx, raw.get("film", {}))
    integrator = _integrator(ctx, raw.get("integrator", {"type": "ao"}))
    materials = _materials(ctx, raw.get("materials", {}))
    shapes = _list(ctx, raw["shapes"], "shapes", "a list of shapes")
    if not shapes:
        raise ctx.error("shapes", "the scene has no shapes; expected at least one")
    meshes = tuple(_shape(ctx, s, f"shapes[{i}]", materials) for i, s in enumerate(shapes))
    names: dict[str, str] = {}
    for m in meshes:
        if m.name in names:
            raise ctx.error(
                _join(m.key, "name"), f"shape name '{m.name}' is already used by {names[m.name]}"
            )
        names[m.name] = m.key
    emitters = tuple(
        _emitter(ctx, e, f"emitters[{i}]")
        for i, e in enumerate(_list(ctx, raw.get("emitters", []), "emitters", "a list of emitters"))
    )
    environments = [e.key for e in emitters if e.kind in ENVIRONMENT_KINDS]
    if len(environments) > 1:
        raise ctx.error(
            environments[1],
            f"at most one environment emitter (constant, envmap or skybox) is allowed; {environments[0]} is one already",
        )
    return SceneDescription(
        file=abs_file,
        camera=camera,
        film=film,
        materials=materials,
        meshes=meshes,
        emitters=emitters,
        integrator=integrator,
    )
