"""How close the learned optimal MIS weights come to the best per-pixel weights.

Renders scenes/veach-mis.yaml (160x90, direct light) with the power and balance
heuristics, with ``mis: optimal`` as a render runs it (weights learned from its own
samples, jaxrt.integrators.optimal_mis), and with the *oracle* weights: alpha
solved from an independent 1024-spp training render and held fixed, which no
render can have for free but bounds what per-pixel weights can reach here.  relMSE
against a 4096-spp power-heuristic reference, mean of REPETITIONS seeds, and the
ratio to the power heuristic in the same run.

    python experiments/optimal_mis_bound.py
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxrt
from jaxrt.experiment import metrics
from jaxrt.integrators import optimal_mis
from jaxrt.integrators.path_refill import path_film
from jaxrt.sampling.rng import base_key

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "veach-mis.yaml"
WIDTH, HEIGHT = 160, 90
BUDGETS = (16, 64, 256)
REPETITIONS = 3
TRAINING_SPP = 1024


def main() -> None:
    load = lambda mis: jaxrt.load_scene(SCENE, width=WIDTH, height=HEIGHT, overrides={"integrator.mis": mis})  # noqa: E731
    scenes = {m: load(m) for m in ("power", "balance", "optimal")}
    reference = jaxrt.render(scenes["power"], 4096, seed=1000, progress=False).image
    film = jax.jit(path_film, static_argnums=1)
    opt = scenes["optimal"]
    k = opt.spec.optimal_mis
    first, _, _ = film(opt.scene, opt.spec, base_key(2000), 0, TRAINING_SPP)
    alpha = optimal_mis.solve_alpha(np.asarray(first)[:, 3:], TRAINING_SPP, k, ridge=0.0)
    oracle = dataclasses.replace(opt.scene, integrator={**opt.scene.integrator, "mis_alpha": jnp.asarray(alpha)})

    def oracle_image(spp, seed):
        total, _, _ = film(oracle, opt.spec, base_key(seed), 0, spp)
        return (np.asarray(total)[:, :3] / spp).reshape(HEIGHT, WIDTH, 3)

    draw = {
        "power": lambda spp, seed: jaxrt.render(scenes["power"], spp, seed=seed, progress=False).image,
        "balance": lambda spp, seed: jaxrt.render(scenes["balance"], spp, seed=seed, progress=False).image,
        "optimal (learned)": lambda spp, seed: jaxrt.render(opt, spp, seed=seed, progress=False).image,
        f"optimal (oracle, {TRAINING_SPP}-spp alpha)": oracle_image,
    }
    print(f"veach-mis {WIDTH}x{HEIGHT}, {k} weighted techniques, relMSE (eps 1e-2), mean of {REPETITIONS} seeds")
    print("| spp | " + " | ".join(draw) + " |")
    print("|---|" + "---|" * len(draw))
    for spp in BUDGETS:
        rel = {
            name: np.mean([metrics.relmse(f(spp, seed), reference, 1e-2) for seed in range(REPETITIONS)])
            for name, f in draw.items()
        }
        cells = [f"{v:.4g} (x{v / rel['power']:.2f})" for v in rel.values()]
        print(f"| {spp} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
