"""Triangle geometry on the host: built-in shapes, mesh files, cleaning, transforms.

Every shape becomes a :class:`MeshArrays` in its own (object) space; the loader then
cleans it, applies the shape transform and stores it as a world-space
:class:`~jaxrt.scene.description.MeshDesc`.  Faces are counter-clockwise seen from the
front: the geometric normal ``cross(v1 - v0, v2 - v0)`` points to the front side.

Problems with a mesh file raise :class:`MeshFileError` (a ``ValueError``) with a
one-line message naming the file; the loader re-raises it as a
:class:`~jaxrt.errors.SceneError` located at the shape's key.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxrt import transform as tf

MESH_EXTENSIONS = (".obj", ".ply", ".glb", ".gltf")

# A triangle counts as degenerate (zero area) when |cross(e1, e2)| falls below this
# fraction of its longest squared edge, i.e. it is collinear to float64 round-off
# well before float32 (where the renderer works) could tell it from a sliver.
DEGENERATE_RELATIVE_AREA = 1e-12


class MeshFileError(ValueError):
    """A mesh file is missing, unreadable, unparsable or has invalid content."""


@dataclasses.dataclass(frozen=True)
class MeshArrays:
    """A triangle mesh in some space (float64 / int64 numpy arrays)."""

    vertices: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3), counter-clockwise seen from the front
    normals: np.ndarray | None = None  # (V, 3) unit vertex normals
    uvs: np.ndarray | None = None  # (V, 2), (0, 0) = bottom-left of a texture


# --------------------------------------------------------------------------------------
# built-in shapes


def rectangle() -> MeshArrays:
    """The square [-1, 1]^2 in the plane z = 0, normal +z, 2 triangles, UVs over [0, 1]^2."""
    vertices = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    uvs = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    return MeshArrays(vertices, faces, normals, uvs)


# (normal, u axis, v axis) per cube face with cross(u, v) == normal.
_CUBE_FACES = (
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((0, 1, 0), (0, 0, 1), (1, 0, 0)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (0, 1, 0), (1, 0, 0)),
)


def cube() -> MeshArrays:
    """The cube [-1, 1]^3: 24 vertices (4 per face, so normals and UVs are per face),
    12 triangles, outward normals, each face's UVs spanning [0, 1]^2."""
    corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    vertices, normals, faces = [], [], []
    for i, (n, u, v) in enumerate(_CUBE_FACES):
        n, u, v = (np.asarray(a, dtype=np.float64) for a in (n, u, v))
        vertices.append(n + corners[:, :1] * u + corners[:, 1:] * v)
        normals.append(np.tile(n, (4, 1)))
        faces.append(np.array([[0, 1, 2], [0, 2, 3]]) + 4 * i)
    uvs = np.tile((corners + 1.0) / 2.0, (6, 1))
    return MeshArrays(
        np.concatenate(vertices),
        np.concatenate(faces).astype(np.int64),
        np.concatenate(normals),
        uvs,
    )


def sphere(center=(0.0, 0.0, 0.0), radius: float = 1.0, subdivisions: int = 4) -> MeshArrays:
    """A tessellated icosphere: 20 * 4**subdivisions triangles, vertices exactly at
    `radius` from `center`, unit outward vertex normals, no UVs."""
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=int(subdivisions), radius=1.0)
    unit = np.asarray(ico.vertices, dtype=np.float64)
    unit = unit / np.linalg.norm(unit, axis=1, keepdims=True)
    vertices = np.asarray(center, dtype=np.float64) + float(radius) * unit
    return MeshArrays(vertices, np.asarray(ico.faces, dtype=np.int64), unit, None)


def disk(segments: int = 256) -> MeshArrays:
    """Mitsuba's unit disk (radius 1, plane z = 0, centre at the origin, normal +z) as
    a fan of `segments` triangles around its centre.

    The rim polygon's circumradius is ``sqrt(2 pi / (segments sin(2 pi / segments)))``
    (slightly above 1), so the polygon's area is exactly pi and an area light on it
    keeps the power of Mitsuba's analytic disk.  UVs are Mitsuba's polar ones, ``u =
    r`` (0 at the centre, 1 on the rim) and ``v = phi / (2 pi)``, interpolated
    linearly inside each triangle; the fan therefore has its own centre vertex per
    triangle (at the triangle's mid angle) and a seam at phi = 0, where the rim
    vertex is duplicated with v = 0 and v = 1.  Vertex normals are +z.
    """
    n = int(segments)
    if n < 3:
        raise ValueError(f"a disk needs at least 3 segments, got {n}")
    radius = float(np.sqrt(2 * np.pi / (n * np.sin(2 * np.pi / n))))
    phi = 2 * np.pi * np.arange(n + 1) / n
    rim = np.stack([radius * np.cos(phi), radius * np.sin(phi), np.zeros(n + 1)], axis=1)
    rim[n] = rim[0]  # the seam vertex repeats the first exactly, so the fan stays watertight
    centres = np.zeros((n, 3))
    vertices = np.concatenate([centres, rim])
    k = np.arange(n)
    faces = np.stack([k, n + k, n + k + 1], axis=1).astype(np.int64)
    uvs = np.concatenate(
        [np.stack([np.zeros(n), (k + 0.5) / n], axis=1), np.stack([np.ones(n + 1), np.arange(n + 1) / n], axis=1)]
    )
    normals = np.tile([0.0, 0.0, 1.0], (2 * n + 1, 1))
    return MeshArrays(vertices, faces, normals, uvs)


# --------------------------------------------------------------------------------------
# mesh files


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _obj_face_index_problem(path: Path) -> str | None:
    """The first face index of an OBJ file that names no vertex, as a message (trimesh
    reports an IndexError of 0-based indices, and maps index 0 to the last vertex)."""
    vertices, ahead = 0, []  # ahead: indices past the vertices read so far (checked at the end)
    with open(path, "rb") as f:
        for number, line in enumerate(f, 1):
            if line.startswith(b"v "):
                vertices += 1
            elif line.startswith(b"f "):
                for token in line.split()[1:]:
                    head = token.split(b"/", 1)[0]
                    try:
                        index = int(head)
                    except ValueError:
                        return f"line {number}: face index {head.decode(errors='replace')!r} is not an integer"
                    if index > vertices:
                        ahead.append((number, index))
                    elif index == 0 or index < -vertices:  # negative: counted back from here
                        return f"line {number}: face index {index} names no vertex (OBJ indices start at 1)" + (
                            f"; expected -{vertices}..-1 counting back" if index < 0 else ""
                        )
    for number, index in ahead:
        if index > vertices:
            return f"line {number}: face index {index} names no vertex; the file has {vertices}"
    return None


def read_mesh_file(path: str | Path) -> MeshArrays:
    """Read an OBJ / PLY / GLB / glTF file with trimesh, without merging vertices.

    A file holding several meshes (a glTF scene graph, an OBJ with several materials)
    is concatenated with each node's transform applied. Vertex normals are kept only
    if the file stores them (and every part has them); UVs likewise.

    **Raises:** :class:`MeshFileError` naming the file.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in MESH_EXTENSIONS:
        raise MeshFileError(
            f"mesh file {path} has unsupported extension '{path.suffix}'; "
            f"expected one of {', '.join(MESH_EXTENSIONS)}"
        )
    if not path.exists():
        raise MeshFileError(f"mesh file {path} does not exist")
    if not path.is_file():
        raise MeshFileError(f"mesh file {path} is not a regular file")
    try:
        with open(path, "rb") as f:
            f.read(1)
    except OSError as e:
        raise MeshFileError(f"mesh file {path} cannot be read: {_one_line(e)}") from e

    if ext == ".obj":
        problem = _obj_face_index_problem(path)
        if problem:
            raise MeshFileError(f"mesh file {path}: {problem}")

    import trimesh

    kwargs = {"process": False}
    if ext == ".obj":
        kwargs["skip_materials"] = True  # only geometry and UVs matter here
    try:
        scene = trimesh.load_scene(str(path), **kwargs)
    except Exception as e:  # trimesh raises many kinds; all mean "could not parse"
        raise MeshFileError(
            f"trimesh could not parse mesh file {path}: {type(e).__name__}: {_one_line(e)}"
        ) from e

    parts: list[MeshArrays] = []
    for node in scene.graph.nodes_geometry:
        world_from_node, geometry_name = scene.graph[node]
        geometry = scene.geometry[geometry_name]
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            continue
        # trimesh computes vertex normals lazily when asked; only ones read from the
        # file sit in its cache before anything touches `vertex_normals`.
        normals = geometry._cache["vertex_normals"] if "vertex_normals" in geometry._cache else None
        uv = getattr(geometry.visual, "uv", None)
        vertices = np.asarray(geometry.vertices, dtype=np.float64)
        if uv is not None and np.shape(uv) != (len(vertices), 2):
            uv = None
        part = MeshArrays(
            vertices.copy(),
            np.asarray(geometry.faces, dtype=np.int64).copy(),
            None if normals is None else np.asarray(normals, dtype=np.float64).copy(),
            None if uv is None else np.asarray(uv, dtype=np.float64).copy(),
        )
        world_from_node = np.asarray(world_from_node, dtype=np.float64)
        if not np.array_equal(world_from_node, np.eye(4)):
            if (
                not np.all(np.isfinite(world_from_node))
                or abs(np.linalg.det(world_from_node[:3, :3])) < 1e-300
            ):
                raise MeshFileError(
                    f"mesh file {path} has a singular or non-finite node transform at node '{node}'"
                )
            part = transform_mesh(part, world_from_node)
        parts.append(part)
    if not parts:
        raise MeshFileError(f"mesh file {path} contains no triangles")
    return concatenate(parts)


def concatenate(parts: list[MeshArrays]) -> MeshArrays:
    """Concatenate meshes; normals / UVs survive only if every part has them."""
    if len(parts) == 1:
        return parts[0]
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
    vertices = np.concatenate([p.vertices for p in parts])
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets, strict=True)])
    normals = (
        np.concatenate([p.normals for p in parts])
        if all(p.normals is not None for p in parts)
        else None
    )
    uvs = np.concatenate([p.uvs for p in parts]) if all(p.uvs is not None for p in parts) else None
    return MeshArrays(vertices, faces, normals, uvs)


# --------------------------------------------------------------------------------------
# cleaning and transforms


@dataclasses.dataclass(frozen=True)
class CleanReport:
    """What :func:`clean_mesh` dropped."""

    degenerate_triangles: int = 0
    dropped_normals: str = ""  # why vertex normals were dropped, "" if kept
    dropped_uvs: str = ""


def clean_mesh(mesh: MeshArrays, source: str) -> tuple[MeshArrays, CleanReport]:
    """Validate a mesh and drop degenerate triangles.

    Raises :class:`MeshFileError` (naming `source`) for out-of-range or negative
    indices, NaN / Inf vertex coordinates, or when no valid triangle is left.
    Degenerate triangles (a repeated index or zero area, see
    ``DEGENERATE_RELATIVE_AREA``) are dropped; non-finite or zero vertex normals and
    non-finite UVs drop that attribute. Both are reported, not warned, so the caller
    can name the scene key.
    """
    v, f = mesh.vertices, mesh.faces
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise MeshFileError(
            f"mesh {source} must have (V, 3) vertices and (F, 3) triangles, "
            f"got {v.shape} and {f.shape}"
        )
    if len(f) == 0:
        raise MeshFileError(f"mesh {source} contains no triangles")
    out_of_range = np.any((f < 0) | (f >= len(v)), axis=1)
    if out_of_range.any():
        raise MeshFileError(
            f"mesh {source} has {int(out_of_range.sum())} triangle(s) with vertex indices "
            f"out of range [0, {len(v)})"
        )
    bad_vertices = ~np.all(np.isfinite(v), axis=1)
    if bad_vertices.any():
        raise MeshFileError(
            f"mesh {source} has {int(bad_vertices.sum())} vertex(es) with NaN or Inf coordinates"
        )

    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
    longest = np.max(
        np.stack([np.sum((p1 - p0) ** 2, 1), np.sum((p2 - p1) ** 2, 1), np.sum((p0 - p2) ** 2, 1)]),
        axis=0,
    )
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
    degenerate = repeated | (cross <= DEGENERATE_RELATIVE_AREA * longest)
    kept = f[~degenerate]
    if len(kept) == 0:
        raise MeshFileError(
            f"mesh {source} has no valid triangle: all {len(f)} are degenerate (zero area)"
        )

    normals, why_normals = mesh.normals, ""
    if normals is not None:
        length = np.linalg.norm(normals, axis=1)
        if not np.all(np.isfinite(normals)):
            normals, why_normals = None, "some vertex normals are NaN or Inf"
        elif np.any(length < 1e-12):
            normals, why_normals = None, "some vertex normals have zero length"
        else:
            normals = normals / length[:, None]
    uvs, why_uvs = mesh.uvs, ""
    if uvs is not None and not np.all(np.isfinite(uvs)):
        uvs, why_uvs = None, "some UVs are NaN or Inf"
    report = CleanReport(int(degenerate.sum()), why_normals, why_uvs)
    return MeshArrays(v, kept, normals, uvs), report


def smooth_vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit vertex normals: the face normals around each vertex weighted by the
    face's angle at that vertex (Thuermer and Wuethrich 1998, the weighting Mitsuba 3
    uses for meshes stored without normals), so the result does not depend on how a
    polygon was split into triangles.  A vertex whose faces cancel keeps +z."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    p = v[f]  # (F, 3 corners, 3)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    out = np.zeros_like(v)
    for c in range(3):
        a = p[:, (c + 1) % 3] - p[:, c]
        b = p[:, (c + 2) % 3] - p[:, c]
        cos = np.sum(a * b, 1) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
        np.add.at(out, f[:, c], n * np.arccos(np.clip(cos, -1.0, 1.0))[:, None])
    length = np.linalg.norm(out, axis=1, keepdims=True)
    return np.where(length > 1e-12, out / np.maximum(length, 1e-300), [0.0, 0.0, 1.0])


def transform_mesh(mesh: MeshArrays, world_from_object: np.ndarray) -> MeshArrays:
    """Apply a non-singular affine (4, 4) transform.

    Points get the full matrix; normals the inverse transpose, renormalised. When the
    transform mirrors (det < 0), the winding is reversed so the geometric normal
    still agrees with the transformed shading normals: a closed mesh stays outward.
    """
    m = np.asarray(world_from_object, dtype=np.float64)
    vertices = tf.transform_points(m, mesh.vertices)
    normals = None
    if mesh.normals is not None:
        normals = tf.transform_normals(m, mesh.normals)
        normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    faces = mesh.faces
    if np.linalg.det(m[:3, :3]) < 0.0:
        faces = faces[:, [0, 2, 1]]
    return MeshArrays(vertices, faces, normals, mesh.uvs)


def flip_mesh(mesh: MeshArrays) -> MeshArrays:
    """Turn a mesh inside out: reverse the winding and negate the vertex normals."""
    normals = None if mesh.normals is None else -mesh.normals
    return MeshArrays(mesh.vertices, mesh.faces[:, [0, 2, 1]], normals, mesh.uvs)
