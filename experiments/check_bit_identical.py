"""Render every bundled scene (scenes/*.yaml, scenes/mitsuba/*.xml) and a few integrator
variants at a small film and fixed seed, and save or compare the raw float32 results.

A refactoring that must not change behaviour is checked by saving before it and
comparing after it: every image and second moment must be equal bit for bit.

    python experiments/check_bit_identical.py save /tmp/before
    python experiments/check_bit_identical.py compare /tmp/before

Prints one line per render (name, compile and render seconds, the result) and exits 1
if any render differs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import jaxrt

ROOT = Path(__file__).resolve().parents[1]
WIDTH, HEIGHT, SPP, SEED = 24, 16, 4, 3
# Integrator variants beside each scene's own settings: the debug integrators and a
# MIS and RR choice each, on the box.
VARIANTS = {
    "cornell-box-ao": ("scenes/cornell-box.yaml", {"integrator": {"type": "ao"}}),
    "cornell-box-normals": ("scenes/cornell-box.yaml", {"integrator": {"type": "normals"}}),
    "cornell-box-balance-rr": ("scenes/cornell-box.yaml", {"integrator.mis": "balance", "integrator.rr": "throughput"}),
}


def _cases() -> dict[str, tuple[str, dict]]:
    cases = {}
    for path in sorted((ROOT / "scenes").glob("*.yaml")) + sorted((ROOT / "scenes" / "mitsuba").glob("*.xml")):
        cases[f"{path.parent.name}/{path.stem}"] = (str(path.relative_to(ROOT)), {})
    cases.update(VARIANTS)
    return cases


def _render(source: str, overrides: dict):
    scene = jaxrt.load_scene(ROOT / source, spp=SPP, width=WIDTH, height=HEIGHT, overrides=overrides or None)
    result = jaxrt.render(scene, seed=SEED, progress=False)
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=["save", "compare"])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--only", default="", help="render only the cases whose name contains this")
    args = parser.parse_args(argv)
    args.folder.mkdir(parents=True, exist_ok=True)
    differing = 0
    cases = {k: v for k, v in _cases().items() if args.only in k}
    for name, (source, overrides) in cases.items():
        result = _render(source, overrides)
        arrays = {"image": np.asarray(result.image, np.float32), "second_moment": np.asarray(result.second_moment, np.float32)}
        file = args.folder / (name.replace("/", "__") + ".npz")
        if args.mode == "save":
            np.savez(file, **arrays)
            verdict = "saved"
        else:
            before = np.load(file)
            equal = all(np.array_equal(before[k].view(np.uint32), v.view(np.uint32)) for k, v in arrays.items())
            differing += not equal
            verdict = "bit-identical" if equal else f"DIFFERS (max |d| {np.max(np.abs(before['image'] - arrays['image'])):.3g})"
        print(f"{name:36s} compile {result.compile_seconds:6.2f} s  render {result.render_seconds:6.2f} s  {verdict}", flush=True)
    if args.mode == "compare":
        print(f"{len(cases) - differing} of {len(cases)} renders bit-identical")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
