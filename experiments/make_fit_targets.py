"""Render the targets of the bundled fit problems (configs/fit-*.yaml) at the true
values their scene files hold, at high spp, to the config's `target` path.

    python experiments/make_fit_targets.py [--spp 2048] [--only NAME]

A YAML scene's target is rendered by jaxrt.  A Mitsuba XML scene's target
(`fit-*-mitsuba.yaml`) is rendered by Mitsuba 3 (variant llvm_ad_rgb, the XML's own
integrator), so that those fits cross renderers; without Mitsuba installed they are
skipped (install: `pip install mitsuba`, Debian's `libllvm19`, and
DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1).  Prints each target's
render time and mean.  The seed (12345) is one no fit uses.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import yaml

import jaxrt
from jaxrt.image_io import write_image

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
SEED = 12345


def render_mitsuba(scene: Path, spp: int) -> tuple[np.ndarray, dict, float]:
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    t = time.perf_counter()
    image = np.asarray(mi.render(mi.load_file(str(scene)), spp=spp, seed=SEED), np.float32)[..., :3]
    return image, {"renderer": f"mitsuba {mi.__version__} llvm_ad_rgb"}, time.perf_counter() - t


def render_jaxrt(scene: Path, spp: int) -> tuple[np.ndarray, dict, float]:
    result = jaxrt.render(jaxrt.load_scene(scene, spp=spp), seed=SEED, progress=False)
    return np.asarray(result.image), {"renderer": f"jaxrt {jaxrt.__version__}"}, result.render_seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spp", type=int, default=2048)
    parser.add_argument("--only", default="", help="only the configs whose name contains this")
    args = parser.parse_args(argv)
    for config in sorted(CONFIGS.glob("fit-*.yaml")):
        if args.only not in config.stem:
            continue
        raw = yaml.safe_load(config.read_text())
        scene = (CONFIGS / raw["scene"]).resolve()
        target = (CONFIGS / raw["target"]).resolve()
        if scene.suffix == ".xml":
            try:
                image, meta, seconds = render_mitsuba(scene, args.spp)
            except ImportError:
                print(f"{config.stem:24s} skipped: Mitsuba 3 is not installed", flush=True)
                continue
        else:
            image, meta, seconds = render_jaxrt(scene, args.spp)
        target.parent.mkdir(parents=True, exist_ok=True)
        write_image(target, image, {"spp": args.spp, "seed": SEED, "scene": str(scene.relative_to(ROOT)), **meta})
        print(f"{config.stem:24s} {meta['renderer']}, {args.spp} spp in {seconds:6.1f} s, "
              f"mean {float(np.mean(image)):.4f} -> {target.relative_to(ROOT)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
