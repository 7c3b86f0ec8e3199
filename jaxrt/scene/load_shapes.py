"""The ``shapes`` section of a YAML scene: meshes, rectangles, cubes, spheres and
disks, with their materials, transforms and area emitters (:mod:`jaxrt.scene.load`
is the entry point)."""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxrt.bvh.disks import disk_frames
from jaxrt.limits import FLOAT32_MAX
from jaxrt.scene import shapes as sh
from jaxrt.scene.description import EmitterDesc, MaterialDesc, MeshDesc, TextureDesc
from jaxrt.scene.fields import (
    _bool,
    _choice,
    _Ctx,
    _describe,
    _int,
    _join,
    _mapping,
    _number,
    _path,
    _rgb,
    _suggest,
    _vec3,
)
from jaxrt.scene.load_emitters import EMITTER_KEYS
from jaxrt.scene.material_params import _material
from jaxrt.scene.transform_ops import _shape_transform

SHAPE_KEYS = ("type", "name", "material", "transform", "flip_normals", "flip_tex_coords", "emitter")
SHAPE_EXTRA_KEYS = {
    "mesh": ("file", "normals"),
    "rectangle": (),
    "cube": (),
    "sphere": ("center", "radius", "subdivisions", "analytic"),
    "disk": ("segments", "analytic"),
}
MAX_SPHERE_SUBDIVISIONS = 8
MIN_DISK_SEGMENTS = 8
MAX_DISK_SEGMENTS = 1 << 16
# A mesh file's vertex normals: `file` keeps what the file stores (none if it has
# none); `smooth` computes angle-weighted ones where the file has none (Mitsuba 3's
# behaviour); `flat` ignores them (Mitsuba's face_normals).
MESH_NORMALS = ("file", "smooth", "flat")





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


def parse_shape(ctx: _Ctx, v: Any, key: str, materials: dict[str, MaterialDesc]) -> MeshDesc:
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
        if isinstance(e, Mapping) and isinstance(e.get("type"), str) and e["type"] in EMITTER_KEYS:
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
    with np.errstate(over="ignore", invalid="ignore"):  # refused just below
        mesh = sh.transform_mesh(mesh, world_from_object)
    if not np.all(np.abs(mesh.vertices) <= FLOAT32_MAX):
        raise ctx.error(
            _join(key, "transform") if "transform" in v else where,
            f"{label} reaches {np.max(np.abs(mesh.vertices)):g} in world space, past float32's "
            f"{FLOAT32_MAX:.4g}; expected world coordinates within float32's range",
        )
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
