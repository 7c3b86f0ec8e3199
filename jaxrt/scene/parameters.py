"""A compiled scene's continuous parameters by name: read them, and put new values into
the scene pytree inside a jitted, differentiated function.

Names are the key paths ``--set`` takes (``emitters[0].intensity``,
``shapes[1].emitter.radiance``, ``materials.white.reflectance``).  A scene imported
from Mitsuba XML also names them ``ID.NAME`` by the element's ``id`` and the XML
parameter's name (``bulb.position``, ``lamp.radiance``, ``spot.cutoff_angle``), and
accepts Mitsuba's own ``mi.traverse`` names (``bulb.intensity.value``,
``light.emitter.radiance.value``, ``white.reflectance.value``).

=========================  ==========  ============================================
parameter                  shape       unit, range
=========================  ==========  ============================================
point ``position``         (3,)        world units
point ``intensity``        (3,)        W/sr per channel, >= 0 (scales an IES profile)
spot ``position``          (3,)        world units
spot ``direction``         (3,)        any non-zero length (normalised inside; turns an IES profile too)
spot ``intensity``         (3,)        W/sr on the axis, >= 0 (scales an IES profile)
spot ``outer_angle``       ()          degrees, (0, 180) (Mitsuba's ``cutoff_angle``)
spot ``inner_angle``       ()          degrees, below outer (Mitsuba's ``beam_width``)
projector ``intensity``    (3,)        scale of the slide's radiance, >= 0
directional ``direction``  (3,)        the way light travels (normalised inside)
directional ``irradiance`` (3,)        W/m^2, >= 0
area ``radiance``          (3,)        W/(sr m^2), >= 0, every primitive of the shape
constant ``radiance``      (3,)        W/(sr m^2), >= 0
envmap ``scale``           (3,)        factor on the map's radiance, >= 0
envmap ``rotation``        ()          degrees about the map's up axis (0 as loaded)
skybox ``scale``           (3,)        factor on the cube map's radiance, >= 0
material ``reflectance``   (3,)        diffuse and plastic, [0, 1], untextured only
material ``roughness``     ()          rough conductors and jaxrt-model plastics
=========================  ==========  ============================================

Derived arrays are recomputed from the new values (a spot's cosines and radians, a
unit direction, a profiled spot's IES frame, the environment's rotation).
Host-built tables stay as they were built: the light-selection weights
(:mod:`jaxrt.lights.selection`) and the environment's importance-sampling tables
(:mod:`jaxrt.lights.envmap`, :mod:`jaxrt.lights.tessellated_sky`).  Any positive
selection or sampling density gives an unbiased estimate, so stale tables cost
variance, not correctness (``tests/test_parameters.py`` shows it), as long as no light that was black when
the tables were built starts emitting: a zero-weight light is never sampled by
next event estimation.  Likewise a material's static choices (a mirror stays a
mirror) are fixed at load, so a roughness cannot cross
:data:`jaxrt.bsdfs.conductor.SMOOTH_ROUGHNESS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.bsdfs.conductor import SMOOTH_ROUGHNESS
from jaxrt.errors import JaxrtInputError
from jaxrt.lights.ies import c0_reference, ies_frame
from jaxrt.scene.description import TextureDesc
from jaxrt.scene.types import CompiledScene, Scene

__all__ = ["Parameter", "parameter_table", "parameters", "resolve", "with_parameters"]


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One named scene parameter.

    - `name`: its canonical name; `aliases`: other names that mean it.
    - `shape`: the value's shape; `unit`: what it measures.
    - `lower`, `upper`: the range a value must lie in (inclusive; None: unbounded).
    - `positive`: a scale that is never negative (a fit optimises its logarithm).
    - `get(scene)`: the current value; `put(scene, value)`: the scene with that value.
    - `emitter`: the parameter belongs to a light.
    """

    name: str
    aliases: tuple[str, ...]
    shape: tuple[int, ...]
    unit: str
    lower: float | None
    upper: float | None
    positive: bool
    get: Callable[[Scene], jax.Array] = dataclasses.field(repr=False, compare=False)
    put: Callable[[Scene, jax.Array], Scene] = dataclasses.field(repr=False, compare=False)
    emitter: bool = False  # a light's parameter (not a material's)


def _emitters(scene: Scene, **fields) -> Scene:
    return dataclasses.replace(scene, emitters=dataclasses.replace(scene.emitters, **fields))


def _set_row(array: jax.Array, row, value: jax.Array) -> jax.Array:
    return array.at[row].set(jnp.asarray(value, array.dtype))


def _unit(v: jax.Array) -> jax.Array:
    return v / jnp.sqrt(jnp.sum(v * v))


def _rotation_about_y(degrees: jax.Array) -> jax.Array:
    a = jnp.deg2rad(degrees)
    c, s = jnp.cos(a), jnp.sin(a)
    zero, one = jnp.zeros_like(a), jnp.ones_like(a)
    return jnp.stack([jnp.stack([c, zero, s]), jnp.stack([zero, one, zero]), jnp.stack([-s, zero, c])])


class _Builder:
    """Collects the parameters of one compiled scene, with their names."""

    def __init__(self, compiled: CompiledScene):
        self.compiled = compiled
        self.ids = dict(getattr(compiled.description, "ids", {}) or {})
        self.out: list[Parameter] = []

    def add(self, key: str, name: str, shape, unit, get, put, *, lower=None, upper=None, positive=False,
            xml_name: str | None = None, traverse_value: bool = False):
        """`key`: the element's key path (``emitters[0]``); `name`: the parameter's
        key in the YAML format; `xml_name`: its Mitsuba XML name, if it differs."""
        canonical = f"{key}.{name}"
        aliases = []
        element = self.ids.get(key)
        if element is not None:
            xml = xml_name or name
            aliases.append(f"{element}.{xml}")
            if traverse_value:
                aliases.append(f"{element}.{xml}.value")
            if key.startswith("materials."):
                # Mitsuba names a two-sided BSDF's parameters through its inner one.
                aliases += [f"{element}.brdf_0.{xml}"] + ([f"{element}.brdf_0.{xml}.value"] if traverse_value else [])
        if key.endswith(".emitter"):
            shape_id = self.ids.get(key[: -len(".emitter")])
            if shape_id is not None:
                aliases += [f"{shape_id}.emitter.{name}", f"{shape_id}.emitter.{name}.value"]
        # An XML scene is named by its ids first: that is what its author wrote.
        names = aliases + [canonical] if element is not None else [canonical] + aliases
        emitter = key.startswith("emitters[") or key.endswith(".emitter")
        self.out.append(Parameter(names[0], tuple(dict.fromkeys(names[1:])), tuple(shape), unit, lower, upper,
                                  positive, get, put, emitter))


def _refuse_frozen_sky(s, v):
    """The `put` of an environment parameter when the NEE light is the tessellated
    sky's triangle averages, computed once at load: a new value would reach only the
    BSDF samples that escape, so it is refused (when the fit or render is traced)."""
    raise JaxrtInputError(
        "the environment's parameters cannot change under env_sampling: tessellated_average (its light for "
        "NEE is the triangle averages computed at load); use env_sampling: tessellated or importance",
        key="integrator.env_sampling",
    )


def _emitter_parameters(b: _Builder) -> None:
    desc, em = b.compiled.description, b.compiled.scene.emitters
    lights = b.compiled.scene.lights
    frozen_sky = lights is not None and lights.environment_strategy == "tessellated_average"
    sky_put = (lambda put: _refuse_frozen_sky) if frozen_sky else (lambda put: put)
    rows: dict[str, int] = {}
    for e in desc.emitters:
        row = rows.get(e.kind, 0)
        rows[e.kind] = row + 1
        key = e.key
        if e.kind == "point":
            b.add(key, "position", (3,), "world units",
                  lambda s, r=row: s.emitters.point_position[r],
                  lambda s, v, r=row: _emitters(s, point_position=_set_row(s.emitters.point_position, r, v)))
            b.add(key, "intensity", (3,), "W/sr", lambda s, r=row: s.emitters.point_intensity[r],
                  lambda s, v, r=row: _emitters(s, point_intensity=_set_row(s.emitters.point_intensity, r, v)),
                  lower=0.0, positive=True, traverse_value=True)
        elif e.kind == "spot":
            b.add(key, "position", (3,), "world units", lambda s, r=row: s.emitters.spot_position[r],
                  lambda s, v, r=row: _emitters(s, spot_position=_set_row(s.emitters.spot_position, r, v)))

            def put_direction(s, v, r=row, e=e):
                axis = _unit(v)
                if "ies" not in e.params:
                    return _emitters(s, spot_direction=_set_row(s.emitters.spot_direction, r, axis))
                # The profile's nadir follows the axis; C = 0 stays projected from the
                # world axis chosen at load, so the frame turns smoothly with it.
                reference = jnp.asarray(c0_reference(e.params["direction"]), jnp.float32)
                frame = ies_frame(axis, jnp.float32(e.params["ies_rotation"]), reference, xp=jnp)
                return _emitters(s, spot_direction=_set_row(s.emitters.spot_direction, r, axis),
                                 spot_ies_frame=_set_row(s.emitters.spot_ies_frame, r, frame))

            b.add(key, "direction", (3,), "direction (normalised)", lambda s, r=row: s.emitters.spot_direction[r],
                  put_direction)
            b.add(key, "intensity", (3,), "W/sr", lambda s, r=row: s.emitters.spot_intensity[r],
                  lambda s, v, r=row: _emitters(s, spot_intensity=_set_row(s.emitters.spot_intensity, r, v)),
                  lower=0.0, positive=True, traverse_value=True)

            def put_outer(s, v, r=row):
                rad = jnp.deg2rad(v)
                return _emitters(s, spot_outer=_set_row(s.emitters.spot_outer, r, rad),
                                 spot_cos_outer=_set_row(s.emitters.spot_cos_outer, r, jnp.cos(rad)))

            def put_inner(s, v, r=row):
                rad = jnp.deg2rad(v)
                return _emitters(s, spot_inner=_set_row(s.emitters.spot_inner, r, rad),
                                 spot_cos_inner=_set_row(s.emitters.spot_cos_inner, r, jnp.cos(rad)))

            b.add(key, "outer_angle", (), "degrees", lambda s, r=row: jnp.rad2deg(s.emitters.spot_outer[r]), put_outer,
                  lower=0.0, upper=180.0, xml_name="cutoff_angle")
            b.add(key, "inner_angle", (), "degrees", lambda s, r=row: jnp.rad2deg(s.emitters.spot_inner[r]), put_inner,
                  lower=0.0, upper=180.0, xml_name="beam_width")
        elif e.kind == "projector":
            def put_projector(s, v, r=row):
                projectors = list(s.emitters.projectors)
                projectors[r] = dataclasses.replace(projectors[r], intensity=jnp.asarray(v, jnp.float32))
                return _emitters(s, projectors=tuple(projectors))

            b.add(key, "intensity", (3,), "factor", lambda s, r=row: s.emitters.projectors[r].intensity, put_projector,
                  lower=0.0, positive=True, traverse_value=True)
        elif e.kind == "directional":
            b.add(key, "direction", (3,), "direction (normalised)",
                  lambda s, r=row: s.emitters.directional_direction[r],
                  lambda s, v, r=row: _emitters(
                      s, directional_direction=_set_row(s.emitters.directional_direction, r, _unit(v))))
            b.add(key, "irradiance", (3,), "W/m^2", lambda s, r=row: s.emitters.directional_irradiance[r],
                  lambda s, v, r=row: _emitters(
                      s, directional_irradiance=_set_row(s.emitters.directional_irradiance, r, v)),
                  lower=0.0, positive=True, traverse_value=True)
        elif e.kind == "constant":
            b.add(key, "radiance", (3,), "W/(sr m^2)", lambda s: s.emitters.constant_radiance,
                  lambda s, v: _emitters(s, constant_radiance=jnp.asarray(v, jnp.float32)),
                  lower=0.0, positive=True, traverse_value=True)
        elif e.kind == "envmap":
            loaded = em.envmap.to_world

            def put_scale(s, v):
                return _emitters(s, envmap=dataclasses.replace(s.emitters.envmap, scale=jnp.asarray(v, jnp.float32)))

            def put_rotation(s, v, loaded=loaded):
                # About the map's own up axis (+y of its frame), from the pose it was loaded in.
                to_world = loaded @ _rotation_about_y(jnp.asarray(v, jnp.float32))
                return _emitters(s, envmap=dataclasses.replace(s.emitters.envmap, to_world=to_world))

            b.add(key, "scale", (3,), "factor", lambda s: s.emitters.envmap.scale, sky_put(put_scale), lower=0.0,
                  positive=True)
            b.add(key, "rotation", (), "degrees", lambda s: jnp.float32(0.0), sky_put(put_rotation))

            def put_texels(s, v):
                return _emitters(s, envmap=dataclasses.replace(s.emitters.envmap, image=jnp.asarray(v, jnp.float32)))

            # Many scalars (H x W x 3): a fit differentiates them in reverse mode.
            b.add(key, "texels", tuple(em.envmap.image.shape), "W/(sr m^2), before scale",
                  lambda s: s.emitters.envmap.image, sky_put(put_texels), lower=0.0, positive=True, xml_name="data")
        elif e.kind == "skybox":
            def put_sky_scale(s, v):
                return _emitters(s, skybox=dataclasses.replace(s.emitters.skybox, scale=jnp.asarray(v, jnp.float32)))

            b.add(key, "scale", (3,), "factor", lambda s: jnp.broadcast_to(s.emitters.skybox.scale, (3,)),
                  sky_put(put_sky_scale), lower=0.0, positive=True)


def _primitive_ranges(compiled: CompiledScene) -> dict[str, tuple[int, int]]:
    """Each shape's primitives, by key path: the compiler's order (triangle meshes,
    then analytic spheres, then analytic disks; one primitive per analytic shape)."""
    meshes = compiled.description.meshes
    order = [m for m in meshes if not m.analytic]
    order += [m for m in meshes if m.analytic and m.disk is None] + [m for m in meshes if m.analytic and m.disk is not None]
    # A scene of analytic shapes only gets one degenerate placeholder triangle first.
    start = 1 if order and not any(len(m.faces) for m in order if not m.analytic) else 0
    out = {}
    for m in order:
        n = 1 if m.analytic else len(m.faces)
        out[m.key] = (start, start + n)
        start += n
    return out


def _area_parameters(b: _Builder) -> None:
    ranges = _primitive_ranges(b.compiled)
    for m in b.compiled.description.meshes:
        if m.emitter is None:
            continue
        lo, hi = ranges[m.key]

        def put(s, v, lo=lo, hi=hi):
            rows = s.emitters.area_radiance
            value = jnp.broadcast_to(jnp.asarray(v, rows.dtype), (hi - lo, 3))
            return _emitters(s, area_radiance=rows.at[lo:hi].set(value))

        b.add(f"{m.key}.emitter", "radiance", (3,), "W/(sr m^2)", lambda s, lo=lo: s.emitters.area_radiance[lo],
              put, lower=0.0, positive=True, traverse_value=True)


def _material_parameters(b: _Builder) -> None:
    desc = b.compiled.description
    for row, (name, mat) in enumerate(desc.materials.items()):
        key = f"materials.{name}"

        def getter(kind, param, row=row):
            return lambda s: s.materials.params[kind][param][row]

        def putter(kind, param, row=row):
            def put(s, v):
                params = dict(s.materials.params)
                params[kind] = dict(params[kind], **{param: _set_row(params[kind][param], row, v)})
                return dataclasses.replace(s, materials=dataclasses.replace(s.materials, params=params))
            return put

        if mat.kind in ("diffuse", "plastic") and not isinstance(mat.params["reflectance"], TextureDesc):
            b.add(key, "reflectance", (3,), "albedo", getter(mat.kind, "reflectance"), putter(mat.kind, "reflectance"),
                  lower=0.0, upper=1.0, traverse_value=True)
        rough = float(mat.params.get("roughness", 0.0)) >= SMOOTH_ROUGHNESS
        if rough and (mat.kind == "conductor" or (mat.kind == "plastic" and mat.params.get("model") != "mitsuba")):
            b.add(key, "roughness", (), "GGX / Beckmann alpha", getter(mat.kind, "roughness"),
                  putter(mat.kind, "roughness"), lower=SMOOTH_ROUGHNESS, upper=1.0, xml_name="alpha")


def parameter_table(compiled: CompiledScene) -> dict[str, Parameter]:
    """Every continuous parameter of `compiled`, by canonical name (host side)."""
    b = _Builder(compiled)
    _emitter_parameters(b)
    _area_parameters(b)
    _material_parameters(b)
    return {p.name: p for p in b.out}


def resolve(table: Mapping[str, Parameter], name: str, *, where: str = "") -> Parameter:
    """The parameter `name` (canonical or an alias) names; an unknown name raises
    :class:`~jaxrt.errors.JaxrtInputError` listing the names the scene has."""
    if name in table:
        return table[name]
    for p in table.values():
        if name in p.aliases:
            return p
    known = ", ".join(table) or "none"
    raise JaxrtInputError(f"unknown scene parameter {name!r}; this scene has: {known}", file=None,
                          key=where or name)


def parameters(compiled: CompiledScene) -> dict[str, jax.Array]:
    """The current value of every continuous parameter of `compiled`, by canonical
    name (see the module docstring for names, shapes and units)."""
    return {name: p.get(compiled.scene) for name, p in parameter_table(compiled).items()}


def with_parameters(
    compiled: CompiledScene, values: Mapping[str, jax.Array], scene: Scene | None = None
) -> Scene:
    """The scene pytree with `values` (name or alias -> array) put in: pure, jittable
    and differentiable in the values, and the compiled render program is reused.

    `scene` is the pytree to start from (default ``compiled.scene``); inside a jitted
    function pass the scene as an argument, so its arrays are not baked into the
    program.  Derived arrays are recomputed; the host-built sampling tables are not
    (see the module docstring).  A value of the wrong shape raises
    :class:`~jaxrt.errors.JaxrtInputError` naming the parameter.
    """
    table = parameter_table(compiled)
    scene = compiled.scene if scene is None else scene
    for name, value in values.items():
        p = resolve(table, name)
        value = jnp.asarray(value, jnp.float32)
        if value.shape != p.shape:
            if value.shape in ((), (3,)) and p.shape[-1:] == (3,):
                value = jnp.broadcast_to(value, p.shape)
            else:
                raise JaxrtInputError(f"expected shape {p.shape} for {p.name}, got {value.shape}", file=None, key=name)
        scene = p.put(scene, value)
    return scene


def check_in_range(p: Parameter, value, key: str) -> None:
    """Refuse a host value outside the parameter's range (naming `key`)."""
    v = np.asarray(value, np.float64)
    if not np.all(np.isfinite(v)):
        raise JaxrtInputError(f"{p.name} must be finite, got {v.tolist()}", file=None, key=key)
    if p.lower is not None and np.any(v < p.lower):
        raise JaxrtInputError(f"{p.name} must be >= {p.lower:g} ({p.unit}), got {v.tolist()}", file=None, key=key)
    if p.upper is not None and np.any(v > p.upper):
        raise JaxrtInputError(f"{p.name} must be <= {p.upper:g} ({p.unit}), got {v.tolist()}", file=None, key=key)
    if p.name.endswith("direction") and not np.linalg.norm(v) > 0:
        raise JaxrtInputError(f"{p.name} must be a non-zero vector", file=None, key=key)
