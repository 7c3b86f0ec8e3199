"""Forward against reverse mode for a fit's gradient: when does each pay?

    python experiments/bench_fit_modes.py [--spp 16] [--size 64]

A diffuse floor and sphere under an environment map of W x W/2 texels, the loss an L2
distance to a target.  For maps of 6 to 384 fitted scalars, one evaluation of the
loss and its gradient in forward mode (one tangent per scalar, the pass vectorised
over them; what Gauss-Newton's Jacobian costs too) and in reverse mode (adjoint
passes at an independent key, one sample pass at a time), after compiling, against
one primal render at the same spp, with each program's compile time.  The crossover
sets `FORWARD_MAX_SCALARS` in jaxrt/fitting/config.py.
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
import yaml

from jaxrt.fitting import load_fit_config
from jaxrt.fitting.objective import Objective
from jaxrt.image_io import write_image
from jaxrt.sampling.rng import base_key


def _scene(env: Path, size: int) -> dict:
    return {
        "camera": {"fov": 60, "look_at": {"origin": [0, 1.5, 2.5], "target": [0, 0.3, 0], "up": [0, 1, 0]}},
        "film": {"width": size, "height": size, "spp": 4}, "integrator": {"type": "path", "max_depth": 3},
        "materials": {"w": {"type": "diffuse", "reflectance": 0.7}},
        "shapes": [{"type": "rectangle", "material": "w", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}]},
                   {"type": "sphere", "material": "w", "center": [0, 0.4, 0], "radius": 0.4}],
        "emitters": [{"type": "envmap", "file": str(env)}],
    }


def _time(fn, *args, repeats=3) -> tuple[float, float]:
    t = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t
    jax.block_until_ready(compiled(*args))
    t = time.perf_counter()
    for _ in range(repeats):
        jax.block_until_ready(compiled(*args))
    return compile_s, (time.perf_counter() - t) / repeats


def main(argv=None) -> int:
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # compile times are measured cold: no disk cache
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--size", type=int, default=64, help="film width and height")
    parser.add_argument("--widths", default="2,4,8,16", help="map widths (the map is W x W/2)")
    args = parser.parse_args(argv)
    print(f"film {args.size}x{args.size}, {args.spp} spp, {jax.local_device_count()} host devices")
    print("| fitted scalars | render s | forward s | reverse s | forward / render | reverse / render "
          "| render compile s | forward compile s | reverse compile s |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for w in (int(x) for x in args.widths.split(",")):
            h = w // 2
            env = Path(tmp) / f"env{w}.exr"
            write_image(env, np.full((h, w, 3), 0.8, np.float32))
            scene = Path(tmp) / f"scene{w}.yaml"
            scene.write_text(yaml.safe_dump(_scene(env, args.size)))
            target = Path(tmp) / f"target{w}.exr"
            write_image(target, np.full((args.size, args.size, 3), 0.3, np.float32))
            row = []
            for mode in ("forward", "reverse"):
                cfg = load_fit_config({"scene": str(scene), "target": str(target), "solver": "adam", "spp": args.spp,
                                       "derivatives": mode, "parameters": {"emitters[0].texels": {"init": 0.6}}})
                obj = Objective(cfg)
                z = jnp.asarray(obj.coords.from_values({f.parameter.name: f.init for f in cfg.parameters}))
                a = obj.args(cfg.scene.scene, base_key(1), base_key(2), args.spp)
                if mode == "forward":
                    row.append(_time(obj.image, z, a))
                row.append(_time(jax.value_and_grad(obj.loss), z, a))
            (rc, rr), (fc, fr), (bc, br) = row
            print(f"| {h * w * 3} | {rr:.3f} | {fr:.3f} | {br:.3f} | {fr / rr:.2f}x | {br / rr:.2f}x | "
                  f"{rc:.1f} | {fc:.1f} | {bc:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
