"""The path tracer: next event estimation combined with BSDF sampling by MIS, and
Russian roulette, as stages over a batch of paths.

One bounce is a fixed sequence of pure stages over the whole batch, with an `active`
mask (finished paths are masked, never compacted): intersect -> add emission found
by the BSDF-sampled ray (MIS-weighted) or the environment -> next event estimation
with a shadow ray (MIS-weighted) -> BSDF sampling -> Russian roulette -> next ray.
(The BSDF's value towards NEE's light sample and its own sample are computed in one
pass over the material kinds, between NEE's light sample and its shadow ray.)
The bounce runs in a `fori_loop` up to ``spec.max_depth`` path segments (Mitsuba's
convention: 1 = only emitters seen directly, 2 = direct lighting).

Strategies (MIS heuristic, RR policy) are integer codes in ``scene.integrator``
(:mod:`jaxrt.integrators.strategies`), so comparing them does not recompile.  Every
random number is derived per (pixel, sample, bounce, purpose)
(:mod:`jaxrt.sampling.rng`), so two strategies rendered with one seed draw the same
numbers for the same decisions.

Lights: NEE samples every kind the scene's light table holds (area triangles and
disks, point lights and spots with their IES profiles, projectors, directional lights,
sphere lights and the environment) through :func:`jaxrt.lights.sample.sample_light`;
BSDF-sampled rays that find an emitting shape or escape to the environment get the
matching MIS weight.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
from jax import lax

from jaxrt.bvh.query import closest_hit, occluded
from jaxrt.camera import primary_t_max
from jaxrt.float_error import offset_ray_origin
from jaxrt.integrators import optimal_mis
from jaxrt.integrators.bsdf_dispatch import eval_and_sample_bsdf, eval_bsdf, kind_order, sample_bsdf
from jaxrt.integrators.strategies import mis_weight, survival_probability
from jaxrt.integrators.surface import background, emitted, interaction
from jaxrt.lights import light_pmf_of_sphere_triangle, light_pmf_of_triangle, selection_scale
from jaxrt.lights.area import triangle_area
from jaxrt.lights.disk import disk_area
from jaxrt.lights.environment import environment_pdf
from jaxrt.lights.sample import LightSample, sample_light
from jaxrt.lights.sphere import sphere_cone_pdf
from jaxrt.materials import albedo
from jaxrt.sampling.rng import Purpose, Streams
from jaxrt.sampling.warp import to_local, to_world
from jaxrt.scene.types import Scene, SceneSpec
from jaxrt.vecmath import component_any, dot
from jaxrt.vocabulary import MIS_TECHNIQUES
from jaxrt.xla.fusion import materialize

# Shadow rays stop this fraction short of the light so they do not hit it.  For area
# lights the end point is also moved off the light by its error bound (as the origin
# is moved off the shading point), which matters far from the world origin, where a
# sampled light point can lie millimetres behind its triangle.
_SHADOW_SHORTEN = 1.0 - 2.0**-12
_ALL, _NEE_ONLY, _BSDF_ONLY = (MIS_TECHNIQUES.index(t) for t in ("all", "nee", "bsdf"))


def stream_bounces(spec: SceneSpec) -> int:
    """Rows of bounces the random streams need: one per vertex, and one more set per
    extra light sample (sample j of vertex v draws as bounce ``v + j (max_depth + 1)``,
    so the first sample's numbers do not change with ``nee_samples``)."""
    return (spec.max_depth + 1) * spec.nee_samples


def _nee(scene: Scene, spec: SceneSpec, trace, si, light: LightSample | None, f, pdf_bsdf, valid, picked):
    """NEE's second half: ``(contribution (n, 3), rays (n,))`` of the `light` sample,
    the light's radiance times the BSDF value `f` towards it, the MIS weight (against
    the BSDF's density `pdf_bsdf`; `picked`: one-sample MIS picked NEE) and
    visibility, over the sampling density (selection included), for one of the
    vertex's ``spec.nee_samples`` light samples.  The weight counts the samples as
    Veach's heuristics with sample counts do (the density of N light samples is N
    times one's), and the estimate is divided by N: N samples average."""
    n = si.p.shape[0]
    if light is None:
        return jnp.zeros((n, 3)), jnp.zeros(n, jnp.int32)
    table, emitters = scene.lights, scene.emitters
    radiance, density, density_mis, distance, direction = (
        light.radiance, light.density, light.density_mis, light.distance, light.direction
    )
    pmf, index, is_area, is_env, is_sphere, light_end = (
        light.pmf, light.index, light.is_area, light.is_env, light.is_sphere, light.light_end
    )
    density = lax.stop_gradient(density)
    density_mis = density if density_mis is None else lax.stop_gradient(density_mis)
    p_nee = pmf * density
    count = spec.nee_samples
    # Delta lights (point, directional) cannot be found by BSDF sampling: weight 1.
    w = mis_weight(
        scene.integrator["mis"],
        scene.integrator["mis_beta"],
        count * pmf * density_mis,
        jnp.where(is_area | is_env | is_sphere, pdf_bsdf, 0.0),
        True,
        picked,
    )
    usable = valid & (p_nee > 0) & component_any(f > 0) & component_any(radiance > 0) & (w > 0)
    # Shadow ray from the side of the surface the light is on, off both surfaces.
    origin = offset_ray_origin(si.p, si.p_error, si.ng, direction)
    if light_end is not None:
        pa, pa_error, na = light_end
        target = offset_ray_origin(pa, pa_error, na, -direction)
        to_target = target - origin
        d2 = dot(to_target, to_target)
        reach = jnp.sqrt(jnp.where(d2 > 0, d2, 1.0))
        direction = jnp.where(is_area[:, None], to_target / reach[:, None], direction)
        distance = jnp.where(is_area, reach, distance)
    t_max = jnp.where(usable, distance * _SHADOW_SHORTEN, -jnp.inf)
    origin, direction = lax.stop_gradient(origin), lax.stop_gradient(direction)
    if table.n_sphere:
        # A cone sample's light point is wherever the ray first lands, so shadow rays
        # are closest-hit queries; for other lights any hit before the light blocks.
        with jax.named_scope("emitter.sphere"):
            hit = trace.closest_hit(scene.accel, origin, direction, 0.0, t_max)
            # Only the side the light's normals face emits (a triangle's winding, an
            # analytic sphere's orientation).
            at = interaction(scene, spec, hit, direction, origin)
            prim = at.prim
            facing = at.front | emitters.area_two_sided[prim]
            reached = hit.valid & (emitters.sphere_of_triangle[prim] == index) & facing
            radiance = jnp.where(is_sphere[:, None], emitters.area_radiance[prim], radiance)
            blocked = jnp.where(is_sphere, ~reached, hit.valid)
    else:
        blocked = trace.occluded(scene.accel, origin, direction, 0.0, t_max)
    scale = jnp.where(usable & ~blocked, w / jnp.where(p_nee > 0, count * p_nee, 1.0), 0.0)
    return materialize((f * radiance * scale[:, None], usable.astype(jnp.int32)))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class PathState:
    """Paths in flight, one per lane (all (n,) or (n, 3)).

    ``o, d, t_min, t_max``: the ray of the next segment (``t_max`` is the camera's
    far clip for camera rays, inf after); ``throughput``: the path weight so
    far; ``radiance``: the estimate so far; ``active``: the path goes on;
    ``prev_pdf``, ``prev_delta``, ``prev_p``: the BSDF sample that made the ray and
    the vertex it left from (for the MIS weight of the emitter it finds);
    ``prev_picked_bsdf``: whether one-sample MIS picked BSDF sampling for the direct
    light at that vertex (``mis: one_sample``); ``eta_scale``: the product of eta^2 over
    refractions (Mitsuba's RR rule); ``depth``: segments traced so far (0 for a
    camera ray); ``pixel``, ``sample``: which estimate this path is, for its random
    numbers.
    """

    o: jax.Array
    d: jax.Array
    t_min: jax.Array
    t_max: jax.Array
    throughput: jax.Array
    radiance: jax.Array
    active: jax.Array
    prev_pdf: jax.Array
    prev_delta: jax.Array
    prev_p: jax.Array
    prev_picked_bsdf: jax.Array
    eta_scale: jax.Array
    depth: jax.Array
    pixel: jax.Array
    sample: jax.Array
    prev_ratio: jax.Array | None = None
    mis_statistics: jax.Array | None = None

    @staticmethod
    def start(origins, directions, t_min, pixels, sample, active=None, t_max=jnp.inf, optimal=0) -> PathState:
        n = origins.shape[0]
        return PathState(
            o=origins,
            d=directions,
            t_min=jnp.broadcast_to(jnp.asarray(t_min, jnp.float32), (n,)),
            t_max=jnp.broadcast_to(jnp.asarray(t_max, jnp.float32), (n,)),
            throughput=jnp.ones((n, 3)),
            radiance=jnp.zeros((n, 3)),
            active=jnp.ones(n, bool) if active is None else active,
            prev_pdf=jnp.zeros(n),
            prev_delta=jnp.zeros(n, bool),
            prev_p=origins,
            prev_picked_bsdf=jnp.ones(n, bool),
            eta_scale=jnp.ones(n),
            depth=jnp.zeros(n, jnp.int32),
            pixel=pixels,
            sample=jnp.broadcast_to(jnp.asarray(sample, jnp.int32), (n,)),
            prev_ratio=jnp.zeros((n, optimal)) if optimal else None,
            mis_statistics=jnp.zeros((n, optimal_mis.statistics_channels(optimal))) if optimal else None,
        )


@dataclasses.dataclass(frozen=True)
class Tracer:
    """The two ray queries a path vertex needs.  The full-batch schedule shards each
    query over the host devices; the slot-refill schedule already runs one loop per
    device and calls them unsharded."""

    closest_hit: object = closest_hit
    occluded: object = occluded


SHARDED = Tracer()


def path_vertex(scene: Scene, spec: SceneSpec, trace: Tracer, streams: Streams, state: PathState):
    """Extend every active path by one segment: intersect, add the emission found
    (MIS-weighted), add NEE at the new vertex, sample the BSDF for the next ray, and
    play Russian roulette.  Returns ``(state, rays traced, paths ended by RR)``."""
    s = state
    n = s.o.shape[0]
    params = scene.integrator
    table = scene.lights
    d, active, throughput, radiance = s.d, s.active, s.throughput, s.radiance
    hit = trace.closest_hit(
        scene.accel, lax.stop_gradient(s.o), lax.stop_gradient(d), s.t_min, jnp.where(active, s.t_max, -jnp.inf)
    )
    rays = jnp.sum(active.astype(jnp.int32))
    # The hit's geometry as buffers, read by every later stage.
    si = materialize(interaction(scene, spec, hit, d, s.o))
    found = active & si.valid
    escaped = active & ~si.valid

    # NEE's probability of choosing a non-spot light at the vertex this ray left
    # (1 without spots; see jaxrt.lights.selection), for the MIS weights below.
    if table is not None and table.size:
        scale_prev = selection_scale(table, scene.emitters, s.prev_p)
    # Emission seen by this segment: the camera ray, or a BSDF-sampled ray, whose
    # MIS weight compares its density with NEE's for the same light point.
    le = emitted(scene, spec, si)
    if table is not None and (table.n_area or table.n_sphere):
        # (An analytic sphere is no area light of its own: its pmf below is 0, and
        # the triangle gathered for it is any valid one, to keep the product finite.
        # An analytic disk is: its area replaces the triangle's.)
        v = scene.geometry.vertices[jnp.minimum(si.prim, spec.n_triangles - 1)]
        cos_l = jnp.abs(dot(si.ng, d))
        area = triangle_area(v)
        if spec.n_disks:
            first_disk = spec.n_triangles + spec.n_spheres
            k = jnp.clip(si.prim - first_disk, 0, spec.n_disks - 1)
            area = jnp.where(si.prim >= first_disk, disk_area(scene.geometry.disk_axes[k]), area)
        p_nee = light_pmf_of_triangle(table, si.prim) * si.t**2 / jnp.where((cos_l > 0) & (area > 0), cos_l * area, 1.0)
        p_nee = jnp.where((cos_l > 0) & (area > 0), p_nee, 0.0)
        if table.n_sphere:
            j = jnp.clip(scene.emitters.sphere_of_triangle[si.prim], 0, scene.emitters.sphere_radius.shape[0] - 1)
            cone = sphere_cone_pdf(s.prev_p, scene.emitters.sphere_center[j], scene.emitters.sphere_radius[j], d)
            p_nee = p_nee + light_pmf_of_sphere_triangle(table, si.prim) * lax.stop_gradient(cone)
        # N light samples per vertex: their density is N times one's (sample counts).
        p_nee = p_nee * scale_prev * spec.nee_samples
        w_hit = mis_weight(params["mis"], params["mis_beta"], s.prev_pdf, p_nee, False, s.prev_picked_bsdf)
        w_hit = jnp.where((s.depth == 0) | s.prev_delta, 1.0, w_hit)
    else:
        w_hit = jnp.ones(n)
    # Veach's per-technique images (integrator.technique): emission seen by the camera
    # belongs to neither technique, the rest found by a BSDF-sampled ray to BSDF sampling.
    technique = params["technique"]
    keep_found = jnp.where(s.depth == 0, technique == _ALL, technique != _NEE_ONLY)
    w_hit = jnp.where(keep_found, w_hit, 0.0)
    found_light = jnp.where(found[:, None], throughput * le * w_hit[:, None], 0.0)
    radiance = radiance + found_light
    if table is not None and table.n_environment:
        p_env = (
            table.environment_pmf()
            * environment_pdf(scene.emitters, table.environment_strategy, d)
            * scale_prev
            * spec.nee_samples
        )
        w_esc = mis_weight(params["mis"], params["mis_beta"], s.prev_pdf, p_env, False, s.prev_picked_bsdf)
        w_esc = jnp.where((s.depth == 0) | s.prev_delta, 1.0, w_esc)
    else:
        w_esc = jnp.ones(n)
    w_esc = jnp.where(keep_found, w_esc, 0.0)
    sky = jnp.where(escaped[:, None], throughput * background(scene, spec, d) * w_esc[:, None], 0.0)
    radiance = radiance + sky
    optimal = spec.optimal_mis and table is not None and table.size > 0
    statistics = s.mis_statistics
    if optimal:
        # The first vertex's BSDF sample finds its contribution c here (b's share).
        c = found_light + sky
        statistics = statistics + jnp.where(
            (active & (s.depth == 1))[:, None], optimal_mis.statistics(s.prev_ratio, c, moments=False), 0.0
        )
    # This vertex is the end of segment depth + 1; it can add a further segment only
    # below the depth limit.
    vertex = s.depth + 1
    go_on = found & (vertex < spec.max_depth)

    # The shading frame.  A two-sided material is seen from the side the ray came
    # from; one-sided materials keep their normal (the BSDF is black from behind,
    # and the dielectric tells inside from outside by the sign of wi.z).
    two_sided = scene.materials.two_sided[si.material]
    flip = (two_sided & ~si.front)[:, None]
    ng = jnp.where(flip, -si.ng, si.ng)
    ns = jnp.where(flip, -si.ns, si.ns)
    si_f = dataclasses.replace(si, ng=ng, ns=ns)
    wi_local = to_local(-d, ns)

    # The lanes by material kind, for both BSDF stages; ended paths run no BSDF.
    order = kind_order(scene, spec, si.material, go_on)
    # NEE's light sample, then the BSDF towards it and the BSDF's own sample in one
    # pass over the kinds, then NEE's shadow ray.
    light = sample_light(scene, spec, si_f, streams, s.sample, vertex, s.pixel)
    # The lobe draw's hash makes two numbers: the second is one-sample MIS's pick.
    u_lobe, u_pick = jnp.moveaxis(streams.uniforms(s.sample, vertex, Purpose.BSDF_LOBE, s.pixel, 2), -1, 0)
    picked_nee = u_pick < 0.5
    u_dir = streams.uniforms(s.sample, vertex, Purpose.BSDF, s.pixel, 2)
    if light is None:
        bs = sample_bsdf(scene, spec, si.material, si.uv, wi_local, u_lobe, u_dir, order)
        f_light = pdf_light = None
    else:
        wo_light = to_local(light.direction, ns)
        (f_light, pdf_light), bs = eval_and_sample_bsdf(
            scene, spec, si.material, si.uv, wi_local, wo_light, u_lobe, u_dir, order
        )
    optimal = optimal and light is not None
    if optimal:
        # mis: optimal's first vertex: every sample's ratios r, its statistics, and
        # the control terms alpha . r (optimal_mis).
        first = go_on & (s.depth == 0)
        alpha = scene.integrator["mis_alpha"][s.pixel]  # (n, K, 3)
        control = jnp.sum(alpha, axis=1)

        def sample_terms(r, c):
            nonlocal statistics, control
            statistics = statistics + jnp.where(first[:, None], optimal_mis.statistics(r, c), 0.0)
            control = control - optimal_mis.control(alpha, r)

        def light_ratio(sample, pdf_b):
            own = sample.pmf * lax.stop_gradient(sample.density)
            densities = optimal_mis.slot_densities(scene, spec, si.p, sample.direction)
            continuous = sample.is_area | sample.is_env | sample.is_sphere
            column = optimal_mis.continuous_column(table, sample)
            return optimal_mis.ratios(
                scene, spec, si.p, densities, pdf_b, "light", continuous & (own > 0), own, continuous & ~(own > 0), column
            )

    nee, shadow = _nee(scene, spec, trace, si_f, light, f_light, pdf_light, go_on, picked_nee)
    if optimal:
        sample_terms(light_ratio(light, pdf_light), nee)
    for j in range(1, spec.nee_samples if light is not None else 1):
        more = sample_light(scene, spec, si_f, streams, s.sample, vertex + j * (spec.max_depth + 1), s.pixel)
        f_more, pdf_more = eval_bsdf(scene, spec, si.material, si.uv, wi_local, to_local(more.direction, ns), order)
        nee_j, shadow_j = _nee(scene, spec, trace, si_f, more, f_more, pdf_more, go_on, picked_nee)
        if optimal:
            sample_terms(light_ratio(more, pdf_more), nee_j)
        nee, shadow = nee + nee_j, shadow + shadow_j
    radiance = radiance + throughput * jnp.where(technique == _BSDF_ONLY, 0.0, nee)
    prev_ratio = s.prev_ratio
    if optimal:
        # The BSDF sample's ratios: its contribution c is found by the next segment.
        wo_bsdf = to_world(bs.wo, ns)
        continuous = ~bs.delta & (bs.pdf > 0)
        densities = optimal_mis.slot_densities(scene, spec, si.p, wo_bsdf)
        r = optimal_mis.ratios(scene, spec, si.p, densities, lax.stop_gradient(bs.pdf), "bsdf", continuous)
        sample_terms(r, jnp.zeros_like(nee))
        radiance = radiance + jnp.where(first[:, None], throughput * control, 0.0)
        prev_ratio = jnp.where(first[:, None], r, prev_ratio)
    rays = rays + jnp.sum(shadow)

    wo = to_world(bs.wo, ns)
    throughput = throughput * bs.weight
    eta_scale = s.eta_scale * jnp.where(bs.delta, bs.eta**2, 1.0)
    go_on = go_on & (bs.pdf > 0) & component_any(bs.weight > 0)

    # Russian roulette on what the path carries onwards (its NEE is already in).
    a = functools.partial(albedo, scene.materials, spec.material_kinds, scene.textures, si.material, si.uv)
    q = survival_probability(params["rr"], params["rr_p"], throughput, a, eta_scale)
    roulette = go_on & (vertex >= params["rr_depth"])
    u_rr = streams.uniforms(s.sample, vertex, Purpose.ROULETTE, s.pixel, 1)[:, 0]
    survive = ~roulette | (u_rr < q)
    rr_dead = jnp.sum((go_on & ~survive).astype(jnp.int32))
    throughput = jnp.where((roulette & survive)[:, None], throughput / jnp.where(q > 0, q, 1.0)[:, None], throughput)

    state = dataclasses.replace(
        s,
        o=offset_ray_origin(si.p, si.p_error, si.ng, wo),
        d=wo,
        t_min=jnp.zeros(n),
        t_max=jnp.full(n, jnp.inf),
        throughput=throughput,
        radiance=radiance,
        active=go_on & survive,
        prev_pdf=lax.stop_gradient(bs.pdf),
        prev_delta=bs.delta,
        prev_p=lax.stop_gradient(si.p),
        prev_picked_bsdf=~picked_nee,
        eta_scale=eta_scale,
        depth=vertex,
        prev_ratio=prev_ratio,
        mis_statistics=statistics,
    )
    return state, rays, rr_dead


def path_radiance(scene: Scene, spec: SceneSpec, key, sample, pixels, origins, directions, t_min):
    """Radiance estimates (n, 3) of camera rays, and counters ``{"rays",
    "rr_terminated"}`` (rays traced, paths ended by Russian roulette).

    The full-batch schedule: every lane runs ``spec.max_depth`` vertices, finished
    paths masked.  It is differentiable (a ``fori_loop`` with each vertex under
    ``jax.checkpoint``); :func:`jaxrt.integrators.path_refill.path_film` computes the
    same estimator with the same random numbers faster, refilling finished lanes."""
    streams = Streams.of(key, stream_bounces(spec))

    def vertex(_, carry):
        state, rays, rr_dead = carry
        state, r, d = path_vertex(scene, spec, SHARDED, streams, state)
        return state, rays + r, rr_dead + d

    t_max = primary_t_max(scene.camera, directions)
    start = PathState.start(origins, directions, t_min, pixels, sample, t_max=t_max, optimal=spec.optimal_mis)
    carry = (start, jnp.int32(0), jnp.int32(0))
    # Under reverse-mode AD each vertex is recomputed rather than stored (its inputs
    # are the only residuals kept), so gradient memory grows with depth by one state.
    state, rays, rr_dead = lax.fori_loop(0, spec.max_depth, jax.checkpoint(vertex), carry)
    return state.radiance, {"rays": rays, "rr_terminated": rr_dead}
