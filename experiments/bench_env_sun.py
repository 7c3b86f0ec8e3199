"""Environment sampling against a tiny, very bright sun (issue 5).

Run:
    python experiments/bench_env_sun.py [--spp 64] [--ref-spp 2048] [--size 96]

`scenes/sun-envmap.yaml` (the Poly Haven hilly-terrain map: its sun covers 5.6e-5 of
the sphere and holds 28% of the map's power) rendered with, at equal spp:

- BSDF sampling only (``mis: bsdf``): the environment is found only by chance;
- NEE by environment importance sampling, power heuristic;
- NEE by the tessellated sky (the lecture's alternative, as a sampling
  distribution), power heuristic;
- NEE by uniform directions, power heuristic.

The reference is importance sampling at `--ref-spp` with another seed.  relMSE =
mean over pixels of (x - ref)^2 / (ref^2 + 1e-2); each row is the mean over three
seeds, time the best of three (render only; compile apart).  "Largest pixel error"
is the worst (x - ref)^2 / (ref^2 + 1e-2) of the three renders: fireflies show there.
Writes experiments/out/bench_env_sun.json and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
EPS = 1e-2
STRATEGIES = {
    "BSDF sampling only": {"mis": "bsdf", "env_sampling": "importance"},
    "NEE: importance sampling (power heuristic)": {"mis": "power", "env_sampling": "importance"},
    "NEE: tessellated sky (power heuristic)": {"mis": "power", "env_sampling": "tessellated"},
    "NEE: uniform directions (power heuristic)": {"mis": "power", "env_sampling": "uniform"},
}


def main():
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # compile times are measured cold: no disk cache
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--spp", type=int, default=64)
    p.add_argument("--ref-spp", type=int, default=2048)
    p.add_argument("--size", type=int, default=96)
    args = p.parse_args()
    sys.path.insert(0, str(ROOT))
    import jaxrt

    w, h = args.size, args.size * 3 // 4
    scene = ROOT / "scenes" / "sun-envmap.yaml"

    def load(**integrator):
        return jaxrt.load_scene(scene, width=w, height=h, overrides={f"integrator.{k}": v for k, v in integrator.items()})

    ref_scene = load(mis="power", env_sampling="importance")
    ref = jaxrt.render(ref_scene, spp=args.ref_spp, seed=1000, progress=False).image
    print(f"reference: importance sampling, {args.ref_spp} spp, {w}x{h}", flush=True)
    rows = []
    for name, integrator in STRATEGIES.items():
        cs = load(**integrator)
        first = jaxrt.render(cs, spp=1, seed=0, progress=False)
        errors, times, worst = [], [], 0.0
        for seed in range(3):
            r = jaxrt.render(cs, spp=args.spp, seed=seed + 1, progress=False)
            e = (r.image - ref) ** 2 / (ref**2 + EPS)
            errors.append(float(e.mean()))
            worst = max(worst, float(e.max()))
            times.append(r.render_seconds)
        rel, t = float(np.mean(errors)), min(times)
        rows.append({"strategy": name, **integrator, "relmse": rel, "relmse_seeds": errors, "render_s": t,
                     "compile_s": first.compile_seconds, "largest_pixel_error": worst, "efficiency": 1 / (rel * t)})
        print(f"{name}: relMSE {rel:.3e}, {t:.2f} s", flush=True)
    base = rows[0]["efficiency"]
    print(f"\n{w}x{h}, {args.spp} spp, reference {args.ref_spp} spp\n")
    print("| strategy | relMSE | largest pixel error | render (s) | compile (s) | efficiency vs BSDF only |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['strategy']} | {r['relmse']:.3e} | {r['largest_pixel_error']:.2e} | {r['render_s']:.2f} | {r['compile_s']:.1f} | {r['efficiency'] / base:.1f}x |")
    out = ROOT / "experiments" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_env_sun.json").write_text(json.dumps({"size": [w, h], "spp": args.spp, "ref_spp": args.ref_spp, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
