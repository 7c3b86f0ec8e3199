"""Veach's per-technique images (``integrator.technique``): the MIS-weighted
contributions of light sampling and of BSDF sampling, rendered apart.

With the same seed, the two images and the emitters seen directly (a render with
``max_depth: 1``) add up to the full render, sample for sample, under any
heuristic: each contribution belongs to exactly one of them.  The experiment
runner renders them for the strategies of ``technique_images`` and draws
``technique_images.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import jaxrt
from jaxrt.errors import JaxrtInputError
from jaxrt.experiment.config import load_config, technique_image_name
from jaxrt.experiment.runner import run_experiment

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "veach-mis.yaml"


def _render(width=48, height=27, **integrator):
    overrides = {f"integrator.{k}": v for k, v in integrator.items()}
    return jaxrt.render(jaxrt.load_scene(SCENE, width=width, height=height, overrides=overrides), 4, seed=3,
                        progress=False).image.astype(np.float64)


@pytest.mark.parametrize("mis", ["power", "balance"])
def test_techniques_and_direct_emission_add_up_to_the_render(mis):
    full = _render(mis=mis)
    nee, bsdf = _render(mis=mis, technique="nee"), _render(mis=mis, technique="bsdf")
    seen = _render(mis=mis, max_depth=1)
    np.testing.assert_allclose(nee + bsdf + seen, full, rtol=1e-5, atol=1e-6)
    # Both techniques contribute, and neither holds the emitters seen directly.
    assert nee.sum() > 0.05 * full.sum() and bsdf.sum() > 0.05 * full.sum()
    assert np.all(nee[seen > 0] <= full[seen > 0])


def test_optimal_mis_cannot_be_split():
    with pytest.raises(JaxrtInputError, match=r"integrator\.technique.*optimal"):
        jaxrt.load_scene(SCENE, overrides={"integrator.mis": "optimal", "integrator.technique": "nee"})


def test_experiment_renders_and_draws_the_technique_images(tmp_path):
    config = {
        "name": "techniques", "scene": str(SCENE), "film": {"width": 32, "height": 18}, "spp": [2],
        "repetitions": 1, "reference": {"spp": 8, "strategy": "power"},
        "strategies": [{"name": "power", "mis": "power"}, {"name": "nee", "mis": "nee"}],
        "technique_images": ["power"],
    }
    out = run_experiment(config, out_dir=tmp_path / "run")
    for technique in ("nee", "bsdf"):
        assert (out / technique_image_name("power", technique)).is_file()
    assert not (out / technique_image_name("nee", "nee")).is_file()
    assert (out / "technique_images.png").is_file() and (out / "technique_images.pdf").is_file()
    timed = {k: v for k, v in config.items() if k != "spp"}
    with pytest.raises(JaxrtInputError, match="technique_images: needs spp budgets"):
        load_config({**timed, "seconds": [0.1]})
