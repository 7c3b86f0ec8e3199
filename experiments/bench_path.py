"""Path tracer benchmark: jaxrt against Mitsuba 3 on the Cornell box, same run.

Run:
    pip install mitsuba                      # not a project dependency: the yardstick
    apt-get install libllvm19                # Mitsuba's LLVM back end
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
        python experiments/bench_path.py [--spp 64] [--ref-spp 1024] [--size 256]
    python experiments/bench_path.py --sweep-slots [--spp 32]   # jaxrt only
    python experiments/bench_path.py --memory 1024 --spp 4      # jaxrt only, fresh process

Both renderers draw the same scene: `scenes/cornell-box.yaml` is Mitsuba's
`cornell_box()` (same geometry, colours and light), path traced to max depth 8 with
Russian roulette from depth 5 (Mitsuba's rule), the power heuristic and a box pixel
filter (Mitsuba's default Gaussian is switched to box to match).  The reference is
Mitsuba at `--ref-spp`.  relMSE = mean over pixels of (x - ref)^2 / (ref^2 + 1e-2).
Since relMSE falls as 1/spp for both, the time to reach equal error scales as
time x relMSE, and the ratio of those products is "time at equal error".

Writes experiments/out/bench_path.json and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import resource
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
EPS = 1e-2


def rel_mse(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.mean((x - ref) ** 2 / (ref**2 + EPS)))


def mitsuba_scene(size: int):
    import mitsuba as mi

    d = mi.cornell_box()
    d["sensor"]["film"]["width"] = size
    d["sensor"]["film"]["height"] = size
    d["sensor"]["film"]["rfilter"] = {"type": "box"}
    d["integrator"] = {"type": "path", "max_depth": 8, "rr_depth": 5}
    return mi.load_dict(d)


def sweep_slots(args):
    """jaxrt alone at 4096..32768 path slots per device (8192 again last, to show the
    drift of a shared machine): best of two renders each."""
    sys.path.insert(0, str(ROOT))
    import jaxrt
    from jaxrt import progressive
    from jaxrt.integrators import path_refill

    cs = jaxrt.load_scene(ROOT / "scenes" / "cornell-box.yaml", width=args.size, height=args.size)
    print("| path slots per device | samples per call | compile (s) | render (s) | Msamples/s |")
    print("|---|---|---|---|---|")
    rows = []
    for slots in (4096, 8192, 16384, 32768, 8192):
        path_refill.PATH_SLOTS = slots
        progressive._compiled.clear()
        first = jaxrt.render(cs, spp=1, seed=0, progress=False)
        t = min(jaxrt.render(cs, spp=args.spp, seed=s + 1, progress=False).render_seconds for s in range(2))
        chunk = path_refill.samples_per_call(cs.spec, __import__("jax").local_device_count())
        rows.append({"slots": slots, "samples_per_call": chunk, "compile_s": first.compile_seconds, "render_s": t})
        print(f"| {slots} | {chunk} | {first.compile_seconds:.1f} | {t:.2f} | {args.size**2 * args.spp / t / 1e6:.3f} |", flush=True)
    out = ROOT / "experiments" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_path_slots.json").write_text(json.dumps(rows, indent=2))


def memory(args):
    """Peak resident memory of the whole process rendering the Cornell box at
    SIZE x SIZE (imports, scene, compilation and the render), with the spp given."""
    sys.path.insert(0, str(ROOT))
    import jaxrt

    cs = jaxrt.load_scene(ROOT / "scenes" / "cornell-box.yaml", width=args.memory, height=args.memory)
    r = jaxrt.render(cs, spp=args.spp, seed=1, progress=False)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    util = r.counters["vertices"] / r.counters["lane_slots"]
    print(f"{args.memory}x{args.memory}, {args.spp} spp: compile {r.compile_seconds:.1f} s, render {r.render_seconds:.1f} s, "
          f"peak RSS {rss:.0f} MB, slot utilisation {util:.2f}")


def main():
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # compile times are measured cold: no disk cache
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--ref-spp", type=int, default=1024)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--slots", type=int, default=None, help="path slots per device (default: jaxrt's)")
    p.add_argument("--sweep-slots", action="store_true", help="only time jaxrt at several path-slot counts")
    p.add_argument("--memory", type=int, metavar="SIZE", help="only: peak RSS of a SIZE x SIZE jaxrt render (run in a fresh process)")
    args = p.parse_args()
    if args.sweep_slots:
        return sweep_slots(args)
    if args.memory:
        return memory(args)

    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    import drjit as dr

    scene = mitsuba_scene(args.size)
    t0 = time.perf_counter()
    ref = np.asarray(mi.render(scene, spp=args.ref_spp, seed=1000))
    ref_s = time.perf_counter() - t0
    print(f"reference: Mitsuba {args.ref_spp} spp in {ref_s:.1f} s", flush=True)
    # Warm up at two seeds (Mitsuba compiles kernels on first use, and its first
    # render at a second seed was slow again: see bench_mitsuba_scenes.py), then the
    # fastest of five renders; the first three are scored.
    mi.render(scene, spp=args.spp, seed=998)
    mi.render(scene, spp=args.spp, seed=999)
    m_times, m_err = [], []
    for seed in range(5):
        t0 = time.perf_counter()
        img = mi.render(scene, spp=args.spp, seed=seed + 1)
        dr.eval(img)
        img = np.asarray(img)
        m_times.append(time.perf_counter() - t0)
        if seed < 3:
            m_err.append(rel_mse(img, ref))
    m_time, m_rel = min(m_times), float(np.mean(m_err))

    sys.path.insert(0, str(ROOT))
    import jaxrt
    from jaxrt.integrators import path_refill

    if args.slots:
        path_refill.PATH_SLOTS = args.slots
    args.slots = path_refill.PATH_SLOTS

    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    cs = jaxrt.load_scene(ROOT / "scenes" / "cornell-box.yaml", width=args.size, height=args.size)
    first = jaxrt.render(cs, spp=1, seed=0, progress=False)
    j_times, j_err, rays = [], [], 0
    for seed in range(3):
        r = jaxrt.render(cs, spp=args.spp, seed=seed + 1, progress=False)
        j_times.append(r.render_seconds)
        j_err.append(rel_mse(r.image, ref))
        rays = r.rays_traced
        utilisation = r.counters["vertices"] / r.counters["lane_slots"]
    j_time, j_rel = min(j_times), float(np.mean(j_err))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    bias = float(np.mean(r.image) / np.mean(ref) - 1)
    accel = type(cs.scene.accel).__name__
    # Baseline in the same run: the same schedule through a BVH, the structure scenes
    # above jaxrt.bvh.triangle_list.MAX_TRIANGLES get (this 36-triangle box gets the
    # triangle list), best of two.
    cs_bvh = jaxrt.load_scene(ROOT / "scenes" / "cornell-box.yaml", width=args.size, height=args.size, accel="bvh")
    bvh_compile = jaxrt.render(cs_bvh, spp=1, seed=0, progress=False).compile_seconds
    bvh_time = min(jaxrt.render(cs_bvh, spp=args.spp, seed=s + 1, progress=False).render_seconds for s in range(2))
    # Baseline in the same run: the full-batch schedule (every lane shaded at every
    # vertex up to max depth), the one gradients use.
    import jax.numpy as jnp

    from jaxrt import progressive
    from jaxrt.sampling.rng import base_key

    n_pix = args.size * args.size
    fb_times = []
    for seed in range(2):
        key = base_key(seed + 1)
        total = jnp.zeros((n_pix, 3), jnp.float32)
        sq = jnp.zeros((n_pix, 3), jnp.float32)
        total, sq, c = progressive._jitted_pass(cs.scene, cs.spec, key, jnp.int32(0), total, sq)
        int(c["rays"])
        t0 = time.perf_counter()
        for s in range(1, args.spp + 1):
            total, sq, c = progressive._jitted_pass(cs.scene, cs.spec, key, jnp.int32(s), total, sq)
            int(c["rays"])
        fb_times.append(time.perf_counter() - t0)
    fb_time = min(fb_times)

    samples = args.size * args.size * args.spp
    row = {
        "size": args.size,
        "spp": args.spp,
        "ref_spp": args.ref_spp,
        "jaxrt_devices": __import__("jax").local_device_count(),
        "jaxrt_render_s": j_time,
        "jaxrt_compile_s": first.compile_seconds,
        "jaxrt_msamples_s": samples / j_time / 1e6,
        "jaxrt_mrays_s": rays / j_time / 1e6,
        "jaxrt_relmse": j_rel,
        "jaxrt_accel": accel,
        "jaxrt_bvh_render_s": bvh_time,
        "jaxrt_bvh_compile_s": bvh_compile,
        "list_over_bvh_speedup": bvh_time / j_time,
        "jaxrt_full_batch_schedule_s": fb_time,
        "slot_refill_speedup": fb_time / j_time,
        "slot_lane_utilisation": utilisation,
        "full_batch_lane_utilisation": r.counters["vertices"] / (args.spp * n_pix * cs.spec.max_depth),
        "path_slots": args.slots,
        "jaxrt_mean_relative_to_reference": bias,
        "mitsuba_render_s": m_time,
        "mitsuba_msamples_s": samples / m_time / 1e6,
        "mitsuba_relmse": m_rel,
        "time_ratio_equal_spp": j_time / m_time,
        "time_ratio_equal_error": (j_time * j_rel) / (m_time * m_rel),
        "peak_rss_mb": rss,
        "rss_before_jaxrt_mb": rss0,
    }
    print(json.dumps(row, indent=1))
    print()
    print("| renderer | time (s) | Msamples/s | relMSE | time x relMSE |")
    print("|---|---|---|---|---|")
    print(f"| jaxrt ({row['jaxrt_devices']} devices, {accel}) | {j_time:.2f} | {row['jaxrt_msamples_s']:.3f} | {j_rel:.2e} | {j_time * j_rel:.2e} |")
    print(f"| jaxrt through a BVH | {bvh_time:.2f} | {samples / bvh_time / 1e6:.3f} | | |")
    print(f"| jaxrt full-batch schedule | {fb_time:.2f} | {samples / fb_time / 1e6:.3f} | | |")
    print(f"| Mitsuba 3 llvm_ad_rgb | {m_time:.2f} | {row['mitsuba_msamples_s']:.3f} | {m_rel:.2e} | {m_time * m_rel:.2e} |")
    print(f"lane utilisation: slot schedule {utilisation:.2f}, full batch {row['full_batch_lane_utilisation']:.2f}")
    print(f"\ntime ratio at equal spp {row['time_ratio_equal_spp']:.1f}x, at equal error {row['time_ratio_equal_error']:.1f}x; "
          f"jaxrt compile {first.compile_seconds:.1f} s; mean brightness vs reference {bias:+.4f}")
    out = ROOT / "experiments" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_path.json").write_text(json.dumps(row, indent=2))


if __name__ == "__main__":
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    main()
