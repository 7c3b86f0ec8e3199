"""Render time at a film size people render at: jaxrt beside Mitsuba 3, same run.

    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
        python experiments/bench_film_size.py [--film 512x384] [--spp 64] [--only NAME ...]

Every reference scene of scenes/mitsuba/ is copied with its film set to `--film`
(beside the original, so its relative paths hold; removed afterwards) and rendered
by both renderers at `--spp`.  Mitsuba (`llvm_ad_rgb`) is warm (two untimed renders
at the timed spp); jaxrt's compile is cold (no disk cache) and reported apart.
Each time is the fastest of `--timings` renders, the two renderers taken in turn
after an idle second each (bench_mitsuba_scenes.py says why).  The per-sample error
at this size is not scored (the stored references are at 128 pixels);
bench_mitsuba_scenes.py holds it.  Prints a Markdown table with the geometric mean
of the render-time ratio, over all scenes and without far-offset (whose image
Mitsuba's fixed ray offsets get wrong), and writes experiments/out/bench_film_size.json.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes" / "mitsuba"
sys.path.insert(0, str(ROOT / "experiments"))
from bench_mitsuba_scenes import OFFSET, machine  # noqa: E402

_FILM = re.compile(r'(<integer name="(width|height)" value=")([^"]*)("/>)')


def film_copy(xml: Path, width: int, height: int) -> Path:
    """`xml` with its film's width and height replaced, written beside it."""
    text = xml.read_text(encoding="utf-8")
    text, n = _FILM.subn(lambda m: m.group(1) + str(width if m.group(2) == "width" else height) + m.group(4), text)
    if n != 2:
        raise SystemExit(f"{xml.name}: expected one film width and height, found {n} entries")
    out = xml.with_name(f".film-{width}x{height}-{xml.name}")
    out.write_text(text, encoding="utf-8")
    return out


def main() -> int:
    os.environ.setdefault("JAXRT_CACHE_DIR", "")  # cold compiles
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--film", default="512x384")
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--timings", type=int, default=2)
    parser.add_argument("--settle", type=float, default=1.0)
    parser.add_argument("--only", nargs="*")
    args = parser.parse_args()
    width, height = (int(v) for v in args.film.lower().split("x"))
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    sys.path.insert(0, str(ROOT))
    import jaxrt

    names = args.only or sorted(p.stem for p in SCENES.glob("*.xml") if not p.name.startswith("."))
    print(f"jaxrt {jaxrt.__version__} vs Mitsuba {mi.__version__} llvm_ad_rgb at {width}x{height}, {args.spp} spp, "
          f"fastest of {args.timings} each, in turn\non {machine()}\n")
    print("| scene | jaxrt render s | jaxrt cold compile s | Mitsuba render s | render ratio |")
    print("|---|---|---|---|---|")
    rows = []
    for name in names:
        xml = film_copy(SCENES / f"{name}.xml", width, height)
        try:
            params = OFFSET.get(name, {})
            ms = mi.load_file(str(xml), **{k: str(v) for k, v in params.items()})
            # np.asarray waits for the image: Dr.Jit evaluates lazily.
            np.asarray(mi.render(ms, spp=args.spp, seed=998))
            np.asarray(mi.render(ms, spp=args.spp, seed=999))
            js = jaxrt.load_scene(str(xml), spp=args.spp, overrides={f"${k}": v for k, v in params.items()})
            compile_s = jaxrt.render(js, spp=1, seed=999, progress=False).compile_seconds
            m_t, j_t = [], []
            for s in range(args.timings):
                time.sleep(args.settle)
                t = time.perf_counter()
                np.asarray(mi.render(ms, spp=args.spp, seed=s))
                m_t.append(time.perf_counter() - t)
                time.sleep(args.settle)
                j_t.append(jaxrt.render(js, seed=s, progress=False).render_seconds)
        finally:
            xml.unlink()
        row = {"scene": name, "film": [width, height], "spp": args.spp, "jaxrt_seconds": min(j_t),
               "mitsuba_seconds": min(m_t), "jaxrt_compile_seconds": compile_s,
               "jaxrt_seconds_all": j_t, "mitsuba_seconds_all": m_t}
        row["ratio"] = row["jaxrt_seconds"] / row["mitsuba_seconds"]
        rows.append(row)
        print(f"| {name} | {row['jaxrt_seconds']:.2f} | {compile_s:.1f} | {row['mitsuba_seconds']:.2f} | "
              f"{row['ratio']:.2f}x |", flush=True)
    if rows:
        geo = lambda rs, k: float(np.exp(np.mean([np.log(r[k]) for r in rs])))  # noqa: E731
        fair = [r for r in rows if r["scene"] not in OFFSET]
        print(f"\ngeometric mean render ratio: {geo(rows, 'ratio'):.2f}x over {len(rows)} scenes; "
              f"{geo(fair, 'ratio'):.2f}x without {', '.join(OFFSET)}; largest {max(r['ratio'] for r in rows):.2f}x; "
              f"geometric mean cold compile {geo(rows, 'jaxrt_compile_seconds'):.1f} s")
    out = ROOT / "experiments" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_film_size.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
