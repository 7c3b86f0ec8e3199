"""Choosing which light next event estimation samples, and the pmf MIS needs.

Every light the scene can sample directly is a *slot* of a :class:`LightTable`, in a
fixed order: the emissive triangles (in triangle order), then the point lights, then
the directional lights, then the sphere lights (emissive sphere shapes, sampled by
the cone they subtend: :mod:`jaxrt.lights.sphere`; their triangles get no slots of
their own), then the environment (one slot: all constant environments of a scene
are summed into one).  Only kinds the scene has get slots, and the table records each kind's count as static metadata, so a jitted
integrator can leave out the code for kinds a scene lacks.

The table is built on the host (:func:`build_light_table`, numpy, not jittable) from
the compiled scene's :class:`~jaxrt.scene.types.Emitters` and
:class:`~jaxrt.scene.types.Geometry`; choosing (:func:`select_light`) and the pmf
lookups (:func:`light_pmf`, :func:`light_pmf_of_triangle`) are jittable and batched.

Selection strategies (weights before normalisation):

- ``"power"``: proportional to an estimate of each light's emitted power, in
  luminance (Rec. 709 weights 0.2126, 0.7152, 0.0722 of linear RGB):

  - emissive triangle of radiance L and area A: ``Y(L) * A * pi`` (the Lambertian
    exitance integral over one hemisphere), doubled when two-sided;
  - point light of intensity I: ``4 pi * Y(I)``, times the flux of an IES profile
    over 4 pi;
  - spot: ``Y(I)`` times the integral of its falloff, and of an IES profile, over
    the sphere (:func:`jaxrt.lights.spot.spot_power`);
  - directional light of irradiance E: ``Y(E) * pi * r^2`` with r the radius of the
    scene's bounding sphere (half the diagonal of the triangles' bounding box), the
    power crossing the disc the scene presents to the light, as pbrt's distant light
    estimates it.  This overestimates lights that graze a flat scene and is an
    approximation, not a measured quantity: it only steers the choice, and any
    choice with positive probability for every emitting light is unbiased;
  - sphere light: as its triangles together (``Y(L) * pi * area``);
  - environment of radiance L: ``Y(L) * 4 pi^2 r^2`` (pbrt's estimate for an
    infinite light: radiance L over every direction, onto the scene's bounding
    sphere).

  A light whose estimate is 0 (black, or a zero-area triangle) is never chosen; if
  every estimate is 0 the scene emits nothing through these lights and the table
  falls back to uniform.
- ``"uniform"``: every slot equally likely (pbrt's uniform light sampler, whose
  lights are single triangles): a mesh emitter of many triangles is chosen in
  proportion to its triangle count.
- ``"uniform_emitter"``: every *emitter* equally likely, Mitsuba 3's choice: an
  emissive shape (a mesh, rectangle, cube, disk or sphere) is one emitter, as is
  each point, spot, projector and directional light and the environment; a shape's
  triangles share its probability in proportion to their areas (Mitsuba samples a
  mesh's triangles by area).  A shape whose radiance is black everywhere gets no
  slot, so it does not count as an emitter (Mitsuba counts it, and wastes its
  share).  Emitters built without ``area_emitter`` count every emissive primitive
  as its own emitter.

The table is a snapshot of emitter values at build time: an optimisation that
changes emission keeps an unbiased (if less efficient) table until it is rebuilt, as
long as no light that was black at build time starts emitting.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from jaxrt.lights.power import light_power, primitive_areas
from jaxrt.sampling.discrete import DiscreteDistribution, build_discrete, discrete_pmf, sample_discrete
from jaxrt.vecmath import component_sum, dot
from jaxrt.vocabulary import SELECTION_MODES

__all__ = [
    "AREA",
    "POINT",
    "DIRECTIONAL",
    "ENVIRONMENT",
    "SPHERE",
    "SPOT",
    "PROJECTOR",
    "LIGHT_KIND_NAMES",
    "LightTable",
    "build_light_table",
    "select_light",
    "light_pmf",
    "light_pmf_of_triangle",
]

# Kind codes of a slot (int32).
AREA = 0
POINT = 1
DIRECTIONAL = 2
ENVIRONMENT = 3
SPHERE = 4
SPOT = 5
PROJECTOR = 6
LIGHT_KIND_NAMES = ("area", "point", "directional", "environment", "sphere", "spot", "projector")
# The order of slots in a table (kind codes are indices into LIGHT_KIND_NAMES).
_SLOT_ORDER = ("area", "point", "spot", "projector", "directional", "sphere", "environment")



@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LightTable:
    """The lights NEE can choose from, with their selection probabilities.

    **Fields:**

    - `kind`: (L,) int32 kind code of each slot (:data:`AREA`, :data:`POINT`,
      :data:`DIRECTIONAL`, :data:`SPHERE`, :data:`ENVIRONMENT`).
    - `index`: (L,) int32 index of the light within its kind: the primitive index for
      an area slot (a triangle or an analytic disk), the row of ``point_*`` / ``directional_*`` / ``sphere_*`` arrays
      otherwise.
    - `dist`: the selection distribution over slots (``dist.pmf`` (L,) sums to 1).
    - `area_slot_of_triangle`: (N + S + K,) int32 slot of each primitive (triangle,
      analytic sphere, analytic disk), -1 for primitives that
      are not in the table (non-emissive, zero-area, or part of a sphere light).
    - `sphere_slot_of_triangle`: (N + S + K,) int32 slot of the sphere light a
      primitive belongs to, -1 for none (None when the scene has no sphere lights).
    - `n_area`, `n_point`, `n_directional`, `n_sphere`, `n_environment` (0 or 1):
      static slot counts per kind; slots are ordered area, point, directional,
      sphere, environment, so a kind's slots are a contiguous range (the
      environment's is the last).
    - `strategy`: static name of the strategy the table was built with.
    """

    kind: Int[Array, " L"]
    index: Int[Array, " L"]
    dist: DiscreteDistribution | None
    area_slot_of_triangle: Int[Array, " N"]
    n_area: int = dataclasses.field(metadata=dict(static=True))
    n_point: int = dataclasses.field(metadata=dict(static=True))
    n_directional: int = dataclasses.field(metadata=dict(static=True))
    strategy: str = dataclasses.field(metadata=dict(static=True))
    n_environment: int = dataclasses.field(default=0, metadata=dict(static=True))
    n_sphere: int = dataclasses.field(default=0, metadata=dict(static=True))
    sphere_slot_of_triangle: Int[Array, " N"] | None = None
    n_spot: int = dataclasses.field(default=0, metadata=dict(static=True))
    n_projector: int = dataclasses.field(default=0, metadata=dict(static=True))
    # How NEE samples the environment slot: "uniform", "importance" or "tessellated".
    environment_strategy: str = dataclasses.field(default="uniform", metadata=dict(static=True))
    # Area slots on analytic disks (the rest of n_area are triangles): NEE compiles
    # the triangle or the disk sampler only for a scene that has such lights.
    n_area_disks: int = dataclasses.field(default=0, metadata=dict(static=True))
    # Without the spots: the distribution over the other slots and their slot numbers.
    dist_other: DiscreteDistribution | None = None
    other_slots: Int[Array, " M"] | None = None

    @property
    def size(self) -> int:
        """Number of slots L (static); 0 when the scene has no NEE-able lights."""
        return (
            self.n_area + self.n_point + self.n_spot + self.n_projector + self.n_directional + self.n_sphere + self.n_environment
        )

    @property
    def spot_start(self) -> int:
        """First spot slot (static)."""
        return self.n_area + self.n_point

    def environment_pmf(self) -> Float[Array, ""]:
        """Selection probability of the environment slot (0 without one)."""
        if not self.n_environment:
            return jnp.float32(0.0)
        return self.pmf[self.size - 1]

    @property
    def pmf(self) -> Float[Array, " L"]:
        """(L,) selection probability of every slot."""
        if self.dist is None:
            return jnp.zeros((0,), jnp.float32)
        return self.dist.pmf


def _per_emitter_weights(emitters, geometry, kind: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Selection weights of ``uniform_emitter``: 1 per emitter, an emissive shape's
    1 split over its area slots by area (see the module docstring)."""
    w = np.ones(len(kind))
    area = np.flatnonzero(kind == AREA)
    if area.size:
        prim = index[area]
        owner = getattr(emitters, "area_emitter", None)
        # Without shape ids every primitive is its own emitter (weight 1 each).
        owner = prim if owner is None else np.asarray(owner)[prim]
        areas = primitive_areas(geometry)[prim]
        shape = np.unique(owner, return_inverse=True)[1]
        w[area] = areas / np.bincount(shape, weights=areas)[shape]
    return w


def build_light_table(
    emitters,
    geometry,
    strategy: Literal["power", "uniform", "uniform_emitter"] = "power",
    *,
    scene_radius: float | None = None,
    environment_strategy: str = "uniform",
) -> LightTable:
    """Build the light-selection table of a scene (host side, not jittable).

    **Arguments:**

    - `emitters`: the compiled scene's ``Emitters`` (``scene.emitters``).
    - `geometry`: the compiled scene's ``Geometry`` (``scene.geometry``).
    - `strategy`: ``"power"`` (proportional to estimated power), ``"uniform"`` (every
      slot alike) or ``"uniform_emitter"`` (every emitter alike, a shape's triangles
      by area).
    - `scene_radius`: override of the bounding-sphere radius used for directional
      lights' power.

    **Returns:** the :class:`LightTable`.  A scene without area, point or directional
    lights gets an empty table (``size == 0``, ``dist is None``); check ``size``
    statically before selecting.

    **Raises:** ``ValueError`` for an unknown strategy.
    """
    if strategy not in SELECTION_MODES:
        raise ValueError(f"unknown light selection strategy {strategy!r}; expected one of {SELECTION_MODES}")
    # Area slots index primitives: triangles, analytic spheres (never area slots of
    # their own: emissive spheres are sphere lights), analytic disks.
    n_primitives = len(primitive_areas(geometry))
    n_triangles = int(np.shape(geometry.vertices)[0])
    powers = light_power(emitters, geometry, scene_radius)
    kinds, indices, weights = [], [], []
    counts = {}
    for name in _SLOT_ORDER:
        code = LIGHT_KIND_NAMES.index(name)
        idx, power = powers.get(name, (np.zeros(0, np.int64), np.zeros(0)))
        counts[name] = len(idx)
        kinds.append(np.full(len(idx), code, np.int32))
        indices.append(idx.astype(np.int32))
        weights.append(power)
    kind = np.concatenate(kinds)
    index = np.concatenate(indices)
    w = np.concatenate(weights)

    slot_of_triangle = np.full(n_primitives, -1, np.int32)
    slot_of_triangle[index[kind == AREA]] = np.flatnonzero(kind == AREA).astype(np.int32)
    sphere_slot = None
    if counts["sphere"]:
        owner = np.asarray(emitters.sphere_of_triangle)
        slot_of_sphere = np.flatnonzero(kind == SPHERE)[np.argsort(index[kind == SPHERE])]
        sphere_slot = jnp.asarray(np.where(owner >= 0, slot_of_sphere[np.maximum(owner, 0)], -1), jnp.int32)

    dist = None
    dist_other, other_slots = None, None
    if kind.size:
        if strategy == "uniform" or not w.sum() > 0:
            w = np.ones_like(w)
        elif strategy == "uniform_emitter":
            w = _per_emitter_weights(emitters, geometry, kind, index)
        dist = build_discrete(w)
        if counts["spot"]:
            others = np.flatnonzero(kind != SPOT)
            if others.size:
                # Lights all of zero power still get a table: a value never changes the program.
                dist_other = build_discrete(w[others] if w[others].sum() > 0 else np.ones(others.size))
                other_slots = jnp.asarray(others, jnp.int32)
    return LightTable(
        kind=jnp.asarray(kind, jnp.int32),
        index=jnp.asarray(index, jnp.int32),
        dist=dist,
        area_slot_of_triangle=jnp.asarray(slot_of_triangle, jnp.int32),
        n_area=counts["area"],
        n_area_disks=int(np.count_nonzero(index[kind == AREA] >= n_triangles)),
        n_point=counts["point"],
        n_directional=counts["directional"],
        strategy=strategy,
        n_environment=counts["environment"],
        n_sphere=counts["sphere"],
        sphere_slot_of_triangle=sphere_slot,
        n_spot=counts["spot"],
        n_projector=counts["projector"],
        dist_other=dist_other,
        other_slots=other_slots,
        environment_strategy=environment_strategy,
    )


def select_light(
    table: LightTable, u: Float[ArrayLike, " n"]
) -> tuple[Int[Array, " n"], Float[Array, " n"], Float[Array, " n"]]:
    """Choose a light slot per sample.

    **Arguments:**

    - `table`: a non-empty :class:`LightTable`.
    - `u`: (n,) uniform samples in [0, 1).

    **Returns:** ``(slot, pmf, u_reused)``: (n,) int32 slots (look up
    ``table.kind[slot]`` and ``table.index[slot]``), (n,) their selection
    probabilities, and (n,) the remainder of `u`, uniform on [0, 1) given the choice
    (see :mod:`jaxrt.sampling.discrete`).

    **Raises:** ``ValueError`` (at trace time) for an empty table.
    """
    if table.dist is None:
        raise ValueError("the light table is empty (the scene has no lights)")
    return sample_discrete(table.dist, u)


def light_pmf(table: LightTable, slot: Int[ArrayLike, "..."]) -> Float[Array, "..."]:
    """Selection probability of slots, 0 for slot -1 (or any slot outside the table).

    **Arguments:**

    - `table`: the :class:`LightTable`.
    - `slot`: (...) int slots.

    **Returns:** (...) float32 probabilities.
    """
    slot = jnp.asarray(slot)
    if table.dist is None:
        return jnp.zeros(slot.shape, jnp.float32)
    return discrete_pmf(table.dist, slot)


def light_pmf_of_sphere_triangle(table: LightTable, triangle: Int[ArrayLike, "..."]) -> Float[Array, "..."]:
    """Probability that NEE chooses the sphere light a hit triangle belongs to (0
    for triangles of no sphere light); multiply by the cone density."""
    triangle = jnp.asarray(triangle)
    if table.sphere_slot_of_triangle is None:
        return jnp.zeros(triangle.shape, jnp.float32)
    n = table.sphere_slot_of_triangle.shape[0]
    valid = (triangle >= 0) & (triangle < n)
    slot = jnp.where(valid, table.sphere_slot_of_triangle[jnp.clip(triangle, 0, n - 1)], -1)
    return light_pmf(table, slot)


def light_pmf_of_triangle(table: LightTable, triangle: Int[ArrayLike, "..."]) -> Float[Array, "..."]:
    """Probability that NEE would have chosen the triangle a BSDF-sampled ray hit.

    This is the selection factor of the light-sampling pdf in MIS; multiply it by the
    area pdf converted to solid angle.

    **Arguments:**

    - `table`: the :class:`LightTable`.
    - `triangle`: (...) int primitive indices in ``[0, N + S + K)`` (a miss's -1
      gives 0).

    **Returns:** (...) float32 probabilities (0 for non-emissive triangles).
    """
    triangle = jnp.asarray(triangle)
    n = table.area_slot_of_triangle.shape[0]
    valid = (triangle >= 0) & (triangle < n)
    slot = jnp.where(valid, table.area_slot_of_triangle[jnp.clip(triangle, 0, n - 1)], -1)
    return light_pmf(table, slot)


# ------------------------------------------------------------------ spots in view
#
# A spot lights only the points inside its outer cone, so choosing it elsewhere
# wastes the sample.  With spots in the table the choice depends on the shading
# point x: slot l keeps its weight pmf(l) times m_l(x), where m_l(x) = 1 for every
# light but a spot, and for a spot 1 inside its outer cone and 0 outside, and the
# weights are renormalised by W(x) = sum_l pmf(l) m_l(x).  A spot is therefore never
# chosen where it contributes nothing, which is unbiased (its contribution there is
# exactly 0), and every other light's probability at x is pmf(l) / W(x): MIS weights
# of BSDF-sampled rays scale by :func:`selection_scale` at the vertex they left.


def _spot_weights(table: LightTable, emitters, x):
    """(n, S) weights pmf(s) m_s(x) of the spot slots, and (n,) W(x)."""
    start, n_spot = table.spot_start, table.n_spot
    pmf_spot = table.pmf[start : start + n_spot]
    to_x = x[:, None, :] - emitters.spot_position[None]
    dist = jnp.sqrt(jnp.maximum(dot(to_x, to_x), 1e-30))
    cos = dot(to_x, emitters.spot_direction[None]) / dist
    covered = cos > emitters.spot_cos_outer[None]
    w = jnp.where(covered, pmf_spot[None], 0.0)
    p_other = jnp.maximum(1.0 - jnp.sum(pmf_spot), 0.0) if table.dist_other is not None else 0.0
    return w, p_other + component_sum(w), p_other


def selection_scale(table: LightTable, emitters, x) -> Float[Array, " n"]:
    """1 / W(x) (n,): the factor by which the probability of choosing any non-spot
    light at points `x` (n, 3) exceeds its table pmf; 1 without spots."""
    if not table.n_spot:
        return jnp.ones(x.shape[0], jnp.float32)
    _, total, _ = _spot_weights(table, emitters, x)
    return jnp.where(total > 0, 1.0 / jnp.where(total > 0, total, 1.0), 0.0)


def select_light_at(table: LightTable, emitters, x, u):
    """Choose a light slot for shading points `x` (n, 3) with uniforms `u` (n,):
    ``(slot, pmf)``, where spots outside whose outer cone x lies are never chosen
    (see above).  Without spots this is :func:`select_light`."""
    if not table.n_spot:
        slot, pmf, _ = select_light(table, u)
        return slot, pmf
    w, total, p_other = _spot_weights(table, emitters, x)
    t = u * total
    choose_other = t < p_other
    if table.dist_other is not None:
        u_other = jnp.clip(t / jnp.maximum(p_other, 1e-30), 0.0, 1.0 - 2.0**-24)
        j_other, _, _ = sample_discrete(table.dist_other, u_other)
        slot_other = table.other_slots[j_other]
    else:
        slot_other = jnp.zeros_like(t, jnp.int32)
    cumulative = jnp.cumsum(w, axis=-1)
    j_spot = jnp.minimum(jnp.sum((cumulative <= (t - p_other)[:, None]).astype(jnp.int32), axis=-1), table.n_spot - 1)
    slot_spot = table.spot_start + j_spot
    slot = jnp.where(choose_other, slot_other, slot_spot)
    weight = jnp.where(choose_other, table.pmf[slot_other], jnp.take_along_axis(w, j_spot[:, None], axis=1)[:, 0])
    pmf = jnp.where(total > 0, weight / jnp.where(total > 0, total, 1.0), 0.0)
    return slot, pmf
