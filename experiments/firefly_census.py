"""Firefly census: how often each renderer produces bright samples on one scene.

Run:
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
        python experiments/firefly_census.py scenes/mitsuba/envmap-sun.xml [--spp 32768]

A scene whose error is heavy-tailed (caustics of a small, bright emitter) cannot be
compared by the relMSE of a few renders, nor even by per-sample variances from a few
thousand samples: one sample of a few thousand decides them.  This renders the scene
in both jaxrt and Mitsuba 3 (`llvm_ad_rgb`) as passes of the same `--pass-spp`
(fresh seeds), and counts, per threshold, the (pass, pixel) pairs whose summed
luminance over the pass exceeds it: with one bright sample per pixel-pass, that is
the number of samples above the threshold.  Both renderers are counted at the same
granularity, so the counts compare directly (Poisson: a count k is k +- sqrt(k)).
It also prints the relMSE each is expected to reach at 64 spp from the per-pixel
variance of its passes (as `bench_mitsuba_scenes.py --variance-spp`), the pixels of
the brightest pass sums, and writes a line per 128 passes as it goes.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
EPS = 1e-2
THRESHOLDS = (30, 100, 300, 1000, 3000)


def census(render, passes: int, pass_spp: int, ref: np.ndarray, who: str, top: int = 1000) -> dict:
    """Counts of pass sums above THRESHOLDS over `passes` calls of ``render(seed)``."""
    weight = 1.0 / (ref**2 + EPS)
    counts = np.zeros(len(THRESHOLDS), int)
    s1 = s2 = 0.0
    bright = []
    start = time.perf_counter()
    for p in range(passes):
        img = np.asarray(render(500_000 + p), np.float64)
        summed = img.mean(axis=-1) * pass_spp
        counts += [(summed > t).sum() for t in THRESHOLDS]
        bright += [(float(summed[r, c]), int(r), int(c)) for r, c in zip(*np.nonzero(summed > top))]
        s1, s2 = s1 + img, s2 + img**2
        if (p + 1) % 128 == 0 or p == passes - 1:
            n = p + 1
            var = np.maximum(s2 / n - (s1 / n) ** 2, 0.0) * n / max(n - 1, 1) * pass_spp
            row = {
                "renderer": who,
                "spp": n * pass_spp,
                "seconds": round(time.perf_counter() - start, 1),
                "above": dict(zip(map(str, THRESHOLDS), counts.tolist())),
                "expected_relmse_64spp": float(np.mean(var * weight)) / 64,
                "brightest": sorted(bright, reverse=True)[:8],
            }
            print(json.dumps(row), flush=True)
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", help="a scene of scenes/mitsuba/ with a stored reference")
    ap.add_argument("--spp", type=int, default=32768, help="samples per pixel per renderer")
    ap.add_argument("--pass-spp", type=int, default=16)
    args = ap.parse_args()
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    sys.path.insert(0, str(ROOT))
    import jaxrt
    from jaxrt.image_io.exr import read_exr

    xml = pathlib.Path(args.scene)
    ref = read_exr(xml.parent / "references" / f"{xml.stem}.exr")[0].astype(np.float64)
    passes = max(2, args.spp // args.pass_spp)
    ms = mi.load_file(str(xml))
    js = jaxrt.load_scene(str(xml), spp=args.pass_spp)
    rows = [
        census(lambda seed: mi.render(ms, spp=args.pass_spp, seed=seed), passes, args.pass_spp, ref, "mitsuba"),
        census(lambda seed: jaxrt.render(js, seed=seed, progress=False).image, passes, args.pass_spp, ref, "jaxrt"),
    ]
    print(f"\n{xml.stem}, {passes * args.pass_spp} spp each, passes of {args.pass_spp}\n")
    print("| renderer | " + " | ".join(f"> {t}" for t in THRESHOLDS) + " | expected relMSE at 64 spp |")
    print("|---|" + "---|" * (len(THRESHOLDS) + 1))
    for r in rows:
        print(f"| {r['renderer']} | " + " | ".join(str(v) for v in r["above"].values()) + f" | {r['expected_relmse_64spp']:.4g} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
