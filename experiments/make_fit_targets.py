"""Render the targets of the bundled fit problems (configs/fit-*.yaml): each config's
scene, at the true values its scene file holds, at high spp, to
configs/fit-targets/NAME.exr.

    python experiments/make_fit_targets.py [--spp 2048] [--only NAME]

Prints each target's render time and mean.  The seed (12345) is one no fit uses.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

import jaxrt
from jaxrt.image_io import write_image

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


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
        cs = jaxrt.load_scene(scene, spp=args.spp)
        result = jaxrt.render(cs, seed=12345, progress=False)
        target.parent.mkdir(parents=True, exist_ok=True)
        write_image(target, result.image, {"spp": result.spp, "seed": 12345, "scene": str(scene.relative_to(ROOT))})
        print(f"{config.stem:18s} {result.spp} spp in {result.render_seconds:6.1f} s "
              f"(compile {result.compile_seconds:4.1f} s), mean {float(np.mean(result.image)):.4f} -> "
              f"{target.relative_to(ROOT)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
