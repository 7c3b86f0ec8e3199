"""Peak memory of one 1M-ray closest-hit batch, and traversal compile time.

Run:  python experiments/bench_memory.py [--rays 1000000] [--devices 1]

Memory is the process's peak resident set size (ru_maxrss), read before and after
the traversal in a fresh process, so the difference is what the batch itself costs
(ray arrays, slots, outputs, XLA temporaries), on top of the mesh and its BVH.  XLA's
own accounting of the compiled program's temporaries is printed beside it.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import resource
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
p = argparse.ArgumentParser()
p.add_argument("--rays", type=int, default=1_000_000)
p.add_argument("--devices", type=int, default=1)
args = p.parse_args()
os.environ["JAXRT_HOST_DEVICES"] = str(args.devices)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(ROOT / "experiments"))
sys.argv = sys.argv[:1]
import bench_bvh as bb  # noqa: E402

from jaxrt.bvh.query import closest_hit
from jaxrt.bvh.traverse import bvh_from_triangles


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


mesh = bb._bunny(1)
tris = mesh.vertices[mesh.faces].astype(np.float32)
bvh = bvh_from_triangles(tris)
o, d = bb.incoherent_rays(mesh, args.rays)
o, d = jnp.asarray(o), jnp.asarray(d)
jax.block_until_ready((bvh, o, d))
f = jax.jit(lambda b, oo, dd: closest_hit(b, oo, dd))
t0 = time.perf_counter()
compiled = f.lower(bvh, o, d).compile()
compile_s = time.perf_counter() - t0
before = rss_mb()
hit = compiled(bvh, o, d)
jax.block_until_ready(hit)
after = rss_mb()
mem = compiled.memory_analysis()
temp = getattr(mem, "temp_size_in_bytes", 0) / 2**20 if mem is not None else float("nan")
out = sum(x.nbytes for x in jax.tree_util.tree_leaves(hit)) / 2**20
print(f"{len(tris):,} triangles, {args.rays:,} rays, {jax.local_device_count()} device(s)")
print(f"traversal compile: {compile_s:.2f} s")
print(f"peak RSS before the batch: {before:.0f} MB; after: {after:.0f} MB; the batch added {after - before:.0f} MB")
print(f"XLA temporaries of the compiled traversal: {temp:.0f} MB; outputs {out:.0f} MB")
