"""Where a path vertex spends its time: one jitted path vertex on one CPU device,
timed, then traced with JAX's profiler and broken down by XLA kernel.

Run:
    python experiments/profile_vertex.py scenes/mitsuba/mis-plates.xml [--lanes 8192]
        [--depth 1] [--top 25] [--hlo]
    python experiments/profile_vertex.py scenes/mitsuba/thinlens.xml --render 16

`--scopes` adds the kernel time summed by stage: each material kind's BSDF code,
each emitter kind's NEE, the ray queries, and the rest.

`--render SPP` profiles a whole render instead (the slot-refill loop on every host
device: vertex, film, refill with fresh camera rays), kernels summed over devices.
With `--loops` it also groups the leaf kernels by their number of runs (the kernels
of one loop body run equally often) and compares their summed time per device with
the untraced render's: on envmap-sun about half of a render was between kernels,
three quarters of the runs the BVH walk's steps (2026-12-18).

The lanes hold the camera rays of pixels 0 .. lanes-1 (wrapping over the film),
advanced by `--depth` vertices first, so the timed vertex sees the mix of
materials and live lanes a render would at that depth.  The vertex is the one the
slot-refill schedule runs (traversal unsharded).  Prints the vertex's median time
over repetitions, then the `--top` kernels of the profiler trace by total time with
their share, and the number of kernels; `--hlo` also prints the compiled program's
operation counts before and after fusion (how much XLA duplicates into fusions).

This is a diagnostic, not a benchmark: times are per device (one core) and move
with the machine's load; compare variants within one run.
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import os
import pathlib
import re
import statistics
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def vertex_program(scene_path: str, lanes: int, depth: int):
    """(jitted vertex, its scene and state arguments)."""
    sys.path.insert(0, str(ROOT))
    import jax
    import jax.numpy as jnp

    import jaxrt
    from jaxrt.camera import primary_t_max, sample_primary_rays
    from jaxrt.integrators.path import PathState, path_vertex
    from jaxrt.integrators.path_refill import _LOCAL
    from jaxrt.sampling.rng import Streams

    cs = jaxrt.load_scene(scene_path)
    scene, spec = cs.scene, cs.spec
    device = jax.devices()[0]
    key = jax.random.key(0)
    n_pix = spec.width * spec.height
    pixel = jnp.arange(lanes, dtype=jnp.int32) % n_pix
    sample = jnp.arange(lanes, dtype=jnp.int32) // n_pix

    @jax.jit
    def start(scene, key):
        o, d, t_min = sample_primary_rays(scene.camera, spec.camera, spec.width, key, sample, pixel)
        return PathState.start(o, d, t_min, pixel, sample, t_max=primary_t_max(scene.camera, d))

    @jax.jit
    def vertex(scene, key, state):
        streams = Streams.of(key, spec.max_depth + 1)
        return path_vertex(scene, spec, _LOCAL, streams, state)

    scene = jax.device_put(scene, device)
    key = jax.device_put(key, device)
    state = start(scene, key)
    for _ in range(depth):
        state, _, _ = vertex(scene, key, state)
    return vertex, (scene, key, state)


def median_ms(fn, args, reps: int) -> float:
    import jax

    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


_CONTAINERS = ("while", "conditional", "call")  # spans that enclose kernels


def kernel_times(fn, args, reps: int, runs: dict | None = None) -> tuple[dict, int]:
    """Total microseconds per kernel name over `reps` calls, and kernels per call;
    `runs`, if given, receives each name's number of runs."""
    import jax

    with tempfile.TemporaryDirectory() as tmp:
        with jax.profiler.trace(tmp, create_perfetto_trace=True):
            for _ in range(reps):
                jax.block_until_ready(fn(*args))
        (trace,) = pathlib.Path(tmp).rglob("perfetto_trace.json.gz")
        events = json.loads(gzip.decompress(trace.read_bytes()))
    events = events["traceEvents"] if isinstance(events, dict) else events
    totals: dict = collections.defaultdict(float)
    count = 0
    for e in events:
        name = e.get("name", "")
        # Kernels are the events named by HLO instructions; the rest are the
        # runtime's and Python's own spans (which enclose the kernels).
        if e.get("ph") != "X" or not re.match(r"^[a-z][a-z0-9_\-]*(\.\d+)?$", name):
            continue
        totals[name] += float(e.get("dur", 0.0))
        count += 1
        if runs is not None:
            runs[name] = runs.get(name, 0) + 1
    return totals, count // max(reps, 1)


def hlo_counts(fn, args) -> None:
    """Operation counts in the HLO before and after XLA's optimisation."""
    lowered = fn.lower(*args)
    before = lowered.as_text(dialect="hlo")
    after = lowered.compile().as_text()
    op = re.compile(r"=\s*[a-z0-9\[\]{},: ]*?\s([a-z\-]+)\(")
    cb = collections.Counter(m.group(1) for m in op.finditer(before))
    ca = collections.Counter(m.group(1) for m in op.finditer(after))
    print("\n| op | before fusion | after | ratio |\n|---|---|---|---|")
    for name, n in sorted(ca.items(), key=lambda kv: -kv[1])[:20]:
        print(f"| {name} | {cb.get(name, 0)} | {n} | {n / max(cb.get(name, 0), 1):.2f} |")


_INSTRUCTION = re.compile(r"^\s*(?:ROOT )?%?([\w.\-]+) = .*? ([a-z][a-z\-]*)\((.*)$", re.M)
_SCOPES = ("material.", "emitter.")  # the named scopes jaxrt opens


def scope_of(op_name: str) -> str:
    """The stage a kernel belongs to, from its HLO op_name: the innermost of the
    named scopes the integrator opens (``material.<kind>``, ``emitter.<kind>``), else
    "ray query" inside the traversal's jit, else "other"."""
    parts = op_name.split("/")
    named = [q for q in parts if q.startswith(_SCOPES)]
    if named:
        return named[-1]
    return "ray query" if "jit(_query)" in parts else "other"


def scope_times(compiled_text: str, totals: dict) -> dict:
    """Kernel time summed by stage (:func:`scope_of`) over the instructions of the
    compiled program; containers (conditionals, loops, calls) are left out, since
    their spans enclose kernels."""
    scopes: dict = collections.defaultdict(float)
    for name, opcode, rest in _INSTRUCTION.findall(compiled_text):
        if name not in totals or opcode in _CONTAINERS:
            continue
        m = re.search(r'op_name="([^"]+)"', rest)
        scopes[scope_of(m.group(1) if m else "")] += totals[name]
    return scopes


def print_kernels(totals: dict, top: int, unit: str, per_unit_us: float) -> None:
    """The `top` kernels by total time, as a Markdown table in `unit` (microseconds
    divided by `per_unit_us`) with their share of all kernel time."""
    total = sum(totals.values())
    print(f"\n| kernel | {unit} | share |\n|---|---|---|")
    for name, us in sorted(totals.items(), key=lambda kv: -kv[1])[:top]:
        print(f"| {name} | {us / per_unit_us:.3f} | {us / total:.1%} |")


def profile_render(args) -> int:
    sys.path.insert(0, str(ROOT))
    import jaxrt

    cs = jaxrt.load_scene(args.scene)
    first = jaxrt.render(cs, spp=args.render, seed=0, progress=False)
    seconds = jaxrt.render(cs, spp=args.render, seed=1, progress=False).render_seconds
    runs: dict = {}
    totals, per_call = kernel_times(lambda: jaxrt.render(cs, spp=args.render, seed=2, progress=False).image, (), 1, runs)
    total = sum(totals.values())
    print(f"{args.scene}: render {seconds:.2f} s at {args.render} spp (compile {first.compile_seconds:.1f} s), "
          f"{per_call} kernel runs, {total / 1e6:.2f} s in kernels (all devices)")
    print_kernels(totals, args.top, "s", 1e6)
    if args.loops:
        print_loops(totals, runs, seconds, args.top)
    return 0


def print_loops(totals: dict, runs: dict, seconds: float, top: int) -> None:
    """Leaf kernels (containers left out) grouped by their number of runs: kernels of
    one loop body run equally often, so each group is about one loop's body.  With
    the leaf kernels' summed time per device against the untraced render time, it
    shows how much of a render is spent between kernels."""
    import jax

    leaf = {name: us for name, us in totals.items() if name.split(".")[0] not in _CONTAINERS}
    n_runs = sum(runs[name] for name in leaf)
    devices = jax.local_device_count()
    per_device = sum(leaf.values()) / 1e6 / devices
    print(f"\nleaf kernels: {n_runs} runs, mean {sum(leaf.values()) / max(n_runs, 1):.2f} us; "
          f"{per_device:.2f} s per device against a {seconds:.2f} s render ({devices} devices): "
          f"{max(0.0, 1 - per_device / seconds):.0%} of the render between kernels")
    groups: dict = collections.defaultdict(lambda: [0, 0.0])
    for name, us in leaf.items():
        g = groups[runs[name]]
        g[0] += 1
        g[1] += us
    print("\n| runs per kernel | kernels | runs | ms | us per run |\n|---|---|---|---|---|")
    for count, (kernels, us) in sorted(groups.items(), key=lambda kv: -kv[0] * kv[1][0])[:top]:
        print(f"| {count} | {kernels} | {count * kernels} | {us / 1e3:.1f} | {us / (count * kernels):.2f} |")


def main(argv=None) -> int:
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # compile times are measured cold: no disk cache
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("--lanes", type=int, default=8192)
    ap.add_argument("--depth", type=int, default=1, help="vertices to advance the lanes first")
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--hlo", action="store_true")
    ap.add_argument("--scopes", action="store_true", help="also sum kernel time by stage (material kind, emitter, ray query)")
    ap.add_argument("--render", type=int, default=0, metavar="SPP", help="profile a whole render at SPP")
    ap.add_argument(
        "--loops", action="store_true",
        help="with --render: leaf kernels grouped by run count (one group ~ one loop body), time between kernels",
    )
    args = ap.parse_args(argv)
    if args.render:
        return profile_render(args)
    fn, fargs = vertex_program(args.scene, args.lanes, args.depth)
    ms = median_ms(fn, fargs, args.reps)
    totals, per_call = kernel_times(fn, fargs, max(args.reps // 2, 1))
    reps = max(args.reps // 2, 1)
    total = sum(totals.values())
    print(f"{args.scene}: vertex {ms:.2f} ms per {args.lanes} lanes (median of {args.reps}), "
          f"{per_call} kernels per call, {total / reps / 1e3:.2f} ms in kernels per call")
    print_kernels(totals, args.top, "ms per call", reps * 1e3)
    if args.scopes:
        by_scope = scope_times(fn.lower(*fargs).compile().as_text(), totals)
        leaf = sum(by_scope.values())
        print("\n| stage | ms per call | share of kernel time |\n|---|---|---|")
        for name, us in sorted(by_scope.items(), key=lambda kv: -kv[1]):
            print(f"| {name} | {us / reps / 1e3:.3f} | {us / leaf:.1%} |")
    if args.hlo:
        hlo_counts(fn, fargs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
