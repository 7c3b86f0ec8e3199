"""A fit's results folder: ``fit.json`` rewritten after every step, then the target,
initial and final images (EXR and PNG), their difference, the loss curve and the
parameter trajectories."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from jaxrt.atomic_file import replace_file
from jaxrt.errors import JaxrtInputError
from jaxrt.fitting.config import FitConfig
from jaxrt.fitting.objective import Objective
from jaxrt.fitting.programs import image_program
from jaxrt.image_io import write_image
from jaxrt.sampling.rng import base_key

__all__ = ["Report"]


def _finite(value):
    """JSON has no NaN or infinity: such values are written as null."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


class Report:
    def __init__(self, cfg: FitConfig, obj: Objective, out: str | Path | None):
        self.cfg, self.obj = cfg, obj
        self.out = Path(out) if out else Path("results") / f"fit-{cfg.name}-{time.strftime('%Y%m%d-%H%M%S')}"
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise JaxrtInputError(f"cannot create the results folder: {e.strerror or e}", file=str(self.out)) from None

    def _summary(self, result) -> dict:
        cfg = self.cfg
        return {
            "name": cfg.name, "scene": cfg.scene_file, "solver": cfg.solver, "loss_kind": cfg.loss,
            "parameters": {n: np.asarray(v).tolist() for n, v in result.parameters.items()},
            "initial": {f.parameter.name: f.init.tolist() for f in cfg.parameters},
            "loss": result.loss, "best_loss": result.best_loss,
            "best_parameters": {n: np.asarray(v).tolist() for n, v in result.best_parameters.items()},
            "steps": result.steps, "seconds": result.seconds, "first_step_seconds": result.first_step_seconds,
            "converged": result.converged, "interrupted": result.interrupted, "history": result.history,
        }

    def write_history(self, result) -> None:
        replace_file(self.out / "fit.json", json.dumps(_finite(self._summary(result)), indent=1))

    def finish(self, result, *, program_cache: bool = False) -> None:
        """fit.json, the images and the plots; the images are rendered at ``spp_max``
        with a key the fit never used, so they show the parameters, not the fit's noise
        (with `program_cache`, by a filed program: :mod:`jaxrt.fitting.programs`)."""
        self.write_history(result)
        cfg, obj = self.cfg, self.obj
        coords = obj.coords
        args = obj.args(cfg.scene.scene, base_key(cfg.seed + 1), base_key(cfg.seed + 1), cfg.spp_max)
        z0 = coords.from_values({f.parameter.name: f.init for f in cfg.parameters})
        image = image_program(cfg, obj, z0, args, program_cache=program_cache)
        initial = image(z0, args)
        final = image(coords.from_values(result.best_parameters), args)
        meta = {"spp": cfg.spp_max, "scene": cfg.scene_file}
        for name, img in (("target", cfg.target), ("initial", initial), ("final", final)):
            write_image(self.out / f"{name}.exr", img, meta)
            write_image(self.out / f"{name}.png", img)
        difference = final - cfg.target
        write_image(self.out / "difference.exr", difference, meta)
        self._plots(result, difference)

    def _plots(self, result, difference: np.ndarray) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from jaxrt.color import luminance

        d = luminance(difference)
        scale = float(np.max(np.abs(d))) or 1.0
        fig, ax = plt.subplots(figsize=(4, 4 * d.shape[0] / d.shape[1] + 0.6))
        im = ax.imshow(d, cmap="RdBu_r", vmin=-scale, vmax=scale)
        ax.set_title("final - target (luminance)")
        ax.axis("off")
        fig.colorbar(im, ax=ax, fraction=0.046)
        fig.savefig(self.out / "difference.png", dpi=120, bbox_inches="tight")
        plt.close(fig)

        hist = result.history
        if not hist:
            return
        steps = [h["step"] for h in hist]
        fig, ax = plt.subplots(figsize=(5, 3.2))
        ax.semilogy(steps, [max(h["loss"], 1e-30) for h in hist], marker=".")
        for i in range(1, len(hist)):
            if hist[i]["spp"] != hist[i - 1]["spp"]:
                ax.axvline(steps[i], color="0.7", lw=0.8)
                ax.text(steps[i], ax.get_ylim()[1], f" {hist[i]['spp']} spp", va="top", fontsize=7, color="0.4")
        ax.set_xlabel("step")
        ax.set_ylabel(f"loss ({self.cfg.loss})")
        ax.set_title(f"{self.cfg.name}: {self.cfg.solver}")
        ax.grid(True, which="both", alpha=0.3)
        fig.savefig(self.out / "loss.png", dpi=120, bbox_inches="tight")
        plt.close(fig)

        names = list(hist[0]["parameters"])
        if not names:  # only parameters too large for the history (texels)
            return
        fig, axes = plt.subplots(len(names), 1, figsize=(5, 1.9 * len(names)), squeeze=False, sharex=True)
        for ax, name in zip(axes[:, 0], names):
            values = np.asarray([np.atleast_1d(h["parameters"][name]) for h in hist])
            spatial = name.endswith(("position", "direction"))
            for c in range(values.shape[1]):
                three = values.shape[1] == 3
                ax.plot(steps, values[:, c], label=("xyz" if spatial else "rgb")[c] if three else None,
                        color=("tab:red", "tab:green", "tab:blue")[c] if three else None)
            if values.shape[1] == 3:
                ax.legend(fontsize=6, loc="best")
            ax.set_ylabel(name, fontsize=7)
            ax.grid(True, alpha=0.3)
        axes[-1, 0].set_xlabel("step")
        fig.savefig(self.out / "parameters.png", dpi=120, bbox_inches="tight")
        plt.close(fig)
