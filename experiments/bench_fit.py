"""The bundled fit problems (configs/fit-*.yaml): time to converge, and the error of
every recovered parameter against the true value its scene file holds.

    python experiments/bench_fit.py [--only NAME] [--solver NAME]

Prints one table row per problem: steps, wall seconds (compilation included), the
first step's seconds (which compiles), and per parameter the worst relative error
per channel (intensities, radiances), the error over the scene's size (positions;
the size is the bounding-box diagonal) or the error in degrees (angles), against the
goals (2 %, 0.5 %, 0.3 degrees).  A second table measures the fit's program against
the render's at the fit's final spp: one Jacobian evaluation against one primal
render (same key and spp, run after compiling), and their compile times.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxrt
from jaxrt.fitting import load_fit_config
from jaxrt.fitting.objective import Objective
from jaxrt.sampling.rng import base_key
from jaxrt.scene.parameters import parameters

ROOT = Path(__file__).resolve().parents[1]


def _scene_size(cs) -> float:
    v = np.asarray(cs.scene.geometry.vertices, np.float64).reshape(-1, 3)
    return float(np.linalg.norm(v.max(0) - v.min(0)))


def _error(name: str, got, true, size: float) -> tuple[str, float, float]:
    got, true = np.asarray(got, np.float64), np.asarray(true, np.float64)
    if name.endswith("position"):
        return "of size", float(np.linalg.norm(got - true) / size), 0.005
    if name.endswith("angle"):
        return "degrees", float(np.max(np.abs(got - true))), 0.3
    return "relative", float(np.max(np.abs(got - true) / np.maximum(np.abs(true), 1e-12))), 0.02


def _costs(cfg) -> tuple[float, float, float, float]:
    """(primal compile s, primal run s, Jacobian compile s, Jacobian run s)."""
    obj = Objective(cfg)
    z = jnp.asarray(obj.coords.from_values({f.parameter.name: f.init for f in cfg.parameters}))
    args = obj.args(cfg.scene.scene, base_key(1), base_key(1), cfg.spp_max)
    out = []
    for fn in (jax.jit(obj.image), jax.jit(obj._value_and_jacobian)):
        t = time.perf_counter()
        compiled = fn.lower(z, args).compile()
        out.append(time.perf_counter() - t)
        jax.block_until_ready(compiled(z, args))
        t = time.perf_counter()
        for _ in range(3):
            jax.block_until_ready(compiled(z, args))
        out.append((time.perf_counter() - t) / 3)
    return tuple(out)


def main(argv=None) -> int:
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # compile times are measured cold: no disk cache
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="only the configs whose name contains this")
    parser.add_argument("--solver", default=None, help="override every config's solver")
    parser.add_argument("--no-costs", action="store_true", help="skip the program-cost table")
    args = parser.parse_args(argv)
    configs = [c for c in sorted((ROOT / "configs").glob("fit-*.yaml")) if args.only in c.stem]
    print("| problem | solver | steps | seconds | first step s | parameter | error | goal | met |")
    print("|---|---|---|---|---|---|---|---|---|")
    costs = []
    for config in configs:
        overrides = [f"solver={args.solver}"] if args.solver else []
        cfg = load_fit_config(config, overrides)
        truth = parameters(jaxrt.load_scene(cfg.scene_file))
        size = _scene_size(cfg.scene)
        with tempfile.TemporaryDirectory() as out:
            result = jaxrt.fit(cfg, out=out, progress=False)
        first = True
        for name, value in result.best_parameters.items():
            kind, err, goal = _error(name, value, truth[name], size)
            head = (f"| {config.stem} | {cfg.solver} | {result.steps} | {result.seconds:.1f} | "
                    f"{result.first_step_seconds:.1f} |" if first else "| | | | | |")
            shown = f"{err:.3g} deg" if kind == "degrees" else f"{100 * err:.2f} %"
            goal_shown = f"{goal} deg" if kind == "degrees" else f"{100 * goal:g} %"
            print(f"{head} {name} | {shown} | {goal_shown} | {'yes' if err <= goal else 'NO'} |", flush=True)
            first = False
        if not args.no_costs:
            costs.append((config.stem, cfg.spp_max, len(cfg.parameters), sum(f.init.size for f in cfg.parameters),
                          *_costs(cfg)))
    if costs:
        print("\n| problem | spp | parameters (scalars) | render compile s | render s | Jacobian compile s "
              "| Jacobian s | Jacobian / render | compile ratio |")
        print("|---|---|---|---|---|---|---|---|---|")
        for name, spp, n, scalars, pc, pr, jc, jr in costs:
            print(f"| {name} | {spp} | {n} ({scalars}) | {pc:.1f} | {pr:.3f} | {jc:.1f} | {jr:.3f} | "
                  f"{jr / pr:.2f}x | {jc / pc:.2f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
