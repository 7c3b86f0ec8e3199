"""jaxrt fit beside Mitsuba 3's inverse-rendering loop, on the same problems, in the
same run: the bundled fits in Mitsuba's format (configs/fit-*-mitsuba.yaml: the
scene as Mitsuba XML, the target rendered by Mitsuba 3, the parameters named as
mi.traverse names them).

    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
        python experiments/bench_fit_mitsuba.py [--only NAME] [--max-steps 400]

**Mitsuba** runs its tutorials' loop: the `prb` integrator at the XML's max_depth,
`mi.ad.Adam(lr=0.05)`, 16 spp, decorrelated seeds (`seed=2i`, `seed_grad=2i+1`),
loss `dr.mean(dr.square(image - target))`, every positive quantity (intensity,
radiance, angle) optimised as its logarithm, a position as it is.  Each problem
runs in a fresh process with an empty HOME, so Dr.Jit's kernel cache starts cold
as XLA's does.  **jaxrt** runs `jaxrt.fit` on the config as it is (Gauss-Newton,
4 to 64 spp) with its programs filed as `jaxrt fit` files them, also in a fresh
process, with XLA's persistent compilation cache (and jaxrt's programs beside it) in
an empty folder.  Each side then runs a second time in a new process with its cache
kept ("warm"): a user's second fit of the same scene structure.

Both clocks start after the renderer is imported, before the scene is loaded.  A fit has **converged** at the first
step at which every parameter's error is under 1 %: the worst channel's relative
error (intensities, radiances), the relative error of an angle, a position's
distance over the scene's bounding-box diagonal.  "16-spp passes" counts the
samples traced per pixel in units of one 16-spp render: Mitsuba's primal and
adjoint passes, 2 per step; jaxrt's value and forward-mode Jacobian passes, 2 per
step at that step's spp (a Jacobian pass carries one tangent per scalar).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TOLERANCE = 0.01
MITSUBA_SPP = 16
MITSUBA_LR = 0.05
POSITIVE = ("intensity", "radiance", "angle")


def _error(name: str, got, true, size: float) -> float:
    got, true = np.asarray(got, np.float64).reshape(-1), np.asarray(true, np.float64).reshape(-1)
    if "position" in name:
        return float(np.linalg.norm(got - true) / size)
    return float(np.max(np.abs(got - true) / np.maximum(np.abs(true), 1e-12)))


def _first_within(history: list[dict], truth: dict, size: float) -> int | None:
    """Index of the first step whose every parameter is within TOLERANCE."""
    for i, h in enumerate(history):
        if all(_error(n, h["parameters"][n], truth[n], size) < TOLERANCE for n in truth):
            return i
    return None


def _max_depth(xml: Path) -> int:
    node = ET.parse(xml).getroot().find("integrator/integer[@name='max_depth']")
    return int(node.get("value")) if node is not None else -1


# ---------------------------------------------------------------- Mitsuba's side


def mitsuba_worker(problem: dict) -> dict:
    """Mitsuba's tutorial loop on one problem (run in its own process)."""
    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    t0 = time.perf_counter()
    scene = mi.load_file(problem["scene"])
    params = mi.traverse(scene)
    target = mi.TensorXf(mi.Bitmap(problem["target"]))
    integrator = mi.load_dict({"type": "prb", "max_depth": problem["max_depth"]})
    opt = mi.ad.Adam(lr=MITSUBA_LR)
    logged = {name: any(w in name for w in POSITIVE) for name in problem["init"]}
    for name, init in problem["init"].items():
        x = np.log(init) if logged[name] else np.asarray(init, np.float64)
        kind = type(params[name])
        opt[name] = kind(*x.tolist()) if np.ndim(x) else kind(float(x))

    def apply():
        for name in problem["init"]:
            params[name] = dr.exp(opt[name]) if logged[name] else opt[name]
        params.update()

    apply()
    history, first_seconds = [], 0.0
    for it in range(problem["max_steps"]):
        t = time.perf_counter()
        image = mi.render(scene, params, integrator=integrator, spp=MITSUBA_SPP, seed=2 * it, seed_grad=2 * it + 1)
        loss = dr.mean(dr.square(image - target))
        dr.backward(loss)
        opt.step()
        apply()
        current = {n: np.asarray(params[n], np.float64).reshape(-1).tolist() for n in problem["init"]}
        if it == 0:
            first_seconds = time.perf_counter() - t
        history.append({"step": it + 1, "seconds": time.perf_counter() - t0,
                        "loss": float(np.asarray(loss).reshape(-1)[0]), "spp": MITSUBA_SPP, "parameters": current})
        if all(_error(n, current[n], problem["truth"][n], problem["size"]) < TOLERANCE for n in current):
            break
    return {"history": history, "first_step_seconds": first_seconds, "total": history[-1]["seconds"],
            "final": history[-1]["parameters"]}


# ---------------------------------------------------------------- jaxrt's side


def jaxrt_worker(problem: dict) -> dict:
    """`jaxrt.fit` on one config (run in its own process)."""
    import jax

    import jaxrt
    from jaxrt.fitting import load_fit_config
    from jaxrt.xla.compile_cache import enable_compile_cache

    # Imports and the backend's start before the clock, as Mitsuba's import and
    # set_variant are (`import jaxrt` alone no longer imports JAX).
    jax.devices()
    enable_compile_cache(problem["cache"])
    t0 = time.perf_counter()
    cfg = load_fit_config(problem["config"])
    # As `jaxrt fit` does: the solver's programs are filed, so a warm run traces nothing.
    result = jaxrt.fit(cfg, progress=False, write=False, program_cache=True)
    total = time.perf_counter() - t0
    offset = total - result.seconds  # loading the problem and building the objective
    by_key = {f.parameter.name: f.key for f in cfg.parameters}
    history = [{**h, "seconds": h["seconds"] + offset,
                "parameters": {by_key[n]: v for n, v in h["parameters"].items()}} for h in result.history]
    final = {by_key[n]: np.asarray(x, np.float64).reshape(-1).tolist() for n, x in result.best_parameters.items()}
    return {"history": history, "first_step_seconds": result.first_step_seconds + offset, "total": total,
            "final": final}


def describe(config: Path) -> dict:
    """The problem both workers get: scene, target, starts, true values, size."""
    import yaml

    import jaxrt
    from jaxrt.fitting import load_fit_config

    cfg = load_fit_config(config)
    truth_scene = jaxrt.load_scene(cfg.scene_file)
    v = np.asarray(cfg.scene.scene.geometry.vertices, np.float64).reshape(-1, 3)
    return {
        "config": str(config), "scene": str(Path(cfg.scene_file).resolve()),
        "target": str((config.parent / yaml.safe_load(config.read_text())["target"]).resolve()),
        "max_depth": _max_depth(Path(cfg.scene_file)), "size": float(np.linalg.norm(v.max(0) - v.min(0))),
        "truth": {f.key: np.asarray(jaxrt.parameters(truth_scene)[f.parameter.name], np.float64).reshape(-1).tolist()
                  for f in cfg.parameters},
        "init": {f.key: np.asarray(f.init, np.float64).reshape(-1).tolist() if f.init.size > 1 else float(f.init)
                 for f in cfg.parameters},
    }


def run_worker(which: str, problem: dict, home: str) -> dict:
    env = dict(os.environ, HOME=home)
    proc = subprocess.run([sys.executable, __file__, "--worker", which], input=json.dumps(problem),
                          capture_output=True, text=True, env=env, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{which} worker failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _passes(history: list[dict], upto: int | None) -> float:
    steps = history if upto is None else history[: upto + 1]
    return sum(2 * h["spp"] for h in steps) / 16


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="only the configs whose name contains this")
    parser.add_argument("--max-steps", type=int, default=400, help="Mitsuba's step limit")
    parser.add_argument("--worker", choices=("jaxrt", "mitsuba"), help=argparse.SUPPRESS)
    parser.add_argument("--json", type=Path, help="also write every run's history here")
    args = parser.parse_args(argv)
    if args.worker:
        worker = jaxrt_worker if args.worker == "jaxrt" else mitsuba_worker
        print(json.dumps(worker(json.loads(sys.stdin.read()))))
        return 0
    configs = [c for c in sorted((ROOT / "configs").glob("fit-*-mitsuba.yaml")) if args.only in c.stem]
    rows, dump = [], {}
    for config in configs:
        problem = {**describe(config), "max_steps": args.max_steps}
        with tempfile.TemporaryDirectory() as home:
            problem["cache"] = str(Path(home) / "xla")
            runs = {}
            for cache in ("cold", "warm"):
                for who in ("mitsuba", "jaxrt"):
                    runs[who, cache] = run_worker(who, problem, home)
        dump[config.stem] = {"problem": problem, **{f"{w}-{c}": r for (w, c), r in runs.items()}}
        for (who, cache), run in runs.items():
            hist = run["history"]
            k = _first_within(hist, problem["truth"], problem["size"])
            errs = ", ".join(f"{n} {100 * _error(n, run['final'][n], problem['truth'][n], problem['size']):.2f} %"
                             for n in problem["truth"])
            rows.append((config.stem, who, cache, k, hist, run, errs))
            to = f"{hist[k]['seconds']:.1f} s" if k is not None else f"not in {len(hist)} steps"
            print(f"{config.stem} {who} {cache}: to 1 % {to}; at the end {errs}", file=sys.stderr, flush=True)
    label = {"mitsuba": "Mitsuba prb + Adam", "jaxrt": "jaxrt Gauss-Newton"}
    print("| problem | renderer, method | caches | steps to 1 % | seconds to 1 % | 16-spp passes to 1 % "
          "| first step s | steps, seconds in all | error at the end |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, who, cache, k, hist, run, errs in rows:
        to = (f"{k + 1} | {hist[k]['seconds']:.1f} | {_passes(hist, k):.0f}" if k is not None
              else f"not in {len(hist)} | - | -")
        print(f"| {name} | {label[who]} | {cache} | {to} | {run['first_step_seconds']:.1f} | "
              f"{len(hist)}, {run['total']:.1f} | {errs} |")
    print("\n| problem | caches | Mitsuba s to 1 % | jaxrt s to 1 % | jaxrt / Mitsuba |")
    print("|---|---|---|---|---|")
    seconds = {}
    for name, who, cache, k, hist, _, _ in rows:
        seconds[name, cache, who] = hist[k]["seconds"] if k is not None else None
    for (name, cache, who), s in seconds.items():
        if who != "mitsuba":
            continue
        j = seconds[name, cache, "jaxrt"]
        ratio = f"{j / s:.2f}" if s is not None and j is not None else "-"
        show = lambda x: "not converged" if x is None else f"{x:.1f}"  # noqa: E731
        print(f"| {name} | {cache} | {show(s)} | {show(j)} | {ratio} |")
    if args.json:
        args.json.write_text(json.dumps(dump, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
