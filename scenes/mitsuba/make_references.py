"""Regenerate the Mitsuba 3 reference images of the scenes in this folder.

Run (Mitsuba is the yardstick, not a jaxrt dependency):

    pip install mitsuba                      # 3.x; this set was made with the version in index.json
    apt-get install libllvm19
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
        python scenes/mitsuba/make_references.py [--only NAME ...] [--scale 1.0]

For every ``NAME.xml`` this renders, with variant ``llvm_ad_rgb``:

- the **reference**: ``PASSES`` independent passes (seeds 0 .. PASSES-1) of
  ``spp / PASSES`` samples each; ``references/NAME.exr`` holds their mean as R, G, B
  and, as ``variance.R/G/B``, the per-pixel variance *of that mean* estimated from
  the spread of the passes (sample variance / PASSES);
- **Mitsuba's own error at the test budget**: ``LOW_RUNS`` renders at ``LOW_SPP``
  (seeds 1000 + i), each scored by relMSE against the reference; the mean and
  standard deviation go to ``references/index.json`` with the spp, timings and
  versions.  The tests hold jaxrt's relMSE at the same spp against this number.

relMSE = mean over pixels and channels of (x - ref)^2 / (ref^2 + EPS).  far-offset.xml
is rendered at its default offset (the origin): it is the reference for the copy at
1e4 that jaxrt renders in the tests.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
EPS = 1e-2
PASSES = 32
LOW_SPP = 16
LOW_RUNS = 8
# Reference samples per pixel.  Scenes whose light arrives mostly through one
# technique's hard cases (the caustic, the sun, the smallest spherical light) get more.
REF_SPP = {
    "cornell-box": 8192,
    "mis-plates": 16384,
    "envmap-sun": 16384,
    "thinlens": 8192,
    "spot-point": 8192,
    "glass-caustic": 32768,
    "furnace": 4096,
    "grazing-plane": 8192,
    "far-offset": 8192,
}


def rel_mse(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.mean((x - ref) ** 2 / (ref**2 + EPS)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", help="scene names (default: all in REF_SPP)")
    parser.add_argument("--scale", type=float, default=1.0, help="multiply every reference spp (quick trial runs)")
    args = parser.parse_args()
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    sys.path.insert(0, str(ROOT))
    from jaxrt.image_io import write_exr

    out = HERE / "references"
    out.mkdir(exist_ok=True)
    index_path = out / "index.json"
    index = json.loads(index_path.read_text()) if index_path.exists() else {}
    index["_about"] = {
        "renderer": f"Mitsuba {mi.__version__}, variant llvm_ad_rgb",
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "eps": EPS,
        "passes": PASSES,
        "low_spp": LOW_SPP,
        "low_runs": LOW_RUNS,
        "made_by": "scenes/mitsuba/make_references.py",
    }
    for name in args.only or list(REF_SPP):
        spp = max(PASSES, int(REF_SPP[name] * args.scale) // PASSES * PASSES)
        scene = mi.load_file(str(HERE / f"{name}.xml"))
        per_pass = spp // PASSES
        t0 = time.perf_counter()
        mean = None
        m2 = None
        for seed in range(PASSES):
            img = np.asarray(mi.render(scene, spp=per_pass, seed=seed), dtype=np.float64)
            mean = img if mean is None else mean + img
            m2 = img**2 if m2 is None else m2 + img**2
        ref_seconds = time.perf_counter() - t0
        mean /= PASSES
        var_pass = np.maximum(m2 / PASSES - mean**2, 0.0) * PASSES / (PASSES - 1)
        var_mean = var_pass / PASSES
        write_exr(
            out / f"{name}.exr",
            mean.astype(np.float32),
            {"spp": spp, "passes": PASSES, "renderer": f"mitsuba {mi.__version__} llvm_ad_rgb"},
            extra_channels={"variance": var_mean.astype(np.float32)},
        )
        low, low_times = [], []
        for i in range(LOW_RUNS):
            t1 = time.perf_counter()
            img = np.asarray(mi.render(scene, spp=LOW_SPP, seed=1000 + i), dtype=np.float64)
            low_times.append(time.perf_counter() - t1)
            low.append(rel_mse(img, mean))
        # The reference's own noise adds mean(var_ref / (ref^2 + eps)) to every relMSE
        # measured against it; recorded so that readers can see it is negligible.
        ref_floor = float(np.mean(var_mean / (mean**2 + EPS)))
        index[name] = {
            "ref_spp": spp,
            "width": int(mean.shape[1]),
            "height": int(mean.shape[0]),
            "ref_seconds": round(ref_seconds, 2),
            "mean": float(mean.mean()),
            "mean_standard_error": float(np.sqrt(var_mean.sum()) / var_mean.size),
            "reference_noise_relmse": ref_floor,
            "mitsuba_relmse_at_low_spp": {
                "spp": LOW_SPP,
                "mean": float(np.mean(low)),
                "std": float(np.std(low, ddof=1)),
                "runs": [round(x, 8) for x in low],
                "median_seconds": float(np.median(low_times)),
            },
        }
        index_path.write_text(json.dumps(index, indent=2) + "\n")
        print(
            f"{name}: {spp} spp in {ref_seconds:.1f} s, mean {mean.mean():.5f}, "
            f"Mitsuba relMSE at {LOW_SPP} spp {np.mean(low):.4g} +- {np.std(low, ddof=1):.2g}, "
            f"reference noise {ref_floor:.2g}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
