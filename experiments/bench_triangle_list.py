"""Where a triangle list beats the BVH: ray-query cost against triangle count, same run.

Run:
    python experiments/bench_triangle_list.py [--rays 8192] [--repeats 10]

Scenes: closed cubes whose faces are g x g grids (`jaxrt.testing.rays.box_grid`,
12 g^2 triangles), the shape of a Cornell box's walls, plus the Cornell box itself.
Rays start inside at random points and leave in uniformly random directions, as
bounce rays of a path do; shadow queries (`occluded`) stop at t = 0.5.  Both
structures answer the same rays, unsharded on one device (the way the path
tracer's slot loop calls them), best of `--repeats`.  The list's cost grows with the
triangle count, the BVH's with its depth; `jaxrt.bvh.triangle_list.MAX_TRIANGLES`
is set from the crossover.

Prints a Markdown table and writes experiments/out/bench_triangle_list.json.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]


def best_ms(fn, args, repeats):
    import jax

    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rays", type=int, default=8192)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    import jax
    import jax.numpy as jnp

    import jaxrt
    from jaxrt.bvh.query import closest_hit, occluded
    from jaxrt.bvh.traverse import bvh_from_triangles
    from jaxrt.bvh.triangle_list import triangle_list
    from jaxrt.testing.rays import box_grid

    cases = [(f"cube, {g}x{g} grid faces", box_grid(g)) for g in (1, 2, 3, 4, 6)]
    cornell = jaxrt.load_scene(ROOT / "scenes" / "cornell-box.yaml", width=8, height=8, accel="list")
    cases.insert(2, ("Cornell box", np.asarray(cornell.scene.geometry.vertices)))
    rng = np.random.default_rng(0)
    n = args.rays
    closest = jax.jit(lambda acc, o, d: closest_hit(acc, o, d, 0.0, jnp.inf, shard=False))
    shadow = jax.jit(lambda acc, o, d: occluded(acc, o, d, 0.0, 0.5, shard=False))
    rows = []
    for name, tris in cases:
        lo, hi = tris.reshape(-1, 3).min(0), tris.reshape(-1, 3).max(0)
        o = jnp.asarray(rng.uniform(lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo), (n, 3)), jnp.float32)
        d = rng.normal(size=(n, 3))
        d = jnp.asarray(d / np.linalg.norm(d, axis=1, keepdims=True), jnp.float32)
        bvh, lst = bvh_from_triangles(tris), triangle_list(tris)
        row = {"scene": name, "triangles": int(len(tris))}
        for label, fn in (("closest", closest), ("occluded", shadow)):
            row[f"bvh_{label}_ms"] = best_ms(fn, (bvh, o, d), args.repeats)
            row[f"list_{label}_ms"] = best_ms(fn, (lst, o, d), args.repeats)
        rows.append(row)
        print(json.dumps(row), flush=True)

    print(f"\n{n} rays, one device, best of {args.repeats}; ratio = BVH time / list time (> 1: the list is faster)\n")
    print("| scene | triangles | closest: BVH ms | list ms | ratio | occluded: BVH ms | list ms | ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['scene']} | {r['triangles']} | {r['bvh_closest_ms']:.2f} | {r['list_closest_ms']:.2f} | "
            f"{r['bvh_closest_ms'] / r['list_closest_ms']:.2f} | {r['bvh_occluded_ms']:.2f} | "
            f"{r['list_occluded_ms']:.2f} | {r['bvh_occluded_ms'] / r['list_occluded_ms']:.2f} |"
        )
    out = ROOT / "experiments" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_triangle_list.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
