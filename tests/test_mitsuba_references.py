"""jaxrt against Mitsuba 3 on the reference scenes of scenes/mitsuba/.

Each scene is imported from its XML and rendered at the budget Mitsuba's own error was
measured at (``low_spp`` in references/index.json, 16 spp), and compared with the
stored Mitsuba reference (high spp, with a per-pixel variance of its mean):

- **bias**: the image mean, and the means of 8 x 8 blocks of pixels, against the
  reference in units of their standard error.  The standard error of jaxrt's own
  16-spp image is taken as the larger of its sample estimate and Mitsuba's per-pixel
  variance at 16 spp (the reference's variance times ref_spp / 16): a 16-sample
  variance estimate is too small most of the time on heavy-tailed pixels (caustics,
  the sun), which would make honest blocks look biased.  The 64 block z-scores are
  summed as a chi-square with 64 degrees of freedom and must not be beyond its
  1 - 1e-6 quantile; a wrong semantic (a flipped texture, a missing light, a BSDF off
  by a few per cent) moves whole blocks by many standard errors.
- **error**: the mean relMSE of 3 jaxrt renders (seeds 11-13) over the mean of
  Mitsuba's 8 runs at the same spp must be below 1.1 (the benchmark's goal: as good
  per sample) plus three standard errors of that ratio.

The bias test uses the mean of the same 3 renders (48 spp in all).

``far-offset`` is rendered by jaxrt translated to (1e4, 1e4, 1e4) and compared with
Mitsuba's render at the origin: ray offsets must work far from the origin.

A missing reference is a failure, not a skip: regenerate with
``scenes/mitsuba/make_references.py``.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import jaxrt
from jaxrt.image_io.exr import read_exr, read_exr_channels

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes" / "mitsuba"
INDEX = json.loads((SCENES / "references" / "index.json").read_text())
NAMES = sorted(k for k in INDEX if not k.startswith("_"))
EPS = INDEX["_about"]["eps"]
SEEDS = (11, 12, 13)
BLOCKS = 8
OVERRIDES = {"far-offset": {"$ox": 1e4, "$oy": 1e4, "$oz": 1e4}}


def test_every_scene_has_a_reference():
    xmls = sorted(p.stem for p in SCENES.glob("*.xml"))
    assert xmls == NAMES, "every scenes/mitsuba/*.xml needs a stored reference (make_references.py)"
    assert len(NAMES) >= 8


def reference(name: str):
    path = SCENES / "references" / f"{name}.exr"
    rgb = read_exr(path)[0].astype(np.float64)
    var = read_exr_channels(path)["variance"].astype(np.float64)
    return rgb, var


@dataclasses.dataclass
class Rendered:
    """SEEDS independent jaxrt renders at Mitsuba's low budget: their mean image and
    its variance (the renders' own estimates / len(SEEDS)^2 summed), the total spp,
    and each render's relMSE against the reference."""

    image: np.ndarray
    variance: np.ndarray
    spp: int
    relmse: list[float]
    film: object  # the scene's FilmDesc


@pytest.fixture(scope="module", params=NAMES)
def rendered(request):
    name = request.param
    info = INDEX[name]
    spp = info["mitsuba_relmse_at_low_spp"]["spp"]
    scene = jaxrt.load_scene(SCENES / f"{name}.xml", spp=spp, overrides=OVERRIDES.get(name))
    ref, ref_var = reference(name)
    results = [jaxrt.render(scene, seed=s, progress=False) for s in SEEDS]
    image = np.mean([r.image.astype(np.float64) for r in results], axis=0)
    variance = np.sum([r.variance.astype(np.float64) for r in results], axis=0) / len(SEEDS) ** 2
    relmse = [float(np.mean((r.image - ref) ** 2 / (ref**2 + EPS))) for r in results]
    return name, info, Rendered(image, variance, spp * len(SEEDS), relmse, scene.description.film), ref, ref_var


def splat_gain(film) -> float:
    """((int f)^2 / int f^2)^2 for the separable Gaussian f of `film`: the factor by
    which splatting lowers a pixel's variance (3.13 at stddev 0.5)."""
    s = film.filter_stddev
    r = 4 * s
    x = np.linspace(-r, r, 20001)
    f = np.maximum(np.exp(-(x**2) / (2 * s * s)) - np.exp(-(r**2) / (2 * s * s)), 0.0)
    return float((np.trapezoid(f, x) ** 2 / np.trapezoid(f * f, x)) ** 2)


def block_sums(x: np.ndarray) -> np.ndarray:
    h, w = x.shape[:2]
    ys = np.array_split(np.arange(h), BLOCKS)
    xs = np.array_split(np.arange(w), BLOCKS)
    return np.array([[x[np.ix_(y, xx)].sum() for xx in xs] for y in ys])


def test_unbiased_against_mitsuba(rendered):
    name, info, result, ref, ref_var = rendered
    img = result.image.astype(np.float64)
    assert img.shape == ref.shape and np.isfinite(img).all()  # (H, W, 3)
    mitsuba_var_low = ref_var * info["ref_spp"] / result.spp  # Mitsuba's at jaxrt's total spp
    # A floor of (1e-4 of the value)^2: where every sample sees the same radiance (a
    # constant sky) both variances are 0 and float32 rounding alone would be "bias".
    floor = (1e-4 * ref) ** 2
    var = np.maximum(np.maximum(result.variance.astype(np.float64), mitsuba_var_low), floor)
    ref_var = np.maximum(ref_var, floor / info["ref_spp"])
    # The three channels of a pixel come from the same paths: in a grey scene they are
    # fully correlated, so the variance of their sum is (sum of standard deviations)^2,
    # not the sum of variances (3x too small).  Pixels are independent of each other.
    img, ref = img.sum(-1), ref.sum(-1)
    var, ref_var = np.sqrt(var).sum(-1) ** 2, np.sqrt(ref_var).sum(-1) ** 2
    # Splatting (Mitsuba's Gaussian film, and jaxrt's filter_method: splat) shares each
    # sample among ~25 pixels: a pixel's variance is k times lower than one sample per
    # pixel would give, but sums over blocks of pixels are not (their pixels are
    # correlated), so block and image variances are k times the sum of the pixels'.
    k = splat_gain(result.film) if result.film.filter_method == "splat" else 1.0
    var, ref_var = var * k, ref_var * k
    n = img.size
    z = (img.mean() - ref.mean()) / np.sqrt((var.sum() + ref_var.sum()) / n**2)
    zb = (block_sums(img) - block_sums(ref)) / np.sqrt(block_sums(var) + block_sums(ref_var))
    chi2 = float((zb**2).sum())
    limit = stats.chi2.ppf(1 - 1e-6, BLOCKS * BLOCKS)
    assert abs(z) < 5.0, f"{name}: image mean {img.mean() / 3:.5f} vs Mitsuba {ref.mean() / 3:.5f}: z = {z:.2f}"
    worst = np.unravel_index(np.argmax(np.abs(zb)), zb.shape)
    assert chi2 < limit, f"{name}: block chi2 {chi2:.0f} > {limit:.0f}; worst block {worst} z = {zb[worst]:.1f}"


def test_relmse_as_good_as_mitsuba(rendered):
    name, info, result, ref, _ = rendered
    low = info["mitsuba_relmse_at_low_spp"]
    ours, theirs = np.asarray(result.relmse), np.asarray(low["runs"])
    ratio = ours.mean() / theirs.mean()
    # The goal is 1.1 (as good per sample); single renders' relMSE is heavy-tailed
    # on some scenes (grazing-plane's Mitsuba runs span 0.011-0.19), so the test
    # allows the ratio of the two means its standard error three times over.
    se = ratio * np.sqrt(ours.var(ddof=1) / ours.size / ours.mean() ** 2 + theirs.var(ddof=1) / theirs.size / theirs.mean() ** 2)
    assert ratio < 1.1 + 3 * se, (
        f"{name}: relMSE {ours.mean():.4g} (runs {np.round(ours, 5)}) against Mitsuba's {theirs.mean():.4g} "
        f"at {low['spp']} spp: ratio {ratio:.3f}, allowed {1.1 + 3 * se:.3f}"
    )
