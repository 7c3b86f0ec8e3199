"""Where the test suite's time goes: XLA compilations per test.

The suite is compile-bound (on the thirteenth session's CPU, 1515 of its 2138
worker-seconds were XLA compiles, 4654 of them), so the way to shorten it is to find
the tests that compile the most.  This file is a pytest plugin that counts each
test's backend compilations and their seconds (JAX's
``/jax/core/compile/backend_compile_duration`` event), and a script that prints the
table from what the plugin wrote.

Run (from the repository root):

    PYTHONPATH=experiments python -m pytest -p suite_compiles --durations=0 > out.txt
    python experiments/suite_compiles.py out.txt        # the table; out.txt adds durations

Each pytest process (each xdist worker) writes
``experiments/out/suite_compiles_<worker>.json``: ``{test id: [compiles, seconds]}``.

What the counts have shown: a test that runs jaxrt functions op by op (outside
``jax.jit``) compiles one small program per operation and shape, a hundred or more
for a camera or a BSDF sampler (0.05-0.2 s each); jitting the function it calls
makes that one program (tests/test_disk.py's float64-reference test went from 22 s to
0.8 s).  The rest is the scenes' own programs, 5-20 s each.
"""

from __future__ import annotations

import collections
import json
import os
import pathlib
import re
import sys

OUT = pathlib.Path(__file__).resolve().parent / "out"
_EVENT = "/jax/core/compile/backend_compile_duration"


# ------------------------------------------------------------------ the plugin
_stats: dict[str, list] = collections.defaultdict(lambda: [0, 0.0])
_current = ["(outside tests)"]


def _listener(event: str, duration: float, **_) -> None:
    if event == _EVENT:
        entry = _stats[_current[0]]
        entry[0] += 1
        entry[1] += duration


def pytest_configure(config) -> None:
    import jax

    if "PYTEST_XDIST_WORKER" not in os.environ:  # the controller (or a lone process): a fresh report
        for old in OUT.glob("suite_compiles_*.json"):
            old.unlink()

    jax.monitoring.register_event_duration_secs_listener(_listener)


def pytest_runtest_logstart(nodeid, location) -> None:
    _current[0] = nodeid


def pytest_sessionfinish(session) -> None:
    OUT.mkdir(exist_ok=True)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    if _stats:
        (OUT / f"suite_compiles_{worker}.json").write_text(json.dumps(dict(_stats), indent=0))


# ------------------------------------------------------------------ the report
def _durations(path: pathlib.Path) -> dict[str, float]:
    """Seconds per test (setup + call + teardown) from pytest's --durations lines."""
    out: dict[str, float] = collections.Counter()
    for line in path.read_text().splitlines():
        m = re.match(r"([\d.]+)s\s+\w+\s+(tests/\S+)", line)
        if m:
            out[m[2]] += float(m[1])
    return out


def main(argv: list[str]) -> int:
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # compile times are measured cold: no disk cache
    files = sorted(OUT.glob("suite_compiles_*.json"))
    if not files:
        print(f"no {OUT}/suite_compiles_*.json: run the suite with -p suite_compiles first", file=sys.stderr)
        return 1
    stats: dict[str, list] = {}
    for f in files:
        stats.update(json.loads(f.read_text()))
    durations = _durations(pathlib.Path(argv[0])) if argv else {}
    total_n = sum(n for n, _ in stats.values())
    total_s = sum(s for _, s in stats.values())
    print(f"{total_n} compiles, {total_s:.0f} s compiling" + (f", {sum(durations.values()):.0f} s in tests" if durations else ""))
    print("\n| compile s | compiles | test s | test |\n|---|---|---|---|")
    for test, (n, s) in sorted(stats.items(), key=lambda kv: -kv[1][1])[:40]:
        print(f"| {s:.1f} | {n} | {durations.get(test, float('nan')):.1f} | `{test}` |")
    by_file: dict[str, list] = collections.defaultdict(lambda: [0, 0.0, 0.0])
    for test, (n, s) in stats.items():
        entry = by_file[test.split("::")[0]]
        entry[0] += n
        entry[1] += s
    for test, d in durations.items():
        by_file[test.split("::")[0]][2] += d
    print("\n| file | compiles | compile s | test s |\n|---|---|---|---|")
    for name, (n, s, d) in sorted(by_file.items(), key=lambda kv: -kv[1][1])[:25]:
        print(f"| `{name}` | {n} | {s:.1f} | {d:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
