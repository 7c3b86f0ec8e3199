"""The BSDF at a batch of hit points, whatever their materials.

Each material kind the scene has (and only those: the loop is over the static spec)
is evaluated or sampled for the whole batch under
``jax.named_scope("material.<kind>")`` and the rows of that kind are selected.  The
selected result is materialised (:func:`jaxrt.fusion.materialize`): a sample's
weight, pdf and direction each feed several later stages, and XLA otherwise copies
every kind's whole sampler into each of them (a mis-plates vertex ran its conductor
and plastic samplers three times over, 2.4x the vertex's time).  The
per-kind modules live in :mod:`jaxrt.bsdfs`; their conventions (local frame, delta
lobes, failed samples, gradients) are in :mod:`jaxrt.bsdfs.bsdf_sample`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxrt.bsdfs import BY_KIND, BSDFSample
from jaxrt.fusion import materialize
from jaxrt.materials import lookup_texture
from jaxrt.scene.compile import Scene, SceneSpec


def _params(scene: Scene, kind: str, material: jax.Array, uv: jax.Array) -> dict:
    table = scene.materials.params[kind]
    p = {key: v[material] for key, v in table.items()}
    constants = getattr(BY_KIND[kind], "material_constants", None)
    if constants is not None:
        # Once per material, not per lane (the module says what they are).
        p.update({key: v[material] for key, v in constants(table).items()})
    if "texture" in p and scene.textures is not None:
        textured = lookup_texture(scene.textures, p["texture"], uv)
        p["reflectance"] = jnp.where((p["texture"] >= 0)[:, None], textured, p["reflectance"])
    return p


def _select(spec: SceneSpec, kind_of_row: jax.Array, per_kind: dict):
    """Combine per-kind results (pytrees of (n, ...) arrays, each materialised) by each
    row's kind; the selection is materialised too, unless there was nothing to select."""
    kinds = [k for k in spec.material_kinds if k in per_kind]
    out = per_kind[kinds[0]]
    if len(kinds) == 1:
        return out
    for k in kinds[1:]:
        mask = kind_of_row == spec.material_kinds.index(k)
        out = jax.tree_util.tree_map(
            lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), b, a), out, per_kind[k]
        )
    return materialize(out)


def check_supported(spec: SceneSpec) -> None:
    missing = [k for k in spec.material_kinds if k not in BY_KIND]
    if missing:
        raise NotImplementedError(
            f"the path integrator has no BSDF for material kind(s) {', '.join(missing)} yet"
        )


def eval_bsdf(scene: Scene, spec: SceneSpec, material, uv, wi, wo) -> tuple[jax.Array, jax.Array]:
    """``(f * |cos(wo)|, pdf)`` (n, 3), (n,) of the non-delta parts, local frame."""
    kind_of_row = scene.materials.kind[material]
    per_kind = {}
    for kind in spec.material_kinds:
        with jax.named_scope(f"material.{kind}"):
            p = _params(scene, kind, material, uv)
            per_kind[kind] = materialize((BY_KIND[kind].eval(p, wi, wo), BY_KIND[kind].pdf(p, wi, wo)))
    return _select(spec, kind_of_row, per_kind)


def sample_bsdf(scene: Scene, spec: SceneSpec, material, uv, wi, u_lobe, u) -> BSDFSample:
    """A sampled direction per row (local frame), see :class:`jaxrt.bsdfs.BSDFSample`."""
    kind_of_row = scene.materials.kind[material]
    per_kind = {}
    for kind in spec.material_kinds:
        with jax.named_scope(f"material.{kind}"):
            per_kind[kind] = materialize(BY_KIND[kind].sample(_params(scene, kind, material, uv), wi, u_lobe, u))
    return _select(spec, kind_of_row, per_kind)
