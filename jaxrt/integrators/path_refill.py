"""The path tracer's fast schedule: a fixed set of path slots, refilled as paths end.

Paths end at different depths (escape, Russian roulette, the depth limit), just as
rays end after different numbers of traversal steps.  The full-batch schedule
(:func:`jaxrt.integrators.path.path_radiance`) shades every lane at every vertex up
to the depth limit, so a batch whose mean path is three segments long but whose
limit is eight does more than twice the shading it needs.  Here ``slots`` lanes each
hold one path; every iteration extends all of them by one vertex
(:func:`~jaxrt.integrators.path.path_vertex`), adds the paths that ended to the film
(:func:`jaxrt.film_splat.accumulate`: the estimate and its square at the path's
pixel, or splatted over its neighbours, the film position recomputed from the
path's (pixel, sample) indices), and gives their
lanes the next (pixel, sample) pairs of the work list with fresh camera rays.  The
loop ends when the list is used up and every slot is idle.

The work list of one call is ``n_samples`` samples of every pixel, item ``w`` being
pixel ``w mod (W H)`` of sample ``sample0 + w div (W H)``.  Each host device runs its
own loop over a contiguous share of the list (``shard_map``), with traversal
unsharded inside it, so shading as well as traversal uses every core; the devices'
films are summed at the end.

Random numbers are keyed by (pixel, sample, bounce, purpose) exactly as in the
full-batch schedule, so both compute the same estimate for every sample: only the
order of the floating-point additions into the film differs.  ``lax.while_loop``
has no reverse-mode derivative; gradients use the full-batch schedule
(:func:`jaxrt.progressive.render_image`).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
from jax import lax

from jaxrt.bvh.traverse import closest_hit, occluded
from jaxrt.camera import primary_t_max, sample_film_positions, sample_primary_rays
from jaxrt.film_splat import accumulate, film_channels
from jaxrt.host_devices import host_mesh
from jaxrt.integrators.path import PathState, Tracer, path_vertex
from jaxrt.sampling.rng import Streams
from jaxrt.scene.compile import Scene, SceneSpec

# Path slots per device.  Each iteration costs about the same whatever the number of
# live slots, and the loop's tail (the last paths ending while no work is left) costs
# up to max_depth iterations at falling occupancy; with at least ~16 paths per slot
# per call the tail stays a small share.  On the Cornell box at 256x256, 4096 to
# 32768 slots all ran within the machine's noise of each other
# (experiments/bench_path.py --sweep-slots); 8192 keeps memory modest.
PATH_SLOTS = 8192
PATHS_PER_SLOT = 16
# A splatting film adds each ended path to (2 n + 1)^2 pixels; scattering that for
# every lane each iteration cost 4x the render on the CPU.  Instead at most
# slots / SPLAT_SHARE ended paths (gathered) are splatted per iteration; the rest
# wait in their lanes (not refilled) for the next one.
SPLAT_SHARE = 4

_LOCAL = Tracer(
    closest_hit=functools.partial(closest_hit, shard=False),
    occluded=functools.partial(occluded, shard=False),
)


def slots_for(spec: SceneSpec, devices: int, slots: int | None = None) -> int:
    """Static slot count: at most `slots` (default PATH_SLOTS), and no more than one
    film's share of a device (a power of two), so tiny films do not run mostly empty
    lanes."""
    slots = PATH_SLOTS if slots is None else slots
    share = -(-spec.width * spec.height // max(devices, 1))
    return int(min(slots, 1 << max(share - 1, 1).bit_length()))


def samples_per_call(spec: SceneSpec, devices: int, slots: int | None = None) -> int:
    """Samples per pixel per call that give each slot about PATHS_PER_SLOT paths."""
    k = slots_for(spec, devices, slots)
    return max(1, -(-PATHS_PER_SLOT * k * max(devices, 1) // (spec.width * spec.height)))


def _film_loop(scene: Scene, spec: SceneSpec, key, sample0, first, count, slots: int):
    """Run work items ``first .. first + count - 1``; returns the first- and
    second-order films ((W H, c) each, :func:`jaxrt.film_splat.film_channels`) and
    the counters."""
    n_pix = spec.width * spec.height
    streams = Streams.of(key, spec.max_depth + 1)
    lane = jnp.arange(slots, dtype=jnp.int32)

    def fresh(position, live):
        item = first + jnp.where(live, position, 0)
        pixel = item % n_pix
        sample = sample0 + item // n_pix
        o, d, t_min = sample_primary_rays(scene.camera, spec.camera, spec.width, key, sample, pixel)
        return PathState.start(o, d, t_min, pixel, sample, active=live, t_max=primary_t_max(scene.camera, d))

    splat = spec.camera.filter_method == "splat"
    splat_lanes = max(1, slots // SPLAT_SHARE)

    def cond(carry):
        state, _, _, next_position, _, _, _, _, pending = carry
        return (next_position < count) | jnp.any(state.active) | jnp.any(pending)

    def body(carry):
        state, film, film_sq, next_position, rays, rr_dead, vertices, iterations, pending = carry
        owned = state.active
        vertices = vertices + jnp.sum(owned.astype(jnp.int32))
        kept = state.radiance
        state, r, d = path_vertex(scene, spec, _LOCAL, streams, state)
        ended = owned & ~state.active
        if splat:
            # A waiting lane's estimate must survive the vertex it idled through.
            state = dataclasses.replace(state, radiance=jnp.where(pending[:, None], kept, state.radiance))
            # Paths that ended (now or before) are splatted splat_lanes at a time.
            waiting = ended | pending
            (take,) = jnp.nonzero(waiting, size=splat_lanes, fill_value=slots)
            taken = take < slots
            pending = waiting & ~jnp.zeros(slots, bool).at[take].set(True, mode="drop")
            lanes = jnp.where(taken, take, 0)
            pixel, sample = state.pixel[lanes], state.sample[lanes]
            film_xy = sample_film_positions(scene.camera, spec.camera, spec.width, key, sample, pixel)
            film, film_sq = accumulate(
                scene.camera, spec.camera, film, film_sq, pixel, film_xy, state.radiance[lanes], taken
            )
        else:
            film, film_sq = accumulate(
                scene.camera, spec.camera, film, film_sq, state.pixel, None, state.radiance, ended
            )
        # Idle lanes take the next items, in lane order.
        free = ~state.active & ~pending
        position = next_position + jnp.cumsum(free.astype(jnp.int32)) - 1
        new = fresh(position, free & (position < count))
        state = jax.tree_util.tree_map(
            lambda a, b: jnp.where(free.reshape(free.shape + (1,) * (a.ndim - 1)), b, a), state, new
        )
        next_position = next_position + jnp.sum(free.astype(jnp.int32))
        return state, film, film_sq, next_position, rays + r, rr_dead + d, vertices, iterations + 1, pending

    c1, c2 = film_channels(spec.camera)
    i0 = jnp.int32(0)
    zeros1, zeros2 = jnp.zeros((n_pix, c1), jnp.float32), jnp.zeros((n_pix, c2), jnp.float32)
    carry = (fresh(lane, lane < count), zeros1, zeros2, jnp.int32(slots), i0, i0, i0, i0, jnp.zeros(slots, bool))
    _, film, film_sq, _, rays, rr_dead, vertices, iterations, _ = lax.while_loop(cond, body, carry)
    # Lane utilisation = vertices / (iterations * slots): the share of shaded lanes
    # that held a live path.
    counters = {"rays": rays, "rr_terminated": rr_dead, "vertices": vertices, "lane_slots": iterations * slots}
    return film, film_sq, counters


def path_film(scene: Scene, spec: SceneSpec, key, sample0, n_samples, slots: int | None = None):
    """`n_samples` path-traced samples of every pixel, starting at sample index
    `sample0` (both traced): ``(first, second, counters)``, the films of
    :func:`jaxrt.film_splat.film_channels` (``(sum (W H, 3), sum of squares (W H,
    3))`` unless splatting),
    counters as the integrators report them (``rays``, ``rr_terminated``) plus
    ``vertices`` (path vertices shaded) and ``lane_slots`` (iterations x slots,
    summed over devices)."""
    n_items = jnp.asarray(n_samples, jnp.int32) * (spec.width * spec.height)
    sample0 = jnp.asarray(sample0, jnp.int32)
    mesh = host_mesh()
    m = 1 if mesh is None else mesh.size
    k = slots_for(spec, m, slots)
    if mesh is None:
        return _film_loop(scene, spec, key, sample0, jnp.int32(0), n_items, k)
    from jax.sharding import PartitionSpec as P

    def per_device(scene, key, sample0, n_items):
        share = (n_items + m - 1) // m
        first = lax.axis_index("rays").astype(jnp.int32) * share
        count = jnp.clip(n_items - first, 0, share)
        out = _film_loop(scene, spec, key, sample0, first, count, k)
        return jax.tree_util.tree_map(lambda x: lax.psum(x, "rays"), out)

    return jax.shard_map(
        per_device,
        mesh=mesh,
        in_specs=(P(), P(), P(), P()),
        out_specs=P(),
        # Every device gets the whole scene and its own slice of the work list, and
        # the results are summed explicitly; the traversal's conds inside mix
        # per-device and replicated values, which the varying-axis check rejects.
        check_vma=False,
    )(scene, key, sample0, n_items)
