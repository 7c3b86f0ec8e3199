"""The ``emitters`` section of a YAML scene: point and spot (with IES profiles),
projector, directional and environment lights (:mod:`jaxrt.scene.load` is the entry
point; area emitters attach to shapes, :mod:`jaxrt.scene.load_shapes`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxrt.errors import JaxrtInputError
from jaxrt.limits import FLOAT32_MAX
from jaxrt.scene.description import EmitterDesc
from jaxrt.scene.fields import _bool, _choice, _Ctx, _describe, _join, _mapping, _number, _path, _rgb, _vec3
from jaxrt.scene.transform_ops import _shape_transform

EMITTER_KEYS = {
    "point": ("type", "position", "intensity", "ies", "direction", "ies_rotation", "ies_flux"),
    "spot": ("type", "position", "direction", "intensity", "inner_angle", "outer_angle", "falloff", "ies",
             "ies_rotation", "ies_flux"),
    "projector": ("type", "position", "direction", "up", "intensity", "image", "fov", "fov_y", "encoding", "gamma"),
    "directional": ("type", "direction", "irradiance"),
    "constant": ("type", "radiance"),
    "envmap": ("type", "file", "scale", "convention", "transform", "rgbe_decode"),
    "skybox": ("type", "folder", "scale", "flip_sides"),
}
SPOT_FALLOFFS = ("smoothstep", "mitsuba")


def parse_emitter(ctx: _Ctx, v: Any, key: str) -> EmitterDesc:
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
        _profile(ctx, v, key, params, ("direction", "ies_rotation", "ies_flux"), "a point light")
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
        # The profile's nadir is the spot's axis, and the cone's falloff multiplies it.
        _profile(ctx, v, key, params, ("ies_rotation", "ies_flux"), "a spot")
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


def _profile(ctx: _Ctx, v: Mapping, key: str, params: dict, extras: tuple[str, ...], light: str) -> None:
    """Add an ``ies`` profile's entries to `params`; without one, refuse the `extras`
    keys that only a profile gives a meaning."""
    if "ies" in v:
        params.update(_ies_params(ctx, v, key))
        # The device multiplies intensity, scale and candela in float32.
        peak = float(np.max(params["ies"].candela, initial=0.0)) * params["ies_scale"] * float(np.max(params["intensity"]))
        if not peak <= FLOAT32_MAX:
            raise ctx.error(
                _join(key, "ies_flux" if "ies_flux" in v else "intensity"),
                f"intensity x the profile's peak candela is {peak:.4g}, past float32's {FLOAT32_MAX:.4g}",
            )
        return
    for extra in extras:
        if extra in v:
            raise ctx.error(_join(key, extra), f"only {light} with an 'ies' profile takes this key")


def _ies_params(ctx: _Ctx, v: Mapping, key: str) -> dict:
    """An IES profile on a point light or a spot: the parsed profile, its frame (rows
    x, y, z of light space in world coordinates: z = `direction`, the profile's nadir;
    C = 0 along x, turned by `ies_rotation` degrees about z), that rotation, and its
    scale."""
    from jaxrt.lights.ies import c0_reference, ies_flux, ies_frame, normalize_to_flux, parse_ies

    k = lambda sub: _join(key, sub)  # noqa: E731
    path = _path(ctx, v["ies"], k("ies"))
    try:
        profile = parse_ies(path)
    except JaxrtInputError as err:
        raise ctx.error(k("ies"), str(err)) from err
    z = _vec3(ctx, v.get("direction", [0.0, -1.0, 0.0]), k("direction"), nonzero=True)
    z = z / np.linalg.norm(z)
    rotation = _number(ctx, v.get("ies_rotation", 0.0), k("ies_rotation"))
    scale = 1.0
    if "ies_flux" in v:
        scale = normalize_to_flux(profile, _number(ctx, v["ies_flux"], k("ies_flux"), lo=0.0, lo_open=True))
    return {"ies": profile, "ies_frame": ies_frame(z, rotation, c0_reference(z)), "ies_rotation": rotation,
            "ies_scale": scale, "ies_flux_lm": ies_flux(profile) * scale}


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
