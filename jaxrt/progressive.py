"""Progressive rendering: sample passes accumulate into a running sum on the device.

One pass renders one sample per pixel for the whole film (the path tracer renders a
few per call, so its path slots stay full: :mod:`jaxrt.integrators.path_refill`),
so memory is independent of spp.  The pass is compiled once per scene structure
(spec, array shapes) and cached; its compile time is reported apart from render time.  Alongside the sum the
pass keeps the per-pixel sum of squares, so the variance of the estimate is known
without a second render.  A splatting film (``film.filter_method: splat``) keeps
weighted sums instead and reports the ratio estimator's variance
(:mod:`jaxrt.film.splat`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.camera import sample_film_positions, sample_primary_rays
from jaxrt.film.memory import check_film_fits
from jaxrt.film.splat import accumulate, develop, develop_jax, film_channels
from jaxrt.integrators import INTEGRATORS, optimal_mis, path_refill
from jaxrt.integrators.path_refill import path_film, samples_per_call
from jaxrt.sampling.rng import base_key
from jaxrt.scene.compile import compile_scene
from jaxrt.scene.load import load_description
from jaxrt.scene.types import CompiledScene, Scene, SceneSpec
from jaxrt.xla.compile_cache import enable_compile_cache
from jaxrt.xla.program_cache import load_or_compile, tagged
from jaxrt.xla.upload import to_device


@dataclasses.dataclass
class RenderResult:
    """A finished (or interrupted) render.

    - `image`: (H, W, 3) float32 per-pixel sample mean (linear radiance).
    - `second_moment`: (H, W, 3) per-pixel mean of squared samples, so the variance of
      one sample is ``second_moment - image**2`` and that of the mean is that / spp.
      For a splatting film (whose pixel is a weighted ratio over neighbouring
      pixels' samples) it is the equivalent moment ``image**2 + (spp - 1) variance``,
      so the moment formula ``(m2 - m1^2) / (spp - 1)`` gives back `variance`.
    - `pixel_variance`: (H, W, 3) the variance of the pixel estimate where the film
      provides it directly (splatting: the ratio estimator's delta-method
      variance, :func:`jaxrt.film.splat.develop`), else None.
    - `spp`: samples per pixel actually taken; `seed`.
    - `compile_seconds`: tracing + XLA compilation (0 when cached); `render_seconds`:
      wall time of the sample passes only.
    - `rays_traced`: camera, shadow and bounce rays, all passes.
    - `interrupted`: True if stopped early (Ctrl-C); the image holds the passes done.
    - `rr_terminated`: paths ended by Russian roulette (path integrator), all passes.
    - `counters`: every counter the passes reported, summed (the path tracer's
      slot schedule adds ``vertices`` and ``lane_slots``: their ratio is the share
      of shaded lanes that held a live path).
    """

    image: np.ndarray
    second_moment: np.ndarray
    spp: int
    seed: int
    compile_seconds: float
    render_seconds: float
    rays_traced: int
    interrupted: bool = False
    rr_terminated: int = 0
    counters: dict = dataclasses.field(default_factory=dict)
    pixel_variance: np.ndarray | None = None

    @property
    def variance(self) -> np.ndarray:
        """Per-pixel variance of the mean (H, W, 3), unbiased (divides by spp - 1);
        for a splatting film the delta-method variance of its ratio (`pixel_variance`,
        defined from spp 1 on: a pixel gathers samples of its neighbours too)."""
        if self.pixel_variance is not None:
            return self.pixel_variance
        if self.spp < 2:
            return np.full_like(self.image, np.nan)
        var_sample = np.maximum(self.second_moment - self.image**2, 0.0) * self.spp / (self.spp - 1)
        return var_sample / self.spp

    def metadata(self) -> dict:
        return {
            "spp": self.spp,
            "seed": self.seed,
            "render_time_s": round(self.render_seconds, 6),
            "compile_time_s": round(self.compile_seconds, 6),
            "rays_traced": str(self.rays_traced),
            "rr_terminated": str(self.rr_terminated),
        }


def _sample_pass(scene: Scene, spec: SceneSpec, key, sample, total, total_sq):
    pixels = jnp.arange(spec.width * spec.height, dtype=jnp.int32)
    origins, directions, t_min = sample_primary_rays(scene.camera, spec.camera, spec.width, key, sample, pixels)
    radiance, counters = INTEGRATORS[spec.integrator](scene, spec, key, sample, pixels, origins, directions, t_min)
    if spec.camera.filter_method == "splat":
        film_xy = sample_film_positions(scene.camera, spec.camera, spec.width, key, sample, pixels)
        total, total_sq = accumulate(
            scene.camera, spec.camera, total, total_sq, pixels, film_xy, radiance, jnp.ones(pixels.shape, bool)
        )
        return total, total_sq, counters
    return total + radiance, total_sq + radiance * radiance, counters


def _refill_pass(scene: Scene, spec: SceneSpec, slots: int, key, sample, n_samples, total, total_sq):
    film, film_sq, counters = path_film(scene, spec, key, sample, n_samples, slots)
    return total + film, total_sq + film_sq, counters


# How each pass is jitted (the spec, and the refill pass's slot count, are static; the
# films are donated), for the module's own jits and the program cache's named ones.
_PASS_JIT = {
    _sample_pass: {"static_argnums": 1, "donate_argnums": (4, 5)},
    _refill_pass: {"static_argnums": (1, 2), "donate_argnums": (6, 7)},
}
_jitted_pass = jax.jit(_sample_pass, **_PASS_JIT[_sample_pass])
_jitted_refill_pass = jax.jit(_refill_pass, **_PASS_JIT[_refill_pass])


def render_image(scene: Scene, spec: SceneSpec, key: jax.Array, spp: int) -> jax.Array:
    """The mean of `spp` sample passes as an (H, W, 3) array: a pure function of the
    scene's arrays, to jit and differentiate (``jax.grad`` / ``jax.jvp``) with
    respect to emitter and material parameters.

    It computes the same estimator with the same random numbers as :func:`render`
    (pass ``k`` uses sample index ``k`` of ``key``).  Sampled directions, pdfs, MIS
    weights and RR decisions are detached inside the integrator, and ray traversal
    runs on detached rays, so the derivative is that of the unbiased estimator with
    visibility held fixed.  A splatting film gives its ratio ``sum w L / sum w``
    (the weights hold no parameters).
    """
    n = spec.width * spec.height
    c1, c2 = film_channels(spec.camera)
    zeros = jnp.zeros((n, c1), jnp.float32)

    def one(sample, total):
        total, _, _ = _sample_pass(scene, spec, key, sample, total, jnp.zeros((n, c2), jnp.float32))
        return total

    total = jax.lax.fori_loop(0, spp, one, zeros)
    return develop_jax(total, spec.camera, spp).reshape(spec.height, spec.width, 3)


def render_image_vjp(scene_of: Callable, x, spec: SceneSpec, key: jax.Array, spp, cotangent: jax.Array):
    """Reverse mode of :func:`render_image`: the cotangent of `x` for
    ``render_image(scene_of(x), spec, key, spp)`` at an image cotangent (H, W, 3).

    The adjoint runs one sample pass at a time (each pass recomputed under
    ``jax.vjp``, its path vertices checkpointed), so memory holds one pass whatever
    `spp`, and `spp` may be traced, unlike ``jax.grad`` of :func:`render_image`, whose
    sample loop needs a static count.  `scene_of` maps `x` (any pytree of floats, the
    fitted values) to the scene; it is re-applied inside every pass.  A splatting
    film's ratio ``sum w L / sum w`` takes its weight sums from one primal pass over
    the same samples first.
    """
    n = spec.width * spec.height
    c1, c2 = film_channels(spec.camera)
    zeros = jnp.zeros((n, c1), jnp.float32)

    def first_moment(xx, sample):
        total, _, _ = _sample_pass(scene_of(xx), spec, key, sample, zeros, jnp.zeros((n, c2), jnp.float32))
        return total

    # A box film's estimate is linear in the totals, so its cotangent needs none.
    total = zeros
    if spec.camera.filter_method == "splat":
        total = jax.lax.fori_loop(0, spp, lambda k, t: t + first_moment(x, k), zeros)
    _, develop_vjp = jax.vjp(lambda t: develop_jax(t, spec.camera, spp), total)
    (ct_total,) = develop_vjp(jnp.reshape(cotangent, (n, 3)).astype(jnp.float32))

    def one(sample, grad):
        _, pass_vjp = jax.vjp(lambda xx: first_moment(xx, sample), x)
        (g,) = pass_vjp(ct_total)
        return jax.tree_util.tree_map(jnp.add, grad, g)

    return jax.lax.fori_loop(0, spp, one, jax.tree_util.tree_map(jnp.zeros_like, x))


_compiled: dict = {}


def _uses_refill(spec: SceneSpec) -> bool:
    return spec.integrator == "path"


def _compiled_pass(scene: Scene, spec: SceneSpec, args, program_cache: bool = False) -> tuple[Callable, float]:
    """The compiled pass and its compile time (0 when cached).  The path tracer's
    pass also depends on the path-slot count in force (PATH_SLOTS), a static value.
    With `program_cache`, the compiled program is also kept on disk by this key
    (:mod:`jaxrt.xla.program_cache`), so a later process skips tracing it."""
    leaves, tree = jax.tree_util.tree_flatten((scene, args))
    slots = path_refill.PATH_SLOTS if _uses_refill(spec) else None
    # PATHS_PER_SLOT sizes a splatting film's item buffer, so it is part of the program.
    cache_key = (
        spec, tree, tuple((x.shape, str(x.dtype)) for x in leaves), jax.local_device_count(), slots,
        path_refill.PATHS_PER_SLOT,
    )  # fmt: skip
    if cache_key in _compiled:
        return _compiled[cache_key], 0.0
    # The Python API keeps compiled programs on disk as the command line does
    # (JAXRT_CACHE_DIR= turns it off; a cache the caller configured is kept).
    directory = enable_compile_cache()
    start = time.perf_counter()
    fn, jitted, static = (
        (_refill_pass, _jitted_refill_pass, (spec, slots)) if _uses_refill(spec) else (_sample_pass, _jitted_pass, (spec,))
    )
    if program_cache and directory is not None:
        # Named by the program cache's key (see jaxrt.xla.program_cache.tagged).
        lower = lambda tag: jax.jit(tagged(fn, tag), **_PASS_JIT[fn]).lower(scene, *static, *args)  # noqa: E731
        compiled = load_or_compile(directory, ("sample pass", *cache_key), lower)
    else:
        compiled = jitted.lower(scene, *static, *args).compile()
    _compiled[cache_key] = compiled
    return compiled, time.perf_counter() - start


def lower_pass(compiled_scene: CompiledScene):
    """The lowered (not compiled) sample pass of a scene, for inspecting its program."""
    scene, spec = compiled_scene.scene, compiled_scene.spec
    total, total_sq = _empty_films(spec)
    if _uses_refill(spec):
        return _jitted_refill_pass.lower(
            scene, spec, path_refill.PATH_SLOTS, base_key(0), jnp.int32(0), jnp.int32(1), total, total_sq
        )
    return _jitted_pass.lower(scene, spec, base_key(0), jnp.int32(0), total, total_sq)


def _empty_films(spec: SceneSpec):
    c1, c2 = film_channels(spec.camera)
    c1 += optimal_mis.statistics_channels(spec.optimal_mis)
    n = spec.width * spec.height
    return to_device(np.zeros((n, c1), np.float32)), to_device(np.zeros((n, c2), np.float32))


def render(
    scene: CompiledScene | str,
    spp: int | None = None,
    seed: int = 0,
    *,
    progress: bool = True,
    on_pass: Callable[[int], None] | None = None,
    seconds: float | None = None,
    program_cache: bool = False,
) -> RenderResult:
    """Render a scene progressively.

    **Arguments:**

    - `scene`: a :class:`CompiledScene` (from :func:`jaxrt.load_scene`) or a path.
    - `spp`: samples per pixel (default: the scene's film spp).
    - `seed`: the root of every random number of the render.
    - `progress`: show a progress bar (passes, samples/s, ETA) on stderr.
    - `on_pass`: called with the number of finished passes after each one.
    - `seconds`: a time budget: stop after the first pass that ends once this many
      seconds of rendering (``render_seconds``' clock, compile excluded) are used;
      `spp` is then an upper bound.
    - `program_cache`: also keep the compiled pass on disk under a key of the scene's
      structure and jaxrt's source, so that a later process skips tracing and
      lowering it (about 0.8 s for the Cornell box; :mod:`jaxrt.xla.program_cache`).
      The command line sets it; off by default because a function replaced at run
      time (monkeypatched) is not part of the key.

    **Returns:** a :class:`RenderResult`.  Ctrl-C stops after the current pass and
    returns what was rendered, with ``interrupted=True``.
    """
    if isinstance(scene, str) or hasattr(scene, "__fspath__"):
        scene = compile_scene(load_description(scene))
    spec = scene.spec
    spp = scene.description.film.spp if spp is None else int(spp)
    if spp < 1:
        raise ValueError(f"spp must be >= 1, got {spp}")
    check_film_fits(spec.camera, file=scene.description.file or None)
    n = spec.width * spec.height
    key = base_key(seed)
    total, total_sq = _empty_films(spec)
    refill = _uses_refill(spec)
    if refill:
        # Path tracing runs several samples per call so that its path slots stay busy
        # (see jaxrt.integrators.path_refill); other integrators one per call.
        paths = None if seconds is None else path_refill.PATHS_PER_SLOT_TIMED
        chunk = samples_per_call(spec, jax.local_device_count(), paths_per_slot=paths)
        run, compile_seconds = _compiled_pass(
            scene.scene, spec, (key, jnp.int32(0), jnp.int32(1), total, total_sq), program_cache
        )
    else:
        chunk = 1
        run, compile_seconds = _compiled_pass(scene.scene, spec, (key, jnp.int32(0), total, total_sq), program_cache)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=spp, unit="spp", desc="render", dynamic_ncols=True, leave=True)
    rays, rr_terminated, done, interrupted = 0, 0, 0, False
    totals: dict = {}
    arrays = scene.scene
    # mis: optimal solves its weights after the passes that end at these spp.
    updates = optimal_mis.update_points(spp) if spec.optimal_mis else []
    start = time.perf_counter()
    try:
        while done < spp:
            take = min(chunk, spp - done, *(u - done for u in updates if u > done))
            if refill:
                total, total_sq, counters = run(arrays, key, jnp.int32(done), jnp.int32(take), total, total_sq)
            else:
                total, total_sq, counters = run(arrays, key, jnp.int32(done), total, total_sq)
            rays += int(counters["rays"])  # also waits for the pass, so timing and progress are honest
            rr_terminated += int(counters.get("rr_terminated", 0))
            for name, value in counters.items():
                totals[name] = totals.get(name, 0) + int(value)
            done += take
            if done in updates:
                alpha = optimal_mis.solve_alpha(np.array(total[:, 3:]), done, spec.optimal_mis)
                arrays = dataclasses.replace(arrays, integrator={**arrays.integrator, "mis_alpha": to_device(alpha)})
            if bar is not None:
                elapsed = max(time.perf_counter() - start, 1e-9)
                bar.update(take)
                bar.set_postfix_str(f"{done * n / elapsed / 1e6:.2f} Msamples/s, {rays / elapsed / 1e6:.2f} Mrays/s")
            if on_pass is not None:
                on_pass(done)
            if seconds is not None and time.perf_counter() - start >= seconds:
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    render_seconds = time.perf_counter() - start
    total = np.asarray(total)[:, :3] if spec.optimal_mis else np.asarray(total)  # without the statistics
    mean, second, variance = develop(total, np.asarray(total_sq), done, spec.camera)
    shape = (spec.height, spec.width, 3)
    mean, second = mean.reshape(shape), second.reshape(shape)
    if variance is not None:
        variance = variance.reshape(shape).astype(np.float32)
    return RenderResult(
        image=mean.astype(np.float32),
        second_moment=second.astype(np.float32),
        spp=done,
        seed=seed,
        compile_seconds=compile_seconds,
        render_seconds=render_seconds,
        rays_traced=rays,
        interrupted=interrupted,
        rr_terminated=rr_terminated,
        counters=totals,
        pixel_variance=variance,
    )

