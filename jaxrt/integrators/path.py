"""The path tracer: next event estimation combined with BSDF sampling by MIS, and
Russian roulette, as stages over a batch of paths.

One bounce is a fixed sequence of pure stages over the whole batch, with an `active`
mask (finished paths are masked, never compacted): intersect -> add emission found
by the BSDF-sampled ray (MIS-weighted) or the environment -> next event estimation
with a shadow ray (MIS-weighted) -> BSDF sampling -> Russian roulette -> next ray.
The bounce runs in a `fori_loop` up to ``spec.max_depth`` path segments (Mitsuba's
convention: 1 = only emitters seen directly, 2 = direct lighting).

Strategies (MIS heuristic, RR policy) are integer codes in ``scene.integrator``
(:mod:`jaxrt.integrators.strategies`), so comparing them does not recompile.  Every
random number is derived per (pixel, sample, bounce, purpose)
(:mod:`jaxrt.sampling.rng`), so two strategies rendered with one seed draw the same
numbers for the same decisions.

Lights: NEE samples area triangles, point and directional lights from the scene's
light table (:mod:`jaxrt.lights`); the constant environment is reached by BSDF
sampling only (its own sampler arrives with the environment lights).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jax import lax

from jaxrt.bvh.traverse import closest_hit, occluded
from jaxrt.integrators.bsdf_dispatch import eval_bsdf, sample_bsdf
from jaxrt.integrators.strategies import mis_weight, survival_probability
from jaxrt.integrators.surface import background, emitted, interaction, spawn_offset
from jaxrt.lights import AREA, POINT, light_pmf_of_triangle, sample_triangle, select_light
from jaxrt.lights.area import area_to_solid_angle_pdf, triangle_area
from jaxrt.materials import albedo
from jaxrt.sampling.rng import Purpose, uniforms
from jaxrt.sampling.warp import to_local, to_world
from jaxrt.scene.compile import Scene, SceneSpec
from jaxrt.vecmath import dot

# Shadow rays stop this fraction short of the light so they do not hit it.
_SHADOW_SHORTEN = 1.0 - 2.0**-12


def _nee(scene: Scene, spec: SceneSpec, si, frame_n, wi_local, key, sample, bounce, pixels, valid):
    """Next event estimation at the hit points: ``(contribution (n, 3), rays (n,))``,
    the light's radiance times the BSDF, the MIS weight and visibility, over the
    sampling density (selection included)."""
    table = scene.lights
    n = si.p.shape[0]
    if table is None or table.size == 0:
        return jnp.zeros((n, 3)), jnp.zeros(n, jnp.int32)
    u_sel = uniforms(key, sample, bounce, Purpose.LIGHT_SELECT, pixels, 1)[:, 0]
    u_pt = uniforms(key, sample, bounce, Purpose.LIGHT_POINT, pixels, 2)
    slot, pmf, _ = select_light(table, u_sel)
    kind = table.kind[slot]
    index = table.index[slot]
    emitters = scene.emitters
    radiance = jnp.zeros((n, 3))  # radiance (area) or intensity / irradiance (delta lights)
    density = jnp.ones(n)  # solid-angle density (area) or 1 (delta lights), before selection
    distance = jnp.full(n, jnp.inf)
    direction = jnp.zeros((n, 3))
    is_area = kind == AREA
    if table.n_area:
        with jax.named_scope("emitter.area"):
            tri = scene.geometry.vertices[index]
            pa, na, pdf_area = sample_triangle(tri, u_pt)
            pa, pdf_area = lax.stop_gradient(pa), lax.stop_gradient(pdf_area)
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
    if table.n_point:
        with jax.named_scope("emitter.point"):
            is_point = kind == POINT
            pos = emitters.point_position[jnp.minimum(index, emitters.point_position.shape[0] - 1)]
            to_light = pos - si.p
            d2 = dot(to_light, to_light)
            dist = jnp.sqrt(jnp.where(d2 > 0, d2, 1.0))
            intensity = emitters.point_intensity[jnp.minimum(index, emitters.point_intensity.shape[0] - 1)]
            radiance = jnp.where(is_point[:, None], intensity / jnp.where(d2 > 0, d2, 1.0)[:, None], radiance)
            distance = jnp.where(is_point, dist, distance)
            direction = jnp.where(is_point[:, None], to_light / dist[:, None], direction)
    if table.n_directional:
        with jax.named_scope("emitter.directional"):
            is_dir = (kind != AREA) & (kind != POINT)
            j = jnp.minimum(index, emitters.directional_direction.shape[0] - 1)
            radiance = jnp.where(is_dir[:, None], emitters.directional_irradiance[j], radiance)
            direction = jnp.where(is_dir[:, None], -emitters.directional_direction[j], direction)
            distance = jnp.where(is_dir, jnp.inf, distance)

    wo_local = to_local(direction, frame_n)
    f, pdf_bsdf = eval_bsdf(scene, spec, si.material, si.uv, wi_local, wo_local)
    density = lax.stop_gradient(density)
    p_nee = pmf * density
    w = mis_weight(scene.integrator["mis"], scene.integrator["mis_beta"], p_nee, jnp.where(is_area, pdf_bsdf, 0.0), True)
    usable = valid & (p_nee > 0) & jnp.any(f > 0, axis=-1) & jnp.any(radiance > 0, axis=-1) & (w > 0)
    # Shadow ray from the side of the surface the light is on.
    side = jnp.where(dot(direction, si.ng) >= 0, 1.0, -1.0)[:, None]
    origin = si.p + side * si.ng * spawn_offset(si)
    t_max = jnp.where(usable, distance * _SHADOW_SHORTEN, -jnp.inf)
    blocked = occluded(scene.bvh, lax.stop_gradient(origin), lax.stop_gradient(direction), 0.0, t_max)
    scale = jnp.where(usable & ~blocked, w / jnp.where(p_nee > 0, p_nee, 1.0), 0.0)
    return f * radiance * scale[:, None], usable.astype(jnp.int32)


def path_radiance(scene: Scene, spec: SceneSpec, key, sample, pixels, origins, directions, t_min):
    """Radiance estimates (n, 3) of camera rays, and counters ``{"rays",
    "rr_terminated"}`` (rays traced, paths ended by Russian roulette)."""
    n = origins.shape[0]
    params = scene.integrator
    table = scene.lights

    def bounce(b, state):
        o, d, tmin, throughput, radiance, active, prev_pdf, prev_delta, eta_scale, rays, rr_dead = state
        hit = closest_hit(scene.bvh, lax.stop_gradient(o), lax.stop_gradient(d), tmin, jnp.where(active, jnp.inf, -jnp.inf))
        rays = rays + jnp.sum(active)
        si = interaction(scene, spec, hit, d)
        found = active & si.valid
        escaped = active & ~si.valid

        # Emission seen by this segment: the camera ray, or a BSDF-sampled ray, whose
        # MIS weight compares its density with NEE's for the same light point.
        le = emitted(scene, spec, si)
        if table is not None and table.n_area:
            v = scene.geometry.vertices[si.prim]
            cos_l = jnp.abs(dot(si.ng, d))
            area = triangle_area(v)
            p_nee = light_pmf_of_triangle(table, si.prim) * si.t**2 / jnp.where((cos_l > 0) & (area > 0), cos_l * area, 1.0)
            p_nee = jnp.where((cos_l > 0) & (area > 0), p_nee, 0.0)
            w_hit = mis_weight(params["mis"], params["mis_beta"], prev_pdf, p_nee, False)
            w_hit = jnp.where((b == 0) | prev_delta, 1.0, w_hit)
        else:
            w_hit = jnp.ones(n)
        radiance = radiance + jnp.where(found[:, None], throughput * le * w_hit[:, None], 0.0)
        radiance = radiance + jnp.where(escaped[:, None], throughput * background(scene, spec, d), 0.0)
        # A vertex can add a further segment only below the depth limit.
        go_on = found & (b + 1 < spec.max_depth)

        # The shading frame.  A two-sided material is seen from the side the ray came
        # from; one-sided materials keep their normal (the BSDF is black from behind,
        # and the dielectric tells inside from outside by the sign of wi.z).
        two_sided = scene.materials.two_sided[si.material]
        flip = (two_sided & ~si.front)[:, None]
        ng = jnp.where(flip, -si.ng, si.ng)
        ns = jnp.where(flip, -si.ns, si.ns)
        si_f = dataclasses.replace(si, ng=ng, ns=ns)
        wi_local = to_local(-d, ns)

        nee, shadow = _nee(scene, spec, si_f, ns, wi_local, key, sample, b + 1, pixels, go_on)
        radiance = radiance + throughput * nee
        rays = rays + jnp.sum(shadow)

        u_lobe = uniforms(key, sample, b + 1, Purpose.BSDF_LOBE, pixels, 1)[:, 0]
        u_dir = uniforms(key, sample, b + 1, Purpose.BSDF, pixels, 2)
        bs = sample_bsdf(scene, spec, si.material, si.uv, wi_local, u_lobe, u_dir)
        wo = to_world(bs.wo, ns)
        throughput = throughput * bs.weight
        eta_scale = eta_scale * jnp.where(bs.delta, bs.eta**2, 1.0)
        go_on = go_on & (bs.pdf > 0) & jnp.any(bs.weight > 0, axis=-1)

        # Russian roulette on what the path carries onwards (its NEE is already in).
        a = albedo(scene.materials, spec.material_kinds, scene.textures, si.material, si.uv)
        q = survival_probability(params["rr"], params["rr_p"], throughput, a, eta_scale)
        roulette = go_on & (b + 1 >= params["rr_depth"])
        u_rr = uniforms(key, sample, b + 1, Purpose.ROULETTE, pixels, 1)[:, 0]
        survive = ~roulette | (u_rr < q)
        rr_dead = rr_dead + jnp.sum(go_on & ~survive)
        throughput = jnp.where((roulette & survive)[:, None], throughput / jnp.where(q > 0, q, 1.0)[:, None], throughput)
        active = go_on & survive

        side = jnp.where(dot(wo, si.ng) >= 0, 1.0, -1.0)[:, None]
        o = si.p + side * si.ng * spawn_offset(si)
        return (o, wo, jnp.zeros(n), throughput, radiance, active, lax.stop_gradient(bs.pdf), bs.delta, eta_scale, rays, rr_dead)

    state = (
        origins,
        directions,
        t_min,
        jnp.ones((n, 3)),
        jnp.zeros((n, 3)),
        jnp.ones(n, bool),
        jnp.zeros(n),
        jnp.zeros(n, bool),
        jnp.ones(n),
        jnp.asarray(0, jnp.int32),
        jnp.asarray(0, jnp.int32),
    )
    # Under reverse-mode AD each bounce is recomputed rather than stored (its inputs
    # are the only residuals kept), so gradient memory grows with depth by one state.
    state = lax.fori_loop(0, spec.max_depth, jax.checkpoint(bounce), state)
    return state[4], {"rays": state[9], "rr_terminated": state[10]}
