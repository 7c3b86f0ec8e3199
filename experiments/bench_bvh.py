"""BVH benchmark: build time, traversal throughput against Embree, memory, compile time.

Run:  python experiments/bench_bvh.py [--rays 1000000] [--devices 2] [--quick]

Everything is measured in one run, on the same rays, so the ratios are meaningful on
a shared, noisy machine (absolute numbers are not).  Embree is used through trimesh's
ray interface backed by `embreex` (single ray queries, one thread), and through
embreex directly; both are the yardstick.

`--devices N` splits the CPU into N XLA host devices (jaxrt's default is one per
core; the count must be fixed before JAX starts, so this script sets
JAXRT_HOST_DEVICES itself) and jaxrt shards each ray batch across them.

Writes experiments/out/bench_bvh.json and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import resource
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rays", type=int, default=1_000_000, help="rays per batch (default 1M)")
    p.add_argument("--devices", type=int, default=1, help="XLA host devices to shard rays over")
    p.add_argument("--quick", action="store_true", help="smaller meshes and batches, for a smoke run")
    p.add_argument("--sweep", action="store_true", help="also sweep slots / steps per refill / leaf size")
    p.add_argument("--repeats", type=int, default=3, help="timed repetitions (the best is reported)")
    return p.parse_args()


ARGS = _args() if __name__ == "__main__" else None
if ARGS is not None:
    # jaxrt shards ray batches over host devices itself; choose how many before JAX
    # starts (see jaxrt/xla/host_devices.py).
    os.environ["JAXRT_HOST_DEVICES"] = str(ARGS.devices)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402

sys.path.insert(0, str(ROOT))
from jaxrt.bvh.build import build_bvh, sah_cost  # noqa: E402
from jaxrt.bvh.layout import threaded_nodes  # noqa: E402
from jaxrt.bvh.query import closest_hit, occluded
from jaxrt.bvh.traverse import bvh_from_triangles
from jaxrt.transform import look_at  # noqa: E402


def _bunny(subdivisions: int) -> trimesh.Trimesh:
    m = trimesh.load(ROOT / "scenes" / "meshes" / "stanford-bunny.obj", force="mesh", process=False)
    v, f = m.vertices, m.faces
    for _ in range(subdivisions):
        v, f = trimesh.remesh.subdivide(v, f)
    return trimesh.Trimesh(v, f, process=False)


def _best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def primary_rays(mesh: trimesh.Trimesh, n: int):
    """A pinhole camera framing the mesh, sqrt(n) x sqrt(n) pixel centres."""
    side = int(round(np.sqrt(n)))
    lo, hi = mesh.bounds
    centre, extent = 0.5 * (lo + hi), (hi - lo).max()
    m = look_at(centre + np.array([0.3, 0.2, 1.0]) * 1.6 * extent, centre, [0, 1, 0])
    tan = np.tan(np.radians(40) / 2)
    y, x = np.mgrid[0:side, 0:side] + 0.5
    d = np.stack([-(2 * x / side - 1) * tan, -(2 * y / side - 1) * tan, np.ones_like(x)], -1).reshape(-1, 3)
    d = d @ m[:3, :3].T
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(m[:3, 3], d.shape)
    return o.astype(np.float32), d.astype(np.float32)


def incoherent_rays(mesh: trimesh.Trimesh, n: int, seed: int = 0):
    """Bounce-like rays: from random surface points (offset along the normal) in
    uniformly random directions on the outer hemisphere."""
    rng = np.random.default_rng(seed)
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    normals = mesh.face_normals[faces]
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where((np.sum(d * normals, 1) < 0)[:, None], -d, d)
    o = points + normals * 1e-5 * (mesh.bounds[1] - mesh.bounds[0]).max()
    return o.astype(np.float32), d.astype(np.float32)


def embree_closest(mesh, o, d, repeats):
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    tri = RayMeshIntersector(mesh)
    tri.intersects_first(o[:16], d[:16])
    t_trimesh = _best_of(lambda: tri.intersects_first(o, d), repeats)
    prim = tri.intersects_first(o, d)
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, mesh.vertices[mesh.faces].astype(np.float32))
    t_raw = _best_of(lambda: scene.run(o, d, output=0), repeats)
    occ_scene_t = _best_of(lambda: scene.run(o, d, query="OCCLUDED"), repeats)
    return t_trimesh, t_raw, occ_scene_t, prim


def jaxrt_rays(bvh, o, d, *, devices, repeats, slots=None, steps=None, any_hit=False):
    kw = {}
    if slots:
        kw["slots"] = slots
    if steps:
        kw["steps_per_refill"] = steps
    if any_hit:
        fn = lambda b, oo, dd: occluded(b, oo, dd, 0.0, jnp.inf, **kw)  # noqa: E731
    else:
        fn = lambda b, oo, dd: closest_hit(b, oo, dd, 0.0, jnp.inf, **kw).prim  # noqa: E731
    assert jax.local_device_count() == devices, (jax.local_device_count(), devices)
    f = jax.jit(fn)
    o, d = jnp.asarray(o), jnp.asarray(d)
    t0 = time.perf_counter()
    compiled = f.lower(bvh, o, d).compile()
    compile_s = time.perf_counter() - t0
    out = compiled(bvh, o, d)
    out.block_until_ready()
    run_s = _best_of(lambda: compiled(bvh, o, d).block_until_ready(), repeats)
    mem = compiled.memory_analysis()
    temp = getattr(mem, "temp_size_in_bytes", None) if mem is not None else None
    return run_s, compile_s, np.asarray(out), temp


def main():
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # compile times are measured cold: no disk cache
    args = ARGS
    results = {"devices": args.devices, "jax": jax.__version__, "cpu_count": os.cpu_count()}
    rows = []
    n_rays = 65536 if args.quick else args.rays

    # --- Build time on a ~1M-triangle mesh.
    big = _bunny(1 if args.quick else 2)
    big_tris = big.vertices[big.faces].astype(np.float32)
    t0 = time.perf_counter()
    b = build_bvh(big_tris, leaf_size=4)
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    threaded_nodes(b)
    layout_s = time.perf_counter() - t0
    results["build"] = {
        "triangles": int(len(big_tris)),
        "build_s": build_s,
        "layout_s": layout_s,
        "nodes": b.n_nodes,
        "depth": b.depth,
        "sah_cost": sah_cost(b),
    }
    print(f"build: {len(big_tris):,} triangles in {build_s:.2f} s (+ {layout_s:.2f} s threaded layout), "
          f"{b.n_nodes:,} nodes, depth {b.depth}", flush=True)
    del b, big_tris

    # --- Traversal on a >= 100k-triangle mesh.
    mesh = _bunny(0 if args.quick else 1)
    tris = mesh.vertices[mesh.faces].astype(np.float32)
    bvh = bvh_from_triangles(tris, leaf_size=4)
    results["traversal_mesh_triangles"] = int(len(tris))
    print(f"traversal mesh: {len(tris):,} triangles; {n_rays:,} rays per batch; {args.devices} device(s)", flush=True)

    for kind, (o, d) in (("primary", primary_rays(mesh, n_rays)), ("incoherent", incoherent_rays(mesh, n_rays))):
        n = len(o)
        e_trimesh, e_raw, e_occ, e_prim = embree_closest(mesh, o, d, args.repeats)
        run_s, compile_s, prim, temp = jaxrt_rays(bvh, o, d, devices=args.devices, repeats=args.repeats)
        occ_s, _, occ, _ = jaxrt_rays(bvh, o, d, devices=args.devices, repeats=args.repeats, any_hit=True)
        agree = float(np.mean((prim >= 0) == (e_prim >= 0)))
        same_prim = float(np.mean(prim == e_prim))
        row = {
            "rays": kind,
            "n": n,
            "jaxrt_closest_mrays_s": n / run_s / 1e6,
            "jaxrt_occluded_mrays_s": n / occ_s / 1e6,
            "embree_trimesh_mrays_s": n / e_trimesh / 1e6,
            "embree_raw_mrays_s": n / e_raw / 1e6,
            "embree_occluded_mrays_s": n / e_occ / 1e6,
            "ratio_vs_trimesh_embree": e_trimesh / run_s,
            "ratio_vs_raw_embree": e_raw / run_s,
            "ratio_per_core_vs_trimesh_embree": e_trimesh / run_s / args.devices,
            "occluded_ratio_vs_raw_embree": e_occ / occ_s,
            "compile_s": compile_s,
            "temp_bytes": temp,
            "hit_agreement_with_embree": agree,
            "same_prim_as_embree": same_prim,
            "hit_fraction": float(np.mean(prim >= 0)),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)

        if args.sweep and kind == "incoherent":
            sweep = []
            for slots in (1024, 4096, 16384):
                for steps in (1, 2, 4, 8):
                    s_run, _, _, _ = jaxrt_rays(bvh, o, d, devices=args.devices, repeats=2, slots=slots, steps=steps)
                    sweep.append({"slots": slots, "steps_per_refill": steps, "mrays_s": n / s_run / 1e6,
                                  "ratio_vs_trimesh_embree": e_trimesh / s_run})
                    print("sweep", json.dumps(sweep[-1]), flush=True)
            for leaf in (1, 2, 4, 8):
                bl = bvh_from_triangles(tris, leaf_size=leaf)
                s_run, _, _, _ = jaxrt_rays(bl, o, d, devices=args.devices, repeats=2)
                sweep.append({"leaf_size": leaf, "mrays_s": n / s_run / 1e6, "ratio_vs_trimesh_embree": e_trimesh / s_run})
                print("sweep", json.dumps(sweep[-1]), flush=True)
            results["sweep"] = sweep

    results["traversal"] = rows
    results["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    print()
    print(f"| rays | jaxrt closest Mrays/s | Embree (trimesh) Mrays/s | ratio | Embree (raw) | ratio | "
          f"jaxrt occluded | Embree occluded | compile s | XLA temp MB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['rays']} | {r['jaxrt_closest_mrays_s']:.3f} | {r['embree_trimesh_mrays_s']:.3f} | "
              f"{r['ratio_vs_trimesh_embree']:.3f} | {r['embree_raw_mrays_s']:.3f} | {r['ratio_vs_raw_embree']:.3f} | "
              f"{r['jaxrt_occluded_mrays_s']:.3f} | {r['embree_occluded_mrays_s']:.3f} | {r['compile_s']:.1f} | "
              f"{(r['temp_bytes'] or 0) / 2**20:.0f} |")
    print(f"\nmax RSS of the whole benchmark process: {results['max_rss_mb']:.0f} MB")
    out = ROOT / "experiments" / "out"
    out.mkdir(parents=True, exist_ok=True)
    name = f"bench_bvh_{args.devices}dev_{n_rays}rays{'_sweep' if args.sweep else ''}.json"
    (out / name).write_text(json.dumps(results, indent=2))
    print(f"wrote {out / name}")


if __name__ == "__main__":
    main()
