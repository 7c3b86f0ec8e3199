"""The path tracer's fast schedule: a fixed set of path slots, refilled as paths end.

Paths end at different depths (escape, Russian roulette, the depth limit), just as
rays end after different numbers of traversal steps.  The full-batch schedule
(:func:`jaxrt.integrators.path.path_radiance`) shades every lane at every vertex up
to the depth limit, so a batch whose mean path is three segments long but whose
limit is eight does more than twice the shading it needs.  Here ``slots`` lanes each
hold one path; every iteration extends all of them by one vertex
(:func:`~jaxrt.integrators.path.path_vertex`), adds the paths that ended to the film
(:func:`jaxrt.film.splat.accumulate`: the estimate and its square at the path's
pixel), and gives their lanes the next (pixel, sample) pairs of the work list with
fresh camera rays.  The loop ends when the list is used up and every slot is idle;
in scenes whose paths can be long (:data:`TAIL_MIN_DEPTH`) the last live paths
finish in a narrower batch (:func:`narrowed`).
A splatting film instead stores each ended path's estimate at its work item, and
splats the whole list once the loop is done (:func:`_splat_items`).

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

from jaxrt.bvh.query import closest_hit, occluded
from jaxrt.camera import primary_t_max, sample_film_positions, sample_primary_rays
from jaxrt.film.splat import UNROLLED_SPLAT_REACH, accumulate, film_channels, filter_weight
from jaxrt.integrators.optimal_mis import statistics_channels
from jaxrt.integrators.path import PathState, Tracer, path_vertex, stream_bounces
from jaxrt.sampling.rng import Streams
from jaxrt.scene.types import Scene, SceneSpec
from jaxrt.xla.compaction import in_order
from jaxrt.xla.fusion import materialize
from jaxrt.xla.host_devices import host_mesh

# Path slots per device: 4096 to 32768 render alike, 8192 keeps memory modest.  The
# measurements behind this module's constants: experiments/results/path-vertex.md
# ("Path-slot schedule").
PATH_SLOTS = 8192
# Paths per slot per call: each call ends with its own tail of idle slots, so fewer,
# longer calls keep more lanes busy.  A time budget (``render(seconds=...)``) takes
# calls of PATHS_PER_SLOT_TIMED, so it runs over by a shorter call.
PATHS_PER_SLOT = 64
PATHS_PER_SLOT_TIMED = 16
# A splatting film adds each ended path to (2 n + 1)^2 pixels; scattering that per
# iteration cost as much as the shading, so ended paths store their estimate at
# their work item and the list is splatted after the loop, SPLAT_CHUNK items at a
# time (a chunk's sums stay in cache; a part-filled buffer splats only its chunks).
SPLAT_CHUNK = 131072
# The loop's tail lasts as long as its longest path, long where only Russian
# roulette ends paths: there, once no work is left and the live paths fit
# PATH_TAIL_SLOTS lanes, they finish in a batch that narrow.  The narrow batch is a
# second copy of the vertex in the program (about twice the compile time), so under
# a depth limit of TAIL_MIN_DEPTH segments or less the loop stays one phase.
PATH_TAIL_SLOTS = 1024
TAIL_MIN_DEPTH = 16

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


def samples_per_call(spec: SceneSpec, devices: int, slots: int | None = None, paths_per_slot: int | None = None) -> int:
    """Samples per pixel per call that give each slot about `paths_per_slot` paths
    (default PATHS_PER_SLOT)."""
    k = slots_for(spec, devices, slots)
    paths = PATHS_PER_SLOT if paths_per_slot is None else paths_per_slot
    return max(1, -(-paths * k * max(devices, 1) // (spec.width * spec.height)))


def _splat_buffer_size(max_count: int) -> int:
    """Items the estimate buffer holds: `max_count` rounded up to whole SPLAT_CHUNKs."""
    if max_count <= SPLAT_CHUNK:
        return max_count
    return -(-max_count // SPLAT_CHUNK) * SPLAT_CHUNK


def _splat_buffer(scene: Scene, spec: SceneSpec, key, sample0, first, count, estimates):
    """:func:`_splat_items` of the whole estimate buffer, one SPLAT_CHUNK at a time
    and only as many chunks as `count` fills.  Splatting is linear in the sources,
    so the chunks' films add up to the whole buffer's."""
    size = estimates.shape[0]
    chunk = min(size, SPLAT_CHUNK)
    if chunk == size:
        return _splat_items(scene, spec, key, sample0, first, count, estimates)

    def one(c, films):
        at = c * chunk
        part = lax.dynamic_slice_in_dim(estimates, at, chunk)
        out = _splat_items(scene, spec, key, sample0, first + at, jnp.minimum(count - at, chunk), part)
        return films[0] + out[0], films[1] + out[1]

    c1, c2 = film_channels(spec.camera)
    n_pix = spec.width * spec.height
    zero = (jnp.zeros((n_pix, c1), jnp.float32), jnp.zeros((n_pix, c2), jnp.float32))
    return lax.fori_loop(0, (count + chunk - 1) // chunk, one, zero)


def _splat_items(scene: Scene, spec: SceneSpec, key, sample0, first, count, estimates):
    """The splatting film's sums ((W H, 4), (W H, 7), :func:`jaxrt.film.splat.accumulate`)
    of work items ``first .. first + count - 1``, whose estimates are
    ``estimates[: count]`` ((B, 3), B static).

    A sample's pixel ``(x, y)`` reaches the pixels ``(x + dx, y + dy)``, ``|dx|,
    |dy| <= n``, with weight ``f(x + dx + 1/2 - px) f(y + dy + 1/2 - py)`` (``p`` its
    film position).  Items are laid out pixel by pixel, row by row, so the sample
    that reaches target item ``t`` from offset ``(dx, dy)`` is item ``t - (dy W +
    dx)``, of the same sample, when its column and row are inside the image: each
    offset is one static shift of the item buffer, elementwise, with no scatter.  The
    per-target sums are then added to the film at the targets' pixels."""
    width, height, reach = spec.width, spec.height, spec.camera.splat_reach
    n_pix = width * height
    size = estimates.shape[0]
    far = reach * width + reach  # the largest item shift
    k = jnp.arange(size, dtype=jnp.int32)
    item = first + k
    pixel, sample = item % n_pix, sample0 + item // n_pix
    film_xy = sample_film_positions(scene.camera, spec.camera, width, key, sample, pixel)
    col, row = pixel % width, pixel // width
    stddev = scene.camera.filter_stddev
    steps = jnp.arange(-reach, reach + 1, dtype=jnp.int32)
    # Each source's weights towards the columns and rows of its footprint, (B, K).
    wx = filter_weight((col[:, None] + steps).astype(jnp.float32) + 0.5 - film_xy[:, :1], stddev)
    wy = filter_weight((row[:, None] + steps).astype(jnp.float32) + 0.5 - film_xy[:, 1:], stddev)
    live = (k < count)[:, None]
    wx = jnp.where(live, wx, 0.0)
    # Sources padded by 2 far on both sides: target j (item first - far + j) reads
    # source slot j + far - shift.  Channels first, so each shifted read is
    # contiguous.
    pad = lambda a: jnp.pad(a.T, ((0, 0), (2 * far, 2 * far)))
    src_l, src_wx, src_wy = pad(estimates), pad(wx), pad(wy)
    n_t = size + 2 * far
    target = first - far + jnp.arange(n_t, dtype=jnp.int32)
    t_pix = jnp.where(target >= 0, target, 0) % n_pix
    t_col, t_row = t_pix % width, t_pix // width
    # As buffers, and each channel its own sum: otherwise XLA redoes the integer
    # divisions and the weights for every channel of every offset.
    src_l, src_wx, src_wy, t_col, t_row = materialize((src_l, src_wx, src_wy, t_col, t_row))
    def add_offset(sums, dy, dx):
        sw, sww, swl, swwl, swwll = sums
        ok = (t_row - dy >= 0) & (t_row - dy < height) & (t_col - dx >= 0) & (t_col - dx < width)
        at = far - (dy * width + dx)
        if isinstance(at, int):
            shifted = lambda a: a[..., at : at + n_t]  # noqa: E731
        else:
            shifted = lambda a: lax.dynamic_slice_in_dim(a, at, n_t, axis=-1)  # noqa: E731
        w = jnp.where(ok, shifted(src_wx[dx + reach]) * shifted(src_wy[dy + reach]), 0.0)
        wl = [w * shifted(src_l[c]) for c in range(3)]
        return (
            sw + w, sww + w * w,
            tuple(a + b for a, b in zip(swl, wl)),
            tuple(a + w * b for a, b in zip(swwl, wl)),
            tuple(a + b * b for a, b in zip(swwll, wl)),
        )  # fmt: skip

    zero = jnp.zeros(n_t)
    sums = (zero, zero, (zero,) * 3, (zero,) * 3, (zero,) * 3)
    if reach <= UNROLLED_SPLAT_REACH:
        for dy in range(-reach, reach + 1):
            for dx in range(-reach, reach + 1):
                sums = add_offset(sums, dy, dx)
    else:
        # A wide footprint is a loop, so the program does not grow with the filter's radius.
        k_side = 2 * reach + 1
        sums = lax.fori_loop(
            0, k_side * k_side, lambda o, acc: add_offset(acc, o // k_side - reach, o % k_side - reach), sums
        )
    sw, sww, swl, swwl, swwll = sums
    first_sum = jnp.stack([*swl, sw], axis=-1)
    second_sum = jnp.stack([*swwll, *swwl, sww], axis=-1)
    at = jnp.where(target >= 0, t_pix, n_pix)  # out of range: dropped
    first_film = jnp.zeros((n_pix, 4), jnp.float32).at[at].add(first_sum, mode="drop")
    second_film = jnp.zeros((n_pix, 7), jnp.float32).at[at].add(second_sum, mode="drop")
    return first_film, second_film


def narrowed(state: PathState, width: int) -> PathState:
    """The live paths of `state` (at most `width`), in lane order, in `width` lanes;
    the lanes after them idle."""
    live = jnp.sum(state.active.astype(jnp.int32))
    narrow = jax.tree_util.tree_map(lambda a: a[in_order(state.active, width)], state)
    # Lanes past the live paths hold copies of lane 0, which may be live itself.
    return dataclasses.replace(narrow, active=narrow.active & (jnp.arange(width) < live))


def _film_loop(scene: Scene, spec: SceneSpec, key, sample0, first, count, slots: int, max_count: int):
    """Run work items ``first .. first + count - 1`` (``count <= max_count``, static);
    returns the first- and second-order films ((W H, c) each,
    :func:`jaxrt.film.splat.film_channels`) and the counters."""
    n_pix = spec.width * spec.height
    streams = Streams.of(key, stream_bounces(spec))
    lane = jnp.arange(slots, dtype=jnp.int32)

    def fresh(position, live):
        item = first + jnp.where(live, position, 0)
        pixel = item % n_pix
        sample = sample0 + item // n_pix
        o, d, t_min = sample_primary_rays(scene.camera, spec.camera, spec.width, key, sample, pixel)
        return PathState.start(
            o, d, t_min, pixel, sample, active=live, t_max=primary_t_max(scene.camera, d), optimal=spec.optimal_mis
        )

    splat = spec.camera.filter_method == "splat"

    def cond(carry):
        state, _, _, next_position, _, _, _, _ = carry
        return (next_position < count) | jnp.any(state.active)

    def body(carry):
        state, film, film_sq, next_position, rays, rr_dead, vertices, iterations = carry
        owned = state.active
        vertices = vertices + jnp.sum(owned.astype(jnp.int32))
        state, r, d = path_vertex(scene, spec, _LOCAL, streams, state)
        ended = owned & ~state.active
        if splat:
            # film holds the estimates by work item until the loop is done.
            item = (state.sample - sample0) * n_pix + state.pixel - first
            film = film.at[jnp.where(ended, item, film.shape[0])].set(state.radiance, mode="drop")
        elif spec.optimal_mis:
            # The optimal MIS weights' statistics ride in the first film's last channels.
            at = jnp.where(ended, state.pixel, n_pix)
            film = film.at[at].add(jnp.concatenate([state.radiance, state.mis_statistics], axis=-1), mode="drop")
            film_sq = film_sq.at[at].add(state.radiance * state.radiance, mode="drop")
        else:
            film, film_sq = accumulate(
                scene.camera, spec.camera, film, film_sq, state.pixel, None, state.radiance, ended
            )
        # Idle lanes take the next items, in lane order.
        free = ~state.active
        position = next_position + jnp.cumsum(free.astype(jnp.int32)) - 1
        new = fresh(position, free & (position < count))
        state = jax.tree_util.tree_map(
            lambda a, b: jnp.where(free.reshape(free.shape + (1,) * (a.ndim - 1)), b, a), state, new
        )
        next_position = next_position + jnp.sum(free.astype(jnp.int32))
        return state, film, film_sq, next_position, rays + r, rr_dead + d, vertices, iterations + 1

    c1, c2 = film_channels(spec.camera)
    i0 = jnp.int32(0)
    if splat:
        zeros1 = jnp.zeros((_splat_buffer_size(max_count), 3), jnp.float32)
        zeros2 = jnp.zeros((0, c2), jnp.float32)
    else:
        c1 += statistics_channels(spec.optimal_mis)
        zeros1, zeros2 = jnp.zeros((n_pix, c1), jnp.float32), jnp.zeros((n_pix, c2), jnp.float32)
    carry = (fresh(lane, lane < count), zeros1, zeros2, jnp.int32(slots), i0, i0, i0, i0)
    tail = PATH_TAIL_SLOTS if spec.max_depth > TAIL_MIN_DEPTH else 0
    if not 0 < tail < slots:
        _, film, film_sq, _, rays, rr_dead, vertices, iterations = lax.while_loop(cond, body, carry)
        lane_slots = iterations * slots
    else:
        # The loop's tail: once no work is left and the live paths fit `tail` lanes,
        # they move (in lane order, with all their state) into a narrower batch,
        # whose vertices cost less, and finish there.
        def wide(carry):
            state, _, _, next_position, _, _, _, _ = carry
            return (next_position < count) | (jnp.sum(state.active.astype(jnp.int32)) > tail)

        state, film, film_sq, next_position, rays, rr_dead, vertices, wide_iterations = lax.while_loop(wide, body, carry)
        carry = (narrowed(state, tail), film, film_sq, next_position, rays, rr_dead, vertices, i0)
        _, film, film_sq, _, rays, rr_dead, vertices, narrow_iterations = lax.while_loop(cond, body, carry)
        lane_slots = wide_iterations * slots + narrow_iterations * tail
    if splat:
        film, film_sq = _splat_buffer(scene, spec, key, sample0, first, count, film)
    # Lane utilisation = vertices / (iterations * slots): the share of shaded lanes
    # that held a live path.
    counters = {"rays": rays, "rr_terminated": rr_dead, "vertices": vertices, "lane_slots": lane_slots}
    return film, film_sq, counters


def path_film(scene: Scene, spec: SceneSpec, key, sample0, n_samples, slots: int | None = None):
    """`n_samples` path-traced samples of every pixel, starting at sample index
    `sample0` (both traced): ``(first, second, counters)``, the films of
    :func:`jaxrt.film.splat.film_channels` (``(sum (W H, 3), sum of squares (W H,
    3))`` unless splatting),
    counters as the integrators report them (``rays``, ``rr_terminated``) plus
    ``vertices`` (path vertices shaded) and ``lane_slots`` (iterations x slots,
    summed over devices).

    A splatting film keeps one estimate per work item until its loop ends, so it
    runs blocks of at most :func:`samples_per_call` samples (a static bound on that
    buffer), one after the other."""
    n_samples = jnp.asarray(n_samples, jnp.int32)
    sample0 = jnp.asarray(sample0, jnp.int32)
    n_pix = spec.width * spec.height
    mesh = host_mesh()
    m = 1 if mesh is None else mesh.size
    k = slots_for(spec, m, slots)
    if spec.camera.filter_method != "splat":
        return _over_devices(scene, spec, mesh, key, sample0, n_samples * n_pix, k, 0)
    block = samples_per_call(spec, m, slots)
    max_count = -(-block * n_pix // m)

    def one(b, acc):
        done = b * block
        out = _over_devices(scene, spec, mesh, key, sample0 + done, jnp.minimum(block, n_samples - done) * n_pix, k, max_count)
        return jax.tree_util.tree_map(jnp.add, acc, out)

    c1, c2 = film_channels(spec.camera)
    i0 = jnp.int32(0)
    zero = (
        jnp.zeros((n_pix, c1), jnp.float32),
        jnp.zeros((n_pix, c2), jnp.float32),
        {"rays": i0, "rr_terminated": i0, "vertices": i0, "lane_slots": i0},
    )
    return lax.fori_loop(0, (n_samples + block - 1) // block, one, zero)


def _over_devices(scene: Scene, spec: SceneSpec, mesh, key, sample0, n_items, slots: int, max_count: int):
    """Work items ``0 .. n_items - 1`` of samples from `sample0` on, shared out in
    contiguous ranges over the host devices (each at most `max_count` items when
    splatting)."""
    if mesh is None:
        return _film_loop(scene, spec, key, sample0, jnp.int32(0), n_items, slots, max_count)
    from jax.sharding import PartitionSpec as P

    m = mesh.size

    def per_device(scene, key, sample0, n_items):
        share = (n_items + m - 1) // m
        first = lax.axis_index("rays").astype(jnp.int32) * share
        count = jnp.clip(n_items - first, 0, share)
        out = _film_loop(scene, spec, key, sample0, first, count, slots, max_count)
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
