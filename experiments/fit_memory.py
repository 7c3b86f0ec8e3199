"""Peak memory of a fit's step program at a larger film: one residual-and-Jacobian
evaluation (independent samples) of configs/fit-point.yaml's problem re-rendered at
SIZE x SIZE, in this fresh process.

    python experiments/fit_memory.py [--size 256] [--spp 16]

Prints the process's peak resident memory after loading and after the evaluation.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxrt
from jaxrt.fitting import load_fit_config
from jaxrt.fitting.objective import Objective
from jaxrt.sampling.rng import base_key

ROOT = Path(__file__).resolve().parents[1]


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: kB


def main(argv=None) -> int:
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # compile times are measured cold: no disk cache
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--spp", type=int, default=16)
    args = parser.parse_args(argv)
    cfg = load_fit_config(ROOT / "configs" / "fit-point.yaml")
    scene = jaxrt.load_scene(cfg.scene_file, width=args.size, height=args.size)
    cfg = dataclasses.replace(cfg, scene=scene, target=np.zeros((args.size, args.size, 3), np.float32),
                              weight=np.ones((args.size, args.size), np.float32))
    obj = Objective(cfg)
    z = jnp.asarray(obj.coords.from_values({f.parameter.name: f.init for f in cfg.parameters}))
    a = obj.args(scene.scene, base_key(1), base_key(2), args.spp)
    loaded = _peak_mb()
    t = time.perf_counter()
    value, jac = jax.jit(obj._value_and_jacobian)(z, a)
    jax.block_until_ready(jac)
    print(f"{args.size}x{args.size}, {args.spp} spp, {obj.coords.size} scalars: residuals {value.shape}, "
          f"Jacobian {jac.shape}, {time.perf_counter() - t:.1f} s with compile; "
          f"peak RSS {loaded:.0f} MB after loading, {_peak_mb():.0f} MB after the evaluation")
    return 0


if __name__ == "__main__":
    sys.exit(main())
