"""The material table: per-kind parameter arrays, and what the debug integrators ask
of a material (its albedo).

Only the kinds a scene uses get arrays and code: `kinds` is part of the static scene
spec and every per-kind branch below is a Python loop over it, so a diffuse-only
scene's program has no conductor code at all (``jaxrt/scene/compile.py`` and
``tests/test_compiled_scene.py`` show this).  Each kind's code runs under
``jax.named_scope("material.<kind>")`` so it can be found in lowered programs and
profiles.

The full BSDFs (sampling, evaluation, pdf) arrive with the path tracer; the albedo
here is the normal-incidence reflectance, good enough for ambient occlusion.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.bsdfs.conductor import SMOOTH_ROUGHNESS
from jaxrt.bsdfs.specular_albedo import mitsuba_plastic_tables
from jaxrt.scene.description import MaterialDesc, TextureDesc
from jaxrt.scene.material_params import DISTRIBUTIONS, PLASTIC_MODELS, SHADOWINGS
from jaxrt.vocabulary import MATERIAL_KINDS
from jaxrt.xla.upload import to_device

# Parameters stored as int32 codes (the rest are float32).
_INT_PARAMS = ("texture", "distribution", "shadowing", "model")
# A rough lobe's microfacet-model keys and the names their int32 codes index.
_LOBE_CODES = (("distribution", DISTRIBUTIONS), ("shadowing", SHADOWINGS))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TextureAtlas:
    """All bitmap textures of a scene in one flat texel array.

    ``texels`` (T, 3) float32 linear RGB, rows of texture i start at ``offset[i]``;
    ``size`` (nT, 2) int32 width, height; ``nearest`` (nT,) bool: nearest-texel
    lookup instead of bilinear.  UV (0, 0) is the image's bottom-left.
    """

    texels: jax.Array
    offset: jax.Array
    size: jax.Array
    nearest: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class MaterialTable:
    """``kind`` (M,) int32: index into the spec's material kinds; ``two_sided`` (M,)
    bool; ``params[kind][name]``: arrays with a leading M axis (rows of materials of
    other kinds are zero and never read)."""

    kind: jax.Array
    two_sided: jax.Array
    params: dict


def shared_choices(materials: list[MaterialDesc]) -> tuple[tuple[str, str, bool | int], ...]:
    """The choices all rows of a rough-lobed kind share, as static ``(kind, key,
    value)`` entries for the scene spec: ``smooth`` (True: every row's lobe is a delta
    mirror; False: none is), and over the rough rows the ``distribution`` and
    ``shadowing`` codes and plastic's ``model`` code.  The integrator's dispatch puts
    them into each kind's params as Python values, so the BSDFs trace only the code
    those rows take (a GGX-only scene has no Beckmann code, a scene of mirrors no
    microfacet sampling).  A choice the rows do not share is left to the per-row
    arrays.  Like the kinds, these are fixed at load: a roughness later edited in the
    scene's arrays across SMOOTH_ROUGHNESS keeps the branch chosen here."""
    out = []
    for kind in ("conductor", "plastic"):
        rows = [m.params for m in materials if m.kind == kind]
        if not rows:
            continue
        smooth = [float(r["roughness"]) < SMOOTH_ROUGHNESS for r in rows]
        if all(smooth):
            out.append((kind, "smooth", True))
            continue  # no row reads the rough lobe's codes
        if not any(smooth):
            out.append((kind, "smooth", False))
        rough = [r for r, s in zip(rows, smooth) if not s]
        keys = _LOBE_CODES + ((("model", PLASTIC_MODELS),) if kind == "plastic" else ())
        for key, names in keys:
            codes = {names.index(r[key]) for r in rough}
            if len(codes) == 1:
                out.append((kind, key, codes.pop()))
    return tuple(out)


def pack_materials(
    materials: list[MaterialDesc],
) -> tuple[MaterialTable, tuple[str, ...], TextureAtlas | None]:
    """Stack material descriptions into device arrays.

    **Returns:** ``(table, kinds, atlas)``: `kinds` lists the kinds present in
    canonical order (static, for the spec); `atlas` is None without textures.
    """
    kinds = tuple(k for k in MATERIAL_KINDS if any(m.kind == k for m in materials))
    m = len(materials)
    textures: list[TextureDesc] = []
    tex_index: dict[str, int] = {}

    def texture_id(v) -> int:
        if not isinstance(v, TextureDesc):
            return -1
        # One atlas entry per decoded image and filter: a file decoded two ways
        # (sRGB and linear, say) or filtered two ways is two textures.
        key = (v.file, id(v.pixels), v.filter)
        if key not in tex_index:
            tex_index[key] = len(textures)
            textures.append(v)
        return tex_index[key]

    def lobe(rows) -> dict[str, np.ndarray]:
        """The rough lobe's microfacet model as int32 codes (GGX, correlated off-kind).

        A code array is packed only when some row departs from the default (GGX,
        correlated): without it the BSDFs trace the default alone, so a scene that
        never asks for Beckmann or separable shadowing does not pay for them (and
        asking for them changes the program, like any new feature)."""
        out = {}
        for key, names in _LOBE_CODES:
            codes = np.array([names.index(r.params[key]) if r else 0 for r in rows])
            if codes.any():
                out[key] = codes
        return out

    def mitsuba_tables(rows) -> dict[str, np.ndarray]:
        """``model: mitsuba`` plastic's precomputed rough transmittance table and internal
        reflectance per row (ones and 0 on the other rows, which never read them)."""
        model = np.array([PLASTIC_MODELS.index(r.params["model"]) if r else 0 for r in rows])
        if not model.any():
            return {}  # as in lobe(): no table code unless a row uses it
        table, internal = np.ones((len(rows), 64)), np.zeros(len(rows))
        for i, r in enumerate(rows):
            if r is not None and model[i] == 1 and r.params["roughness"] >= SMOOTH_ROUGHNESS:
                eta = float(r.params["int_ior"]) / float(r.params["ext_ior"])
                table[i], internal[i] = mitsuba_plastic_tables(
                    eta,
                    float(r.params["roughness"]),
                    DISTRIBUTIONS.index(r.params["distribution"]),
                    SHADOWINGS.index(r.params["shadowing"]),
                )
        return {"model": model, "transmittance": table, "internal_reflectance": internal}

    def rgb(v) -> np.ndarray:
        return np.ones(3) if isinstance(v, TextureDesc) else np.broadcast_to(np.asarray(v, float), (3,))

    params: dict[str, dict[str, np.ndarray]] = {}
    for kind in kinds:
        rows = [mat if mat.kind == kind else None for mat in materials]
        if kind in ("diffuse", "plastic"):
            p = {
                "reflectance": np.array([rgb(r.params["reflectance"]) if r else np.zeros(3) for r in rows]),
                "texture": np.array([texture_id(r.params["reflectance"]) if r else -1 for r in rows]),
            }
            if kind == "plastic":
                p["int_ior"] = np.array([r.params["int_ior"] if r else 1.5 for r in rows])
                p["ext_ior"] = np.array([r.params["ext_ior"] if r else 1.0 for r in rows])
                p["roughness"] = np.array([r.params["roughness"] if r else 0.0 for r in rows])
                p |= lobe(rows) | mitsuba_tables(rows)
        elif kind == "conductor":
            p = {
                "eta": np.array([r.params["eta"] if r else np.ones(3) for r in rows]),
                "k": np.array([r.params["k"] if r else np.zeros(3) for r in rows]),
                "roughness": np.array([r.params["roughness"] if r else 0.0 for r in rows]),
                **lobe(rows),
                "specular_reflectance": np.array(
                    [rgb(r.params["specular_reflectance"]) if r else np.zeros(3) for r in rows]
                ),
            }
        else:  # dielectric
            p = {
                "int_ior": np.array([r.params["int_ior"] if r else 1.5 for r in rows]),
                "ext_ior": np.array([r.params["ext_ior"] if r else 1.0 for r in rows]),
                "roughness": np.array([r.params["roughness"] if r else 0.0 for r in rows]),
            }
        params[kind] = {
            name: to_device(a, jnp.int32 if name in _INT_PARAMS else jnp.float32) for name, a in p.items()
        }
    table = MaterialTable(
        kind=to_device(np.reshape([kinds.index(mat.kind) for mat in materials], m), jnp.int32),
        two_sided=to_device(np.reshape([mat.two_sided for mat in materials], m), bool),
        params=params,
    )
    atlas = None
    if textures:
        offsets = np.cumsum([0] + [t.pixels.shape[0] * t.pixels.shape[1] for t in textures])[:-1]
        atlas = TextureAtlas(
            texels=to_device(np.concatenate([t.pixels.reshape(-1, 3) for t in textures]), jnp.float32),
            offset=to_device(offsets, jnp.int32),
            size=to_device([[t.pixels.shape[1], t.pixels.shape[0]] for t in textures], jnp.int32),
            nearest=to_device([t.filter == "nearest" for t in textures], bool),
        )
    return table, kinds, atlas


def lookup_texture(atlas: TextureAtlas, texture: jax.Array, uv: jax.Array) -> jax.Array:
    """Bilinear (or, per texture, nearest-texel), repeat-wrapped lookup.
    `texture` (n,) int32 (>= 0), `uv` (n, 2) -> (n, 3)."""
    tex = jnp.maximum(texture, 0)
    w, h = atlas.size[tex, 0], atlas.size[tex, 1]
    # Texel centres sit at half-integers; v = 0 is the bottom row of the image.
    x = uv[:, 0] * w - 0.5
    y = (1.0 - uv[:, 1]) * h - 0.5
    x0, y0 = jnp.floor(x), jnp.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    # Nearest: the texel containing (x, y), i.e. floor(u w) (Mitsuba's), as the
    # bilinear corner with all the weight.
    near = atlas.nearest[tex]
    x0 = jnp.where(near, jnp.floor(x + 0.5), x0)
    y0 = jnp.where(near, jnp.floor(y + 0.5), y0)
    fx = jnp.where(near[:, None], 0.0, fx)
    fy = jnp.where(near[:, None], 0.0, fy)
    x0, y0 = x0.astype(jnp.int32), y0.astype(jnp.int32)

    def texel(ix, iy):
        return atlas.texels[atlas.offset[tex] + jnp.mod(iy, h) * w + jnp.mod(ix, w)]

    top = texel(x0, y0) * (1 - fx) + texel(x0 + 1, y0) * fx
    bottom = texel(x0, y0 + 1) * (1 - fx) + texel(x0 + 1, y0 + 1) * fx
    return top * (1 - fy) + bottom * fy


def _fresnel_conductor_normal(eta: jax.Array, k: jax.Array) -> jax.Array:
    return ((eta - 1) ** 2 + k**2) / ((eta + 1) ** 2 + k**2)


def _fresnel_dielectric_normal(int_ior: jax.Array, ext_ior: jax.Array) -> jax.Array:
    return ((int_ior - ext_ior) / (int_ior + ext_ior)) ** 2


def albedo(
    table: MaterialTable,
    kinds: tuple[str, ...],
    atlas: TextureAtlas | None,
    material: jax.Array,
    uv: jax.Array,
) -> jax.Array:
    """Normal-incidence reflectance (n, 3) of materials (n,) at surface UVs (n, 2)."""
    out = jnp.zeros(material.shape + (3,), jnp.float32)
    kind = table.kind[material]
    for i, name in enumerate(kinds):
        with jax.named_scope(f"material.{name}"):
            p = {key: v[material] for key, v in table.params[name].items()}
            if name in ("diffuse", "plastic"):
                value = p["reflectance"]
                if atlas is not None:
                    textured = lookup_texture(atlas, p["texture"], uv)
                    value = jnp.where((p["texture"] >= 0)[:, None], textured, value)
                if name == "plastic":
                    f0 = _fresnel_dielectric_normal(p["int_ior"], p["ext_ior"])[:, None]
                    value = f0 + (1 - f0) * value
            elif name == "conductor":
                value = _fresnel_conductor_normal(p["eta"], p["k"]) * p["specular_reflectance"]
            else:
                value = jnp.broadcast_to(_fresnel_dielectric_normal(p["int_ior"], p["ext_ior"])[:, None], out.shape)
            out = jnp.where((kind == i)[:, None], value, out)
    return out
