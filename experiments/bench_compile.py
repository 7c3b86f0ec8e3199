"""Compile time per scene, and the start-up of a cached run, in one run.

Run (from the repository root):

    python experiments/bench_compile.py                    # every bundled scene
    python experiments/bench_compile.py --only cornell-box thinlens
    python experiments/bench_compile.py --flags="--xla_backend_optimization_level=1"
    python experiments/bench_compile.py --only cornell-box --baseline-pythonpath /tmp/old  # a worktree

Every scene of ``scenes/*.yaml`` and ``scenes/mitsuba/*.xml`` is loaded in a fresh
process with the compilation cache off, and its sample pass (the program a render
runs) is traced, lowered and compiled, each stage timed by JAX's own monitoring
events.  ``--flags`` adds XLA flags to a second process per scene, so the baseline and
the variant are measured side by side in the same run (the table gains their ratio).

Then, for the README's Cornell box (``jaxrt render scenes/cornell-box.yaml --spp 32``),
the process wall time of the command: once with an empty cache (which fills it) and
``--repeats`` times with the cache filled, with the command's own render and compile
times; and the time of ``import jax`` and ``import jaxrt`` in fresh interpreters.

Prints Markdown tables and writes experiments/out/bench_compile.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "out"

_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import jax, jax.monitoring
import jaxrt
from jaxrt import progressive
events = {}
jax.monitoring.register_event_duration_secs_listener(
    lambda name, secs, **kw: events.__setitem__(name, events.get(name, 0.0) + secs))
start = time.perf_counter()
scene = jaxrt.load_scene(sys.argv[1])
loaded = time.perf_counter()
before = dict(events)
lowered = progressive.lower_pass(scene)
traced = time.perf_counter()
lowered.compile()
done = time.perf_counter()
ev = lambda k: events.get("/jax/core/compile/" + k, 0.0) - before.get("/jax/core/compile/" + k, 0.0)
print(json.dumps({
    "load_s": loaded - start,
    "trace_s": ev("jaxpr_trace_duration"),
    "lower_s": ev("jaxpr_to_mlir_module_duration"),
    "trace_and_lower_s": traced - loaded,
    "backend_s": done - traced,
    "total_s": done - loaded,
    "hlo_chars": len(lowered.as_text()),
}))
"""


def scenes(only: list[str] | None) -> list[pathlib.Path]:
    found = sorted((ROOT / "scenes").glob("*.yaml")) + sorted((ROOT / "scenes" / "mitsuba").glob("*.xml"))
    if only:
        found = [p for p in found if p.stem in only or f"{p.parent.name}/{p.stem}" in only]
    return found


def _env(flags: str = "", cache: str | None = None) -> dict:
    env = dict(os.environ)
    env["JAXRT_CACHE_DIR"] = cache if cache is not None else "off"
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    if flags:
        env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " " + flags).strip()
    return env


def compile_scene(path: pathlib.Path, flags: str = "") -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path)], cwd=ROOT, env=_env(flags), capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{path.name}: {proc.stderr.strip().splitlines()[-1]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _timed(cmd: list[str], env: dict, cwd: pathlib.Path) -> tuple[float, str]:
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr.strip().splitlines()[-1])
    return wall, proc.stderr


def cached_run(repeats: int, baseline: str | None = None) -> dict:
    """The README's second command, cold then cached, in a scratch folder; with
    `baseline` (a PYTHONPATH holding other code), that code's runs alternate with
    this one's, each with its own cache."""
    variants = {"this code": None} | ({"baseline": baseline} if baseline else {})
    with tempfile.TemporaryDirectory() as tmp:
        out = {}
        for name, path in variants.items():
            env = _env(cache=str(pathlib.Path(tmp) / f"cache-{len(out)}"))
            if path:
                env["PYTHONPATH"] = path
            out[name] = {"env": env, "runs": []}
        cmd = [sys.executable, "-m", "jaxrt.cli", "render", str(ROOT / "scenes" / "cornell-box.yaml"),
               "--spp", "32", "--out", str(pathlib.Path(tmp) / "cornell.png"), "--quiet"]  # fmt: skip
        for i in range(repeats + 1):
            for v in out.values():
                wall, err = _timed(cmd, v["env"], pathlib.Path(tmp))
                m = re.search(r"render ([\d.]+) s, compile ([\d.]+) s", err)
                v["runs"].append({"cache": "empty" if i == 0 else "filled", "wall_s": wall,
                                  "render_s": float(m.group(1)), "compile_s": float(m.group(2))})  # fmt: skip
        for v in out.values():
            v["imports"] = {}
            for module in ("jax", "jaxrt"):
                walls = [_timed([sys.executable, "-c", f"import {module}"], v["env"], pathlib.Path(tmp))[0]
                         for _ in range(3)]  # fmt: skip
                v["imports"][module] = min(walls)
            del v["env"]
    return out


def _geomean(xs: list[float]) -> float:
    return math.exp(sum(math.log(x) for x in xs) / len(xs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", help="scene names (file stems)")
    parser.add_argument("--flags", default="", help="XLA flags for a variant measured beside the baseline")
    parser.add_argument("--repeats", type=int, default=3, help="cached runs of the README's command")
    parser.add_argument("--no-cached-run", action="store_true")
    parser.add_argument("--baseline-pythonpath", help="PYTHONPATH of other code whose cached runs alternate with these")
    args = parser.parse_args()

    rows = []
    for path in scenes(args.only):
        row = {"scene": str(path.relative_to(ROOT / "scenes")), "base": compile_scene(path)}
        if args.flags:
            row["variant"] = compile_scene(path, args.flags)
        rows.append(row)
        b = row["base"]
        extra = f", variant {row['variant']['total_s']:.2f} s" if args.flags else ""
        print(f"{row['scene']}: total {b['total_s']:.2f} s{extra}", file=sys.stderr, flush=True)

    head = "| scene | load s | trace s | lower s | XLA compile s | compile total s | HLO kB |"
    sep = "|---|---|---|---|---|---|---|"
    if args.flags:
        head += " variant total s | variant / base |"
        sep += "---|---|"
    print(f"\nCold compile of each scene's sample pass (cache off){'; variant: ' + args.flags if args.flags else ''}:\n")
    print(head)
    print(sep)
    for r in rows:
        b = r["base"]
        line = (f"| {r['scene']} | {b['load_s']:.2f} | {b['trace_s']:.2f} | {b['lower_s']:.2f} | "
                f"{b['backend_s']:.2f} | {b['total_s']:.2f} | {b['hlo_chars'] / 1e3:.0f} |")  # fmt: skip
        if args.flags:
            v = r["variant"]
            line += f" {v['total_s']:.2f} | {v['total_s'] / b['total_s']:.2f} |"
        print(line)
    totals = [r["base"]["total_s"] for r in rows]
    line = f"| **geometric mean** | | | | | **{_geomean(totals):.2f}** (max {max(totals):.2f}) | |"
    if args.flags:
        vt = [r["variant"]["total_s"] for r in rows]
        line += f" {_geomean(vt):.2f} | {_geomean(vt) / _geomean(totals):.2f} |"
    print(line)

    result = {"flags": args.flags, "scenes": rows}
    if not args.no_cached_run:
        cached = cached_run(args.repeats, args.baseline_pythonpath)
        result["cached_run"] = cached
        print("\n`jaxrt render scenes/cornell-box.yaml --spp 32 --out cornell.png`, process wall time:\n")
        print("| code | cache | wall s | render s | compile s |")
        print("|---|---|---|---|---|")
        for name, v in cached.items():
            for r in v["runs"]:
                print(f"| {name} | {r['cache']} | {r['wall_s']:.2f} | {r['render_s']:.2f} | {r['compile_s']:.2f} |")
        print()
        for name, v in cached.items():
            filled = sorted(r["wall_s"] for r in v["runs"] if r["cache"] == "filled")
            print(f"- {name}: cached runs fastest {filled[0]:.2f} s, median {statistics.median(filled):.2f} s; "
                  f"fresh interpreter `import jax` {v['imports']['jax']:.2f} s, "
                  f"`import jaxrt` {v['imports']['jaxrt']:.2f} s (fastest of 3).")  # fmt: skip
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_compile.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
