"""The one light-sampling entry point of next event estimation: choose a light from
the scene's light table (:mod:`jaxrt.lights.selection`) and sample a point or
direction on it, whatever its kind: area triangles and disks, point lights and spots
(with IES profiles), projectors, directional lights, sphere lights (by the cone they
subtend) and the environment.  Only the kinds the table holds are traced."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
from jax import lax

from jaxrt.float_error import triangle_point_error
from jaxrt.lights.area import area_to_solid_angle_pdf, sample_triangle
from jaxrt.lights.disk import sample_disk
from jaxrt.lights.environment import sample_environment
from jaxrt.lights.ies import profile_candela
from jaxrt.lights.projector import projector_intensity
from jaxrt.lights.selection import AREA, DIRECTIONAL, ENVIRONMENT, POINT, PROJECTOR, SPHERE, SPOT, select_light_at
from jaxrt.lights.sphere import sample_sphere_cone
from jaxrt.lights.spot import spot_falloff
from jaxrt.sampling.rng import Purpose, Streams
from jaxrt.scene.types import Scene, SceneSpec
from jaxrt.vecmath import dot
from jaxrt.xla.fusion import materialize

__all__ = ["LightSample", "sample_light"]


@dataclasses.dataclass(frozen=True)
class LightSample:
    """NEE's light sample at each hit point (all (n,) or (n, 3)): the chosen table
    slot's kind flags and `index`, its selection `pmf`, the `radiance` (area) or
    intensity / irradiance (delta lights) arriving, the solid-angle `density` (1 for
    delta lights) and the one its MIS weight uses (`density_mis`), the `distance`
    and world `direction` towards it, and for area lights `light_end` (point, error
    bound, normal)."""

    radiance: jax.Array
    density: jax.Array
    density_mis: jax.Array
    distance: jax.Array
    direction: jax.Array
    pmf: jax.Array
    index: jax.Array
    is_area: jax.Array
    is_env: jax.Array
    is_sphere: jax.Array
    light_end: tuple | None


def sample_light(scene: Scene, spec: SceneSpec, si, streams: Streams, sample, bounce, pixels) -> LightSample | None:
    """NEE's first half: choose a light and a point or direction on it for each hit
    point `si` (a :class:`~jaxrt.integrators.surface.Interaction`); None in a scene
    without lights.  The uniforms come from `streams` for (`sample`, `bounce`,
    `pixels`) under the light purposes of :class:`~jaxrt.sampling.rng.Purpose`.  The
    path vertex evaluates the BSDF towards it with its own BSDF sample, in one pass
    over the material kinds, and traces the shadow ray
    (:func:`jaxrt.integrators.path.path_vertex`)."""
    table = scene.lights
    if table is None or table.size == 0:
        return None
    n = si.p.shape[0]
    u_sel = streams.uniforms(sample, bounce, Purpose.LIGHT_SELECT, pixels, 1)[:, 0]
    u_pt = streams.uniforms(sample, bounce, Purpose.LIGHT_POINT, pixels, 2)
    slot, pmf = select_light_at(table, scene.emitters, si.p, u_sel)
    kind = table.kind[slot]
    index = table.index[slot]
    emitters = scene.emitters
    radiance = jnp.zeros((n, 3))  # radiance (area) or intensity / irradiance (delta lights)
    density = jnp.ones(n)  # solid-angle density (area) or 1 (delta lights), before selection
    distance = jnp.full(n, jnp.inf)
    direction = jnp.zeros((n, 3))
    is_area = kind == AREA
    light_end = None  # (point, error bound, normal) of area-light samples
    if table.n_area:
        with jax.named_scope("emitter.area"):
            geo = scene.geometry
            # Only the samplers the scene's area lights need: triangles, and analytic
            # disks (the area slots past the triangles and spheres).
            on_triangles = table.n_area > table.n_area_disks
            if on_triangles:
                tri = geo.vertices[jnp.minimum(index, spec.n_triangles - 1)]
                pa, na, pdf_area = sample_triangle(tri, u_pt)
                pa_error = triangle_point_error(lax.stop_gradient(tri), pa)
            if table.n_area_disks:
                first_disk = spec.n_triangles + spec.n_spheres
                k = jnp.clip(index - first_disk, 0, spec.n_disks - 1)
                disk_sample = sample_disk(geo.disk_center[k], geo.disk_axes[k], u_pt)
                if on_triangles:
                    on_disk = index >= first_disk
                    pa, na, pdf_area, pa_error = (
                        jnp.where(on_disk if a.ndim == 1 else on_disk[:, None], a, b)
                        for a, b in zip(disk_sample, (pa, na, pdf_area, pa_error))
                    )
                else:
                    pa, na, pdf_area, pa_error = disk_sample
            pa, pdf_area = lax.stop_gradient(pa), lax.stop_gradient(pdf_area)
            light_end = (pa, lax.stop_gradient(pa_error), lax.stop_gradient(na))
            to_light = pa - si.p
            d2 = dot(to_light, to_light)
            dist = jnp.sqrt(jnp.where(d2 > 0, d2, 1.0))
            wl = to_light / dist[:, None]
            # One-sided emitters shine towards their front (the winding's normal).
            front = dot(na, wl) < 0
            le = emitters.area_radiance[index]
            le = jnp.where((front | emitters.area_two_sided[index])[:, None], le, 0.0)
            pdf_sa = area_to_solid_angle_pdf(pdf_area, si.p, pa, na)
            radiance = jnp.where(is_area[:, None], le, radiance)
            density = jnp.where(is_area, pdf_sa, density)
            distance = jnp.where(is_area, dist, distance)
            direction = jnp.where(is_area[:, None], wl, direction)
    def positional(selected, position, intensity_along):
        """A delta light at `position` (n, 3) for the `selected` lanes: radiance
        intensity / d^2, the light's distance and the direction towards it;
        `intensity_along(w)` gives the intensity (n, 3) the light sends along w
        (from the light towards the shading point)."""
        nonlocal radiance, distance, direction
        to_light = position - si.p
        d2 = dot(to_light, to_light)
        dist = jnp.sqrt(jnp.where(d2 > 0, d2, 1.0))
        wl = to_light / dist[:, None]
        le = intensity_along(-wl) / jnp.where(d2 > 0, d2, 1.0)[:, None]
        radiance = jnp.where(selected[:, None], le, radiance)
        distance = jnp.where(selected, dist, distance)
        direction = jnp.where(selected[:, None], wl, direction)

    if table.n_point:
        with jax.named_scope("emitter.point"):
            j = jnp.minimum(index, emitters.point_position.shape[0] - 1)

            def point_intensity(w):
                intensity = emitters.point_intensity[j]
                if emitters.point_ies is None:
                    return intensity
                with jax.named_scope("emitter.ies"):
                    profile = profile_candela(emitters.point_ies, emitters.point_ies_frame, j, w)
                    return intensity * profile[:, None]

            positional(kind == POINT, emitters.point_position[j], point_intensity)
    if table.n_spot:
        with jax.named_scope("emitter.spot"):
            j = jnp.clip(index, 0, emitters.spot_position.shape[0] - 1)

            def spot_intensity(w):
                falloff = spot_falloff(
                    dot(w, emitters.spot_direction[j]),
                    emitters.spot_cos_inner[j],
                    emitters.spot_cos_outer[j],
                    emitters.spot_inner[j],
                    emitters.spot_outer[j],
                    emitters.spot_falloff[j],
                )
                if emitters.spot_ies is None:
                    return emitters.spot_intensity[j] * falloff[:, None]
                with jax.named_scope("emitter.ies"):
                    # As a luminaire is measured: the profile's candela, times the cone.
                    profile = profile_candela(emitters.spot_ies, emitters.spot_ies_frame, j, w)
                    return emitters.spot_intensity[j] * (profile * falloff)[:, None]

            positional(kind == SPOT, emitters.spot_position[j], spot_intensity)
    if table.n_projector:
        with jax.named_scope("emitter.projector"):
            for j, proj in enumerate(emitters.projectors):
                positional((kind == PROJECTOR) & (index == j), proj.position, functools.partial(projector_intensity, proj))
    if table.n_directional:
        with jax.named_scope("emitter.directional"):
            is_dir = kind == DIRECTIONAL
            j = jnp.minimum(index, emitters.directional_direction.shape[0] - 1)
            radiance = jnp.where(is_dir[:, None], emitters.directional_irradiance[j], radiance)
            direction = jnp.where(is_dir[:, None], -emitters.directional_direction[j], direction)
            distance = jnp.where(is_dir, jnp.inf, distance)

    is_sphere = kind == SPHERE
    if table.n_sphere:
        with jax.named_scope("emitter.sphere"):
            j = jnp.clip(index, 0, emitters.sphere_radius.shape[0] - 1)
            wl, pdf_sa = sample_sphere_cone(si.p, emitters.sphere_center[j], emitters.sphere_radius[j], u_pt)
            # The radiance is that of the triangle the shadow ray reaches (below).
            radiance = jnp.where(is_sphere[:, None], 1.0, radiance)
            density = jnp.where(is_sphere, lax.stop_gradient(pdf_sa), density)
            distance = jnp.where(is_sphere, jnp.inf, distance)
            direction = jnp.where(is_sphere[:, None], lax.stop_gradient(wl), direction)
    is_env = kind == ENVIRONMENT
    density_mis = None
    if table.n_environment:
        with jax.named_scope("emitter.environment"):
            u_choice = streams.uniforms(sample, bounce, Purpose.LIGHT_COMPONENT, pixels, 1)[:, 0]
            wl, le, pdf_sa, pdf_mis = sample_environment(emitters, table.environment_strategy, u_pt, u_choice)
            radiance = jnp.where(is_env[:, None], le, radiance)
            density_mis = jnp.where(is_env, lax.stop_gradient(pdf_mis), density)
            density = jnp.where(is_env, pdf_sa, density)
            distance = jnp.where(is_env, jnp.inf, distance)
            direction = jnp.where(is_env[:, None], wl, direction)

    # The light sample as buffers: it feeds the BSDF, the MIS weight, the shadow ray
    # and the contribution, and XLA copies its long elementwise chain into each.
    radiance, density, distance, direction, density_mis, light_end = materialize(
        (radiance, density, distance, direction, density_mis, light_end)
    )
    return LightSample(
        radiance, density, density_mis, distance, direction, pmf, index, is_area, is_env, is_sphere, light_end
    )
