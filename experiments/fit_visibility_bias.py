"""How much of a light position's derivative the automatic derivative misses at shadow
edges: the AD derivative (forward mode, visibility held fixed) of a projected image
against central differences of renders with common random numbers, which move the
shadow's edge with the light.

    python experiments/fit_visibility_bias.py [--size 64] [--spp 64]

Two scenes: a point light over a floor with a cube casting a hard shadow, and the same
without the cube (no shadow edge: the two derivatives must agree).  For each
component of the light's position it prints both derivatives of the image's mean
(and of the mean over the pixels near the shadow's edge) and their ratio.
"""

from __future__ import annotations

import argparse
import sys

import jax
import jax.numpy as jnp
import numpy as np

import jaxrt
from jaxrt.sampling.rng import base_key

FLOOR = {"type": "rectangle", "material": "white", "transform": [{"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"scale": 2}]}
CUBE = {"type": "cube", "material": "white", "transform": [{"scale": 0.3}, {"translate": [0, 0.5, 0]}]}


def _scene(size: int, with_cube: bool) -> dict:
    return {
        "camera": {"fov": 45, "look_at": {"origin": [0, 3, 2.5], "target": [0, 0, 0], "up": [0, 1, 0]}},
        "film": {"width": size, "height": size, "spp": 1},
        "integrator": {"type": "path", "max_depth": 2, "rr": "off"},
        "materials": {"white": {"type": "diffuse", "reflectance": 0.7}},
        "shapes": [FLOOR, CUBE] if with_cube else [FLOOR],
        "emitters": [{"type": "point", "position": [0.3, 2.0, 0.2], "intensity": 6.0}],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=64)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--step", type=float, default=1e-2, help="central-difference step, world units")
    args = parser.parse_args(argv)
    name = "emitters[0].position"
    print(f"{args.size}x{args.size}, {args.spp} spp, step {args.step}\n")
    print("| scene | axis | AD d(mean)/dx | FD d(mean)/dx | AD / FD | AD edge | FD edge | edge AD / FD |")
    print("|---|---|---|---|---|---|---|---|")
    for with_cube in (False, True):
        cs = jaxrt.load_scene(_scene(args.size, with_cube))
        key = base_key(5)
        p0 = jnp.asarray(jaxrt.parameters(cs)[name])

        def image(p, s):
            return jaxrt.render_image(jaxrt.with_parameters(cs, {name: p}, s), cs.spec, key, args.spp)

        render = jax.jit(image)
        jac = jax.jit(jax.jacfwd(image))(p0, cs.scene)  # (H, W, 3, 3)
        base = np.asarray(render(p0, cs.scene), np.float64)
        # Pixels near the shadow's edge: where moving the light changes the image most
        # in the central differences along x (the top 5 %).
        diffs = []
        for axis in range(3):
            e = jnp.zeros(3).at[axis].set(args.step)
            up = np.asarray(render(p0 + e, cs.scene), np.float64)
            down = np.asarray(render(p0 - e, cs.scene), np.float64)
            diffs.append((up - down) / (2 * args.step))
        strength = np.abs(diffs[0]).sum(-1)
        edge = strength >= np.quantile(strength, 0.95)
        label = "hard shadow" if with_cube else "no occluder"
        for axis in range(3):
            ad = np.asarray(jac[..., axis], np.float64)
            fd = diffs[axis]
            a, f = ad.mean(), fd.mean()
            ae, fe = ad[edge].mean(), fd[edge].mean()
            print(f"| {label} | {'xyz'[axis]} | {a:.5f} | {f:.5f} | {a / f:.3f} | {ae:.4f} | {fe:.4f} | {ae / fe:.3f} |",
                  flush=True)
        del base
    return 0


if __name__ == "__main__":
    sys.exit(main())
