"""The ``materials`` section of scene files: the named conductor and IOR tables, image
textures, and one parser per material type (diffuse, conductor, dielectric, plastic).

Named ``material_params`` so that it does not clash with :mod:`jaxrt.materials`, the
BSDFs these parameters feed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxrt.bsdfs.distribution import DISTRIBUTIONS, SHADOWINGS
from jaxrt.bsdfs.plastic import MODELS as PLASTIC_MODELS
from jaxrt.errors import JaxrtInputError, SceneError
from jaxrt.image_io import read_image
from jaxrt.scene.description import MaterialDesc, TextureDesc
from jaxrt.scene.fields import _bool, _choice, _Ctx, _describe, _join, _mapping, _number, _path, _rgb, _suggest

__all__ = ["CONDUCTORS", "DISTRIBUTIONS", "IOR_NAMES", "MATERIAL_KEYS", "PLASTIC_MODELS", "SHADOWINGS"]

# Approximate RGB fits of measured complex IORs (eta, k), as tabulated by Tungsten's
# ComplexIorData (fitted from the same spectral data Mitsuba ships). To be replaced by
# Mitsuba's spectral tables when the Mitsuba importer lands. "none" is Mitsuba's
# 100 % reflecting mirror.
CONDUCTORS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "none": ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)),
    "Au": ((0.1431, 0.3750, 1.4425), (3.9832, 2.3857, 1.6032)),
    "Ag": ((0.1553, 0.1167, 0.1384), (4.8283, 3.1222, 2.1470)),
    "Cu": ((0.2004, 0.9240, 1.1022), (3.9129, 2.4528, 2.1422)),
    "Al": ((1.6575, 0.8804, 0.5212), (9.2239, 6.2695, 4.8370)),
    "Cr": ((4.3697, 2.9167, 1.6547), (5.2064, 4.2314, 3.7549)),
}

# Mitsuba 3's named IORs (include/mitsuba/render/ior.h, ~589 nm), plus "glass" = 1.5.
IOR_NAMES: dict[str, float] = {
    "vacuum": 1.0, "helium": 1.000036, "hydrogen": 1.000132, "air": 1.000277,
    "carbon dioxide": 1.00045, "water": 1.3330, "acetone": 1.36, "ethanol": 1.361,
    "carbon tetrachloride": 1.461, "glycerol": 1.4729, "benzene": 1.501,
    "silicone oil": 1.52045, "bromine": 1.661, "water ice": 1.31, "fused quartz": 1.458,
    "pyrex": 1.470, "acrylic glass": 1.49, "polypropylene": 1.49, "bk7": 1.5046,
    "sodium chloride": 1.544, "amber": 1.55, "pet": 1.5750, "diamond": 2.419,
    "glass": 1.5,
}  # fmt: skip

MATERIAL_KEYS = {
    "diffuse": ("type", "reflectance", "two_sided"),
    "conductor": (
        "type", "material", "eta", "k", "roughness", "distribution", "shadowing", "specular_reflectance",
        "two_sided",
    ),
    "dielectric": ("type", "int_ior", "ext_ior", "roughness", "two_sided"),
    "plastic": (
        "type", "reflectance", "int_ior", "ext_ior", "roughness", "distribution", "shadowing", "model",
        "two_sided",
    ),
}

# The rough lobes' choices (first = default) come from the BSDFs, whose codes are
# their indices: DISTRIBUTIONS, SHADOWINGS and PLASTIC_MODELS.


def _texture(ctx: _Ctx, v: Mapping, key: str) -> TextureDesc:
    v = _mapping(ctx, v, key, ("texture", "filter", "encoding", "gamma"), ("texture",))
    path = _path(ctx, v["texture"], _join(key, "texture"))
    filt = _choice(ctx, v.get("filter", "bilinear"), _join(key, "filter"), ("bilinear", "nearest"))
    # How an 8-bit file's values encode linear reflectance (the lecture's gamma
    # section): sRGB by default; HDR / EXR files are linear whatever this says.
    encoding = _choice(ctx, v.get("encoding", "srgb"), _join(key, "encoding"), ("srgb", "gamma", "linear"))
    gamma = _number(ctx, v.get("gamma", 2.2), _join(key, "gamma"), lo=0.0, lo_open=True)
    if "gamma" in v and encoding != "gamma":
        raise ctx.error(_join(key, "gamma"), "only 'encoding: gamma' takes an exponent")
    if not path.is_file():
        raise ctx.error(
            _join(key, "texture"), f"texture file {path} does not exist or is not a file"
        )
    cache_key = (path, encoding, gamma)
    if cache_key not in ctx.textures:
        try:
            pixels = np.asarray(read_image(path, transfer=encoding, gamma=gamma), dtype=np.float32)
        except (JaxrtInputError, OSError, ValueError) as e:
            msg = e.message if isinstance(e, JaxrtInputError) else str(e)
            raise ctx.error(
                _join(key, "texture"), f"cannot read texture {path}: {' '.join(msg.split())}"
            ) from e
        if pixels.ndim != 3 or pixels.shape[2] != 3:
            raise ctx.error(
                _join(key, "texture"),
                f"texture {path} decoded to shape {pixels.shape}, expected (H, W, 3)",
            )
        ctx.textures[cache_key] = TextureDesc(str(path), pixels)
    tex = ctx.textures[cache_key]
    return tex if tex.filter == filt else TextureDesc(tex.file, tex.pixels, filt)


def _reflectance(ctx: _Ctx, v: Any, key: str) -> np.ndarray | TextureDesc:
    # An albedo above 1 creates energy: refused rather than rendered as a brighter image.
    return _texture(ctx, v, key) if isinstance(v, Mapping) else _rgb(ctx, v, key, hi=1.0)


def _ior(ctx: _Ctx, v: Any, key: str) -> float:
    if isinstance(v, str):
        try:
            return _number(ctx, v, key, lo=0.0, lo_open=True)
        except SceneError:
            pass
        name = v.strip().lower()
        if name not in IOR_NAMES:
            raise ctx.error(
                key,
                f"unknown IOR name {v!r}{_suggest(name, list(IOR_NAMES))}; "
                f"known names: {', '.join(IOR_NAMES)}",
            )
        return IOR_NAMES[name]
    return _number(ctx, v, key, lo=0.0, lo_open=True)


def _material(ctx: _Ctx, name: str, v: Any, key: str) -> MaterialDesc:
    if not isinstance(v, Mapping):
        raise ctx.error(key, f"expected a material mapping with a type, got {_describe(v)}")
    if "type" not in v:
        raise ctx.error(
            _join(key, "type"), f"missing required key 'type' (one of {', '.join(MATERIAL_KEYS)})"
        )
    kind = _choice(ctx, v["type"], _join(key, "type"), tuple(MATERIAL_KEYS))
    v = _mapping(ctx, v, key, MATERIAL_KEYS[kind])
    k = lambda sub: _join(key, sub)  # noqa: E731
    roughness = lambda: _number(ctx, v.get("roughness", 0.0), k("roughness"), lo=0.0)  # noqa: E731

    def lobe() -> dict:
        # The rough lobe's microfacet model (ignored by smooth rows).
        return {
            "distribution": _choice(ctx, v.get("distribution", "ggx"), k("distribution"), DISTRIBUTIONS),
            "shadowing": _choice(ctx, v.get("shadowing", "correlated"), k("shadowing"), SHADOWINGS),
        }
    if kind == "diffuse":
        params = {"reflectance": _reflectance(ctx, v.get("reflectance", 0.5), k("reflectance"))}
    elif kind == "conductor":
        if "material" in v and ("eta" in v or "k" in v):
            raise ctx.error(k("material"), "give either material or eta and k, not both")
        if ("eta" in v) != ("k" in v):
            missing = "k" if "eta" in v else "eta"
            raise ctx.error(k(missing), f"missing '{missing}': eta and k must be given together")
        if "eta" in v:
            eta, kk = _rgb(ctx, v["eta"], k("eta")), _rgb(ctx, v["k"], k("k"))
        else:
            names = {n.lower(): n for n in CONDUCTORS}
            metal = v.get("material", "none")
            if not isinstance(metal, str) or metal.lower() not in names:
                raise ctx.error(
                    k("material"),
                    f"expected one of {', '.join(CONDUCTORS)}, got "
                    f"{_describe(metal)}{_suggest(metal, list(CONDUCTORS))}",
                )
            eta, kk = (np.array(c) for c in CONDUCTORS[names[metal.lower()]])
        params = {
            "eta": eta,
            "k": kk,
            "roughness": roughness(),
            **lobe(),
            "specular_reflectance": _rgb(
                ctx, v.get("specular_reflectance", 1.0), k("specular_reflectance")
            ),
        }
    elif kind == "dielectric":
        params = {
            "int_ior": _ior(ctx, v.get("int_ior", "bk7"), k("int_ior")),
            "ext_ior": _ior(ctx, v.get("ext_ior", "air"), k("ext_ior")),
            "roughness": roughness(),
        }
    else:  # plastic
        params = {
            "reflectance": _reflectance(ctx, v.get("reflectance", 0.5), k("reflectance")),
            "int_ior": _ior(ctx, v.get("int_ior", "polypropylene"), k("int_ior")),
            "ext_ior": _ior(ctx, v.get("ext_ior", "air"), k("ext_ior")),
            "roughness": roughness(),
            **lobe(),
            "model": _choice(ctx, v.get("model", "jaxrt"), k("model"), PLASTIC_MODELS),
        }
    two_sided = _bool(ctx, v.get("two_sided", False), k("two_sided"))
    return MaterialDesc(name=name, kind=kind, params=params, two_sided=two_sided, key=key)


def _materials(ctx: _Ctx, v: Any) -> dict[str, MaterialDesc]:
    if not isinstance(v, Mapping):
        raise ctx.error(
            "materials", f"expected a mapping from material names to materials, got {_describe(v)}"
        )
    out = {}
    for name, m in v.items():
        if not isinstance(name, str) or not name:
            raise ctx.error(
                "materials", f"material names must be non-empty strings, got {_describe(name)}"
            )
        out[name] = _material(ctx, name, m, f"materials.{name}")
    return out
