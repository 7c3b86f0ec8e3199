"""Side by side: jaxrt and Mitsuba 3 on every reference scene of scenes/mitsuba/, same run.

Run:
    pip install mitsuba; apt-get install libllvm19        # the yardstick, not a dependency
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
        python experiments/bench_mitsuba_scenes.py [--spp 64] [--only NAME ...]

For each scene both renderers import the same XML and render it at `--spp` with
`--repeats` seeds; each image is scored by relMSE against the stored Mitsuba
reference (scenes/mitsuba/references/, high spp), relMSE = mean of (x - ref)^2 /
(ref^2 + 1e-2).  Reported per scene:

- relMSE ratio at equal spp (jaxrt / Mitsuba; goal <= 1.1: as good per sample), of
  the means over seeds and of the medians (the JSON keeps every seed's relMSE);
- render time of each: the fastest of `--timings` renders (the seeds' renders and
  more), Mitsuba's and jaxrt's taken in turn, each after `--settle` idle seconds
  (so that neither runs beside the other's still-spinning threads), so that both
  see the same machine
  (this machine is shared: a renderer's time moved by up to 1.5x between runs, and
  timing one renderer's renders after the other's put that drift into the ratio).
  Warm: Mitsuba's JIT by an untimed render at the same spp, jaxrt's XLA compile by a
  1-spp render, and jaxrt's compile time is listed separately;
- time to equal error: relMSE falls as 1/spp for both, so the time either needs to
  reach a given relMSE is proportional to time x relMSE, and the ratio of those
  products is jaxrt's time over Mitsuba's at equal error (goal this round <= 3).

With `--variance-spp N` each renderer also estimates its per-sample variance per
pixel from N more samples, in 16 chunks (jaxrt from its second-moment film, Mitsuba
from the spread of 4-spp passes), and the table gains the relMSE each is *expected*
to reach at `--spp`: mean of var / (spp (ref^2 + eps)), with the standard error of the
chunks.  Scenes whose error comes from rare, bright samples (grazing-plane's glossy
caustic of the sun) need this: the relMSE of a few low-spp renders is then mostly the
luck of which seeds caught a firefly, and its mean over 16 seeds still wanders by
tens of percent.

far-offset is rendered by both at (1e4, 1e4, 1e4) and scored against the reference at
the origin, which shows what fixed ray offsets do far from the origin.

Writes experiments/out/bench_mitsuba_scenes.json and prints a Markdown table.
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
SCENES = ROOT / "scenes" / "mitsuba"
EPS = 1e-2
OFFSET = {"far-offset": {"ox": 1e4, "oy": 1e4, "oz": 1e4}}


def machine() -> str:
    """The CPU the ratios were measured on, in one line: they depend on it (the same
    code's ratio moved from 3.0x to 5.5x with the machine, experiments/README.md)."""
    info = {}
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            info.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    flags = info.get("flags", "").split()
    return (
        f"{info.get('model name', 'unknown CPU')} (family {info.get('cpu family', '?')}, model {info.get('model', '?')}), "
        f"{len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else os.cpu_count()} cores, "
        f"AVX-512 {'yes' if 'avx512f' in flags else 'no'}"
    )


def rel_mse(x, ref):
    return float(np.mean((np.asarray(x, np.float64) - ref) ** 2 / (ref**2 + EPS)))


CHUNKS = 16
PASS_SPP = 4


def expected_relmse(mi, ms, jaxrt, xml, params, ref, spp, total_spp):
    """Each renderer's expected relMSE at `spp` from its per-pixel per-sample variance,
    estimated from `total_spp` samples in CHUNKS chunks (fresh seeds), with the
    standard error of the chunk estimates and of their ratio (delta method)."""
    per_chunk = max(PASS_SPP * 2, total_spp // CHUNKS // PASS_SPP * PASS_SPP)
    weight = 1.0 / (ref**2 + EPS)
    mitsuba, ours = [], []
    passes = per_chunk // PASS_SPP
    for c in range(CHUNKS):
        s1 = s2 = 0.0
        for s in range(passes):
            img = np.asarray(mi.render(ms, spp=PASS_SPP, seed=100_000 + 1000 * c + s), np.float64)
            s1, s2 = s1 + img, s2 + img**2
        mean = s1 / passes
        var = np.maximum(s2 / passes - mean**2, 0.0) * passes / (passes - 1) * PASS_SPP
        mitsuba.append(float(np.mean(var * weight)) / spp)
    js = jaxrt.load_scene(xml, spp=per_chunk, overrides={f"${k}": v for k, v in params.items()})
    for c in range(CHUNKS):
        r = jaxrt.render(js, seed=7000 + c, progress=False)
        mean = r.image.astype(np.float64)
        var = np.maximum(r.second_moment.astype(np.float64) - mean**2, 0.0) * per_chunk / (per_chunk - 1)
        ours.append(float(np.mean(var * weight)) / spp)
    j, m = float(np.mean(ours)), float(np.mean(mitsuba))
    j_se, m_se = float(np.std(ours, ddof=1) / np.sqrt(CHUNKS)), float(np.std(mitsuba, ddof=1) / np.sqrt(CHUNKS))
    ratio = j / m
    return {
        "variance_spp": per_chunk * CHUNKS,
        "jaxrt_expected": j,
        "jaxrt_expected_se": j_se,
        "mitsuba_expected": m,
        "mitsuba_expected_se": m_se,
        "expected_ratio": ratio,
        "expected_ratio_se": ratio * float(np.hypot(j_se / j, m_se / m)),
    }


def main() -> int:
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # compile times are measured cold: no disk cache
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=2, help="seeds per renderer (relMSE is averaged)")
    parser.add_argument(
        "--timings", type=int, default=5, help="timed renders per renderer, in turn with the other's; the fastest counts"
    )
    parser.add_argument(
        "--settle", type=float, default=1.0, help="seconds idle before each timed render (the other renderer's threads wind down)"
    )
    parser.add_argument("--only", nargs="*")
    parser.add_argument(
        "--variance-spp", type=int, default=0, help="also estimate each renderer's per-sample variance from this many samples"
    )
    args = parser.parse_args()
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    sys.path.insert(0, str(ROOT))
    import jaxrt
    from jaxrt.image_io.exr import read_exr

    index = json.loads((SCENES / "references" / "index.json").read_text())
    names = args.only or sorted(k for k in index if not k.startswith("_"))
    rows = []
    print(
        f"jaxrt {jaxrt.__version__} vs Mitsuba {mi.__version__} llvm_ad_rgb, {args.spp} spp, {args.repeats} seeds each, "
        f"time: the fastest of {max(args.repeats, args.timings)} renders each, taken in turn\n"
        f"on {machine()}\n"
    )
    print("| scene | relMSE jaxrt | relMSE Mitsuba | ratio at equal spp | ratio of medians | jaxrt s | Mitsuba s | jaxrt compile s | time to equal error |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in names:
        ref = read_exr(SCENES / "references" / f"{name}.exr")[0].astype(np.float64)
        xml = str(SCENES / f"{name}.xml")
        params = OFFSET.get(name, {})

        ms = mi.load_file(xml, **{k: str(v) for k, v in params.items()})
        # JIT warm-up at the timed spp: Dr.Jit bakes the sample count into the kernel,
        # so a 1-spp warm-up left the first timed render compiling (up to 0.9 s on
        # scenes that then render in 0.07 s).  And at two seeds, because the first
        # render at a new seed was still slow: after a one-seed warm-up, cornell-box's
        # next render took 1.03 s and every later one 0.49 s, in the session's first
        # Mitsuba run (in later runs, with Dr.Jit's kernel cache on disk, the first
        # few took 0.57-0.59 s).  We have not pinned down the cause (a kernel
        # recompiled when the seed changes is the likely one); the fastest of the
        # timed renders below is robust to it either way.  Until 2026-12-17 this
        # script timed two seeds right after a one-seed warm-up and averaged them,
        # which put that cost into Mitsuba's time.
        mi.render(ms, spp=args.spp, seed=998)
        mi.render(ms, spp=args.spp, seed=999)
        js = jaxrt.load_scene(xml, spp=args.spp, overrides={f"${k}": v for k, v in params.items()})
        warm = jaxrt.render(js, spp=1, seed=999, progress=False)
        m_err, m_time, j_err, j_time = [], [], [], []
        # Seeds 0 .. repeats-1 are scored; renders past them are timed only.
        for s in range(max(args.repeats, args.timings)):
            # Each renderer's threads keep spinning for a while after a render: jaxrt
            # right after a Mitsuba render took 1.14x (glass-caustic) and 1.24x
            # (mis-plates) its time after its own render, 1.0-1.08x after a pause of
            # 0.5 s (2026-12-21).  So both renderers' timed renders start after one.
            time.sleep(args.settle)
            t = time.perf_counter()
            img = np.asarray(mi.render(ms, spp=args.spp, seed=s))
            m_time.append(time.perf_counter() - t)
            time.sleep(args.settle)
            r = jaxrt.render(js, seed=s, progress=False)
            j_time.append(r.render_seconds)
            if s < args.repeats:
                m_err.append(rel_mse(img, ref))
                j_err.append(rel_mse(r.image, ref))
        row = {
            "scene": name,
            "spp": args.spp,
            "jaxrt_relmse": float(np.mean(j_err)),
            "mitsuba_relmse": float(np.mean(m_err)),
            "jaxrt_seconds": float(np.min(j_time)),
            "mitsuba_seconds": float(np.min(m_time)),
            "jaxrt_seconds_all": [float(t) for t in j_time],
            "mitsuba_seconds_all": [float(t) for t in m_time],
            "jaxrt_compile_seconds": warm.compile_seconds,
            # Per seed: some scenes' errors are heavy-tailed (a few fireflies decide the
            # mean), and the medians show whether one seed carries a mean ratio.
            "jaxrt_relmse_per_seed": [float(e) for e in j_err],
            "mitsuba_relmse_per_seed": [float(e) for e in m_err],
            "median_ratio": float(np.median(j_err) / np.median(m_err)),
        }
        row["relmse_ratio"] = row["jaxrt_relmse"] / row["mitsuba_relmse"]
        if args.variance_spp:
            row.update(expected_relmse(mi, ms, jaxrt, xml, params, ref, args.spp, args.variance_spp))
        row["time_to_equal_error_ratio"] = (row["jaxrt_seconds"] * row["jaxrt_relmse"]) / (
            row["mitsuba_seconds"] * row["mitsuba_relmse"]
        )
        rows.append(row)
        print(
            f"| {name} | {row['jaxrt_relmse']:.4g} | {row['mitsuba_relmse']:.4g} | {row['relmse_ratio']:.3f} | "
            f"{row['median_ratio']:.3f} | "
            f"{row['jaxrt_seconds']:.2f} | {row['mitsuba_seconds']:.2f} | {row['jaxrt_compile_seconds']:.1f} | "
            f"{row['time_to_equal_error_ratio']:.1f}x |",
            flush=True,
        )
    if args.variance_spp:
        print(f"\nExpected relMSE at {args.spp} spp from per-sample variances ({args.variance_spp} spp each, 16 chunks):\n")
        print("| scene | jaxrt | Mitsuba | ratio |")
        print("|---|---|---|---|")
        for r in rows:
            print(
                f"| {r['scene']} | {r['jaxrt_expected']:.4g} +- {r['jaxrt_expected_se']:.2g} | "
                f"{r['mitsuba_expected']:.4g} +- {r['mitsuba_expected_se']:.2g} | "
                f"{r['expected_ratio']:.3f} +- {r['expected_ratio_se']:.2f} |"
            )
    if rows:
        geo = float(np.exp(np.mean([np.log(r["time_to_equal_error_ratio"]) for r in rows])))
        print(f"\ngeometric mean of time to equal error: {geo:.2f}x Mitsuba")
        fair = [r for r in rows if r["scene"] not in OFFSET]
        if fair and len(fair) < len(rows):
            geo = float(np.exp(np.mean([np.log(r["time_to_equal_error_ratio"]) for r in fair])))
            print(
                f"without {', '.join(sorted(OFFSET))} (which Mitsuba's fixed ray offsets render wrongly): "
                f"{geo:.2f}x Mitsuba over {len(fair)} scenes"
            )
    out = ROOT / "experiments" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_mitsuba_scenes.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
