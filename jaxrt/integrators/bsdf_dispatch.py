"""The BSDF at a batch of hit points, whatever their materials.

A scene with one material kind evaluates or samples it over the whole batch.  With
several kinds, running every kind's code on every lane and selecting each row's
result made the material kinds 57-59 % of a mis-plates or thinlens vertex
(``experiments/profile_vertex.py --scopes``): each lane paid for all of them.  So
the lanes are first ordered by kind (:func:`kind_order`, a stable counting sort),
the ordered batch is cut into chunks of :data:`CHUNK` lanes, and each chunk runs,
under a conditional, only the kinds it holds: one, or two where a chunk straddles
a kind boundary.  Lanes whose path has ended are ordered last and run no material
code.  Only the kinds the static spec lists are compiled in, each once per stage,
under ``jax.named_scope("material.<kind>")``.

Results come back in the batch's own order, as buffers
(:func:`jaxrt.xla.fusion.materialize`): a sample's weight, pdf and direction each feed
several later stages, and XLA otherwise copies a kind's whole sampler into each of
them.  Inside the chunk loop a kind's sample is materialised as well, before it is
selected and stacked: fused into the loop's output update, plastic's sampler ran
5x slower.  The chunk loop is a ``lax.scan`` of ``lax.cond``, so the full-batch
schedule stays differentiable.  The per-kind modules live in :mod:`jaxrt.bsdfs`;
their conventions (local frame, delta lobes, failed samples, gradients) are in
:mod:`jaxrt.bsdfs.bsdf_sample`.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jax import lax

from jaxrt.bsdfs import BY_KIND, BSDFSample
from jaxrt.materials import lookup_texture
from jaxrt.scene.types import Scene, SceneSpec
from jaxrt.xla.fusion import materialize

# Lanes per chunk of the kind-ordered batch.  A chunk that straddles a kind boundary
# runs both kinds, so larger chunks waste up to (kinds - 1) x CHUNK lanes of shading,
# and each chunk costs a launch of every kernel of its kinds' code (about a
# microsecond each on XLA:CPU).  Against 2048, 512 rendered thinlens clearly faster
# and the other multi-kind scenes about the same (split between rounds); 256 matched
# 512 (experiments/README.md).
CHUNK = 512


def _kind_params(scene: Scene, spec: SceneSpec, kind: str, material: jax.Array, uv: jax.Array) -> dict:
    """The BSDF parameters of `kind` at each lane (:func:`_params`), with the choices
    every row of the kind shares as Python values, so that only their code is traced
    (:func:`jaxrt.materials.shared_choices`)."""
    shared = {key: value for k, key, value in spec.material_choices if k == kind}
    return _params(scene, kind, material, uv) | shared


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


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class KindOrder:
    """The batch ordered by material kind, in chunks (see the module docstring).

    ``perm`` (m,): the lane at each ordered position (m = n rounded up to whole
    chunks; the padding positions read lane 0); ``position`` (n,): each lane's
    ordered position; ``kind`` (m,): the kind index at each ordered position, or
    the number of kinds for lanes that run no material code (ended paths, padding).
    """

    perm: jax.Array
    position: jax.Array
    kind: jax.Array


def _inclusive_count(flags: jax.Array) -> jax.Array:
    # An explicit scan of slices and adds: XLA:CPU's own cumsum took 0.3 ms for
    # 8192 lanes, this about a third of that.
    return lax.associative_scan(jnp.add, flags.astype(jnp.int32))


def kind_order(scene: Scene, spec: SceneSpec, material: jax.Array, shaded: jax.Array) -> KindOrder | None:
    """Order lanes by the kind of `material` (n,), lanes not `shaded` last; None for a
    scene of one material kind (it runs on the whole batch)."""
    n_kinds = len(spec.material_kinds)
    if n_kinds < 2:
        return None
    n = material.shape[0]
    m = -(-n // CHUNK) * CHUNK
    key = jnp.where(shaded, scene.materials.kind[material], n_kinds).astype(jnp.int32)
    lane = lax.iota(jnp.int32, n)
    position = jnp.zeros(n, jnp.int32)
    start = jnp.int32(0)
    earlier = jnp.zeros(n, jnp.int32)  # lanes of the kinds so far up to each lane
    for i in range(n_kinds):
        count = _inclusive_count(key == i)
        position = jnp.where(key == i, start + count - 1, position)
        start = start + count[-1]
        earlier = earlier + count
    # The last group's rank is the lane's index less the lanes of every other kind.
    position = jnp.where(key == n_kinds, start + lane - earlier, position)
    perm = jnp.zeros(m, jnp.int32).at[position].set(lane, unique_indices=True)
    kind = jnp.full(m, n_kinds, jnp.int32).at[position].set(key, unique_indices=True)
    return KindOrder(perm, position, kind)


def _by_kind(scene: Scene, spec: SceneSpec, order: KindOrder | None, run, material, *rows, barrier: bool = False):
    """``run(kind, material, *rows)`` for each row's kind, combined in row order;
    every row is shaded unless an `order` says otherwise.  `barrier` materialises each
    kind's result inside the chunk loop (see the module docstring; the sampler needs
    it, the evaluation's two small outputs were not measured to)."""
    kinds = spec.material_kinds
    if order is None:
        order = kind_order(scene, spec, material, jnp.ones(material.shape, bool))
    if order is None:  # one kind
        with jax.named_scope(f"material.{kinds[0]}"):
            return materialize(run(kinds[0], material, *rows))
    m = order.perm.shape[0]
    chunks = m // CHUNK
    ordered = jax.tree_util.tree_map(
        lambda a: a[order.perm].reshape((chunks, CHUNK) + a.shape[1:]), (material, rows)
    )
    key = order.kind.reshape(chunks, CHUNK)
    # The ordered kinds ascend, so a chunk holds kind i iff its first <= i <= its last.
    first, last = key[:, 0], key[:, -1]
    shapes = jax.eval_shape(lambda mat, rs: run(kinds[0], mat, *rs), *jax.tree_util.tree_map(lambda a: a[0], ordered))
    blank = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)

    def chunk(_, x):
        key_c, (mat, rs), lo, hi = x
        out = blank
        for i, kind in enumerate(kinds):

            def shade(out, i=i, kind=kind):
                with jax.named_scope(f"material.{kind}"):
                    mine = key_c == i
                    return jax.tree_util.tree_map(
                        lambda new, old: jnp.where(mine.reshape(mine.shape + (1,) * (new.ndim - 1)), new, old),
                        (materialize if barrier else lambda r: r)(run(kind, mat, *rs)),
                        out,
                    )

            out = lax.cond((lo <= i) & (i <= hi), shade, lambda out: out, out)
        return None, out

    _, results = lax.scan(chunk, None, (key, ordered, first, last))
    return materialize(jax.tree_util.tree_map(lambda a: a.reshape((m,) + a.shape[2:])[order.position], results))


def eval_bsdf(scene: Scene, spec: SceneSpec, material, uv, wi, wo, order: KindOrder | None = None) -> tuple[jax.Array, jax.Array]:
    """``(f * |cos(wo)|, pdf)`` (n, 3), (n,) of the non-delta parts, local frame.
    With an `order` (:func:`kind_order`, scenes of several kinds), lanes it marks
    unshaded get zeros."""
    def run(kind, material, uv, wi, wo):
        p = _kind_params(scene, spec, kind, material, uv)
        return BY_KIND[kind].eval(p, wi, wo), BY_KIND[kind].pdf(p, wi, wo)

    return _by_kind(scene, spec, order, run, material, uv, wi, wo)


def sample_bsdf(scene: Scene, spec: SceneSpec, material, uv, wi, u_lobe, u, order: KindOrder | None = None) -> BSDFSample:
    """A sampled direction per row (local frame), see :class:`jaxrt.bsdfs.BSDFSample`.
    With an `order` (:func:`kind_order`, scenes of several kinds), lanes it marks
    unshaded get a failed sample (all zeros)."""
    def run(kind, material, uv, wi, u_lobe, u):
        return BY_KIND[kind].sample(_kind_params(scene, spec, kind, material, uv), wi, u_lobe, u)

    return _by_kind(scene, spec, order, run, material, uv, wi, u_lobe, u, barrier=True)


def eval_and_sample_bsdf(
    scene: Scene, spec: SceneSpec, material, uv, wi, wo, u_lobe, u, order: KindOrder | None = None
) -> tuple[tuple[jax.Array, jax.Array], BSDFSample]:
    """:func:`eval_bsdf` towards `wo` and :func:`sample_bsdf` with `u_lobe`, `u`, in one
    pass over the kinds: a path vertex needs both (the light sample's BSDF value and
    the next direction).  One pass orders the lanes once, fetches each lane's
    parameters and texels once and runs one conditional per kind and chunk; against
    the two passes it took 0.85x the time on envmap-sun's hits, 0.92x on
    mis-plates' (8192 lanes, one core).  The values are those of the two functions;
    the density may differ from :func:`eval_bsdf`'s by float rounding (the kinds'
    code is fused differently)."""
    def run(kind, material, uv, wi, wo, u_lobe, u):
        p = _kind_params(scene, spec, kind, material, uv)
        bsdf = BY_KIND[kind]
        return (bsdf.eval(p, wi, wo), bsdf.pdf(p, wi, wo)), bsdf.sample(p, wi, u_lobe, u)

    return _by_kind(scene, spec, order, run, material, uv, wi, wo, u_lobe, u, barrier=True)
