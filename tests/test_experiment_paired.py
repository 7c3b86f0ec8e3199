"""Paired comparisons and the reference-noise correction of experiment summaries.

The interval arithmetic is checked by its coverage on simulated paired data with a
known answer; the summary's bookkeeping on a synthetic results folder (Gaussian
images whose variances are known, written as the runner writes them), so no render
is needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from jaxrt.experiment import load_config, metrics, paired
from jaxrt.experiment.summary import paired_table, summarize
from jaxrt.image_io import write_exr

SCENE = str(Path(__file__).resolve().parent.parent / "scenes" / "cornell-box.yaml")


def _coverage(n: int, trials: int, correlation: float, seed: int) -> tuple[float, float]:
    """Share of 95% intervals of mean(a) / mean(b) covering the true ratio, and their
    median width on the log scale."""
    rng = np.random.default_rng(seed)
    true_a, true_b = 2.0, 5.0
    hits, widths = 0, []
    for _ in range(trials):
        z = rng.standard_normal((2, n))
        za = z[0]
        zb = correlation * z[0] + np.sqrt(1 - correlation**2) * z[1]
        a = true_a * (1 + 0.1 * za)
        b = true_b * (1 + 0.1 * zb)
        r, lo, hi = paired.ratio_interval([a], [b])
        hits += lo <= true_a / true_b <= hi
        widths.append(np.log(hi / lo))
    return hits / trials, float(np.median(widths))


@pytest.mark.parametrize("correlation", [0.0, 0.95])
def test_ratio_interval_covers_the_true_ratio_95_percent_of_the_time(correlation):
    # 2000 trials: the binomial standard error of a 95% coverage is 0.5%, so the
    # window [0.93, 0.97] fails only if the interval is too narrow or too wide.
    cover, _ = _coverage(n=20, trials=2000, correlation=correlation, seed=1)
    assert 0.93 <= cover <= 0.97, cover


def test_pairing_narrows_the_interval_of_correlated_repetitions():
    _, independent = _coverage(n=8, trials=400, correlation=0.0, seed=2)
    _, correlated = _coverage(n=8, trials=400, correlation=0.95, seed=2)
    # With correlation rho the log ratio's variance scales as 2 (1 - rho): a width
    # ratio of sqrt(0.05) = 0.22.
    assert correlated / independent == pytest.approx(np.sqrt(0.05), rel=0.25)


def test_efficiency_ratio_combines_error_and_time():
    rng = np.random.default_rng(3)
    err_a, err_b = 1 + 0.01 * rng.standard_normal(10), 4 + 0.04 * rng.standard_normal(10)
    t_a, t_b = np.full(10, 2.0), np.full(10, 1.0)
    # Efficiency of a over b: (err_b t_b) / (err_a t_a) = 4 / 2.
    r, lo, hi = paired.ratio_interval([err_b, t_b], [err_a, t_a])
    assert r == pytest.approx(2.0, rel=0.01) and lo < 2.0 < hi and hi / lo < 1.05


def test_ratio_of_a_non_positive_mean_is_undefined():
    assert all(np.isnan(paired.ratio_interval([[-1.0, 0.5]], [[1.0, 1.0]])))
    r, lo, hi = paired.ratio_interval([[2.0]], [[1.0]])
    assert r == 2.0 and np.isnan(lo) and np.isnan(hi)


def test_verdicts_read_the_interval_against_one():
    assert paired.verdict(0.5, 0.8, higher_is_better=False) == paired.BETTER
    assert paired.verdict(0.5, 0.8, higher_is_better=True) == paired.WORSE
    assert paired.verdict(1.2, 3.0, higher_is_better=True) == paired.BETTER
    assert paired.verdict(0.9, 1.1, higher_is_better=True) == paired.UNDECIDED
    assert paired.verdict(float("nan"), float("nan"), higher_is_better=True) == paired.UNDECIDED


def _synthetic_folder(out: Path, *, reps: int, sigma_ref: float, scales: dict, eps: float = 1e-2):
    """A results folder as the runner leaves it, for strategies whose images are
    mean + scale * sigma * z with the same z per repetition for every strategy
    (common random numbers), and a reference with its own noise, sigma_ref times the
    mean (small beside it, as a reference's is: relMSE's denominator uses the noisy
    reference, which biases the correction at second order in sigma_ref)."""
    rng = np.random.default_rng(7)
    h, w = 24, 32
    mean = 0.2 + rng.random((h, w, 3))
    sigma = 0.05 * mean
    ref = mean * (1 + sigma_ref * rng.standard_normal(mean.shape))
    write_exr(out / "reference.exr", ref, {"compile_time_s": 1.0},
              extra_channels={"variance": (sigma_ref * mean) ** 2})
    rows = []
    for rep in range(reps):
        z = rng.standard_normal(mean.shape)
        for name, scale in scales.items():
            image = mean + scale * sigma * z
            path = f"images/{name}_4_r{rep}.exr"
            write_exr(out / path, image, extra_channels={"variance": (scale * sigma) ** 2})
            rows.append({
                "strategy": name, "budget_kind": "spp", "budget": 4, "repetition": rep, "seed": rep, "spp": 4,
                "render_seconds": 1.0, "compile_seconds": 0.0, "rays_traced": 1000, "rr_terminated": 0,
                "path_vertices": 0, "mse": metrics.mse(image, ref), "relmse": metrics.relmse(image, ref, eps),
                "mean_difference": metrics.mean_difference(image, ref), "image": path,
            })
    expected = {n: float(np.mean((s * sigma) ** 2 / (ref**2 + eps))) for n, s in scales.items()}
    return rows, expected


def _config(names, baseline=None):
    cfg = {"name": "synthetic", "scene": SCENE, "spp": [4], "repetitions": 3,
           "strategies": [{"name": n, "mis": "power"} for n in names]}
    if baseline:
        cfg["baseline"] = baseline
    return load_config(cfg)


def test_reference_noise_is_subtracted_from_relmse(tmp_path):
    # The reference is as noisy as the renders: without the correction every relMSE
    # would read about twice its true value.
    sigma_ref = 0.05
    rows, expected = _synthetic_folder(tmp_path, reps=3, sigma_ref=sigma_ref, scales={"a": 1.0, "b": 0.5})
    table, _ = summarize(_config(["a", "b"]), tmp_path, rows)
    for t in table:
        true = expected[t["strategy"]]
        assert t["relmse_raw"] > 1.5 * true, t
        # What is left is the luck of N = 24 x 32 x 3 squared Gaussians, in the
        # reference's noise (one image) and the renders' (3): a relative standard
        # error of sqrt(2 / N) each.  Four of them.
        tol = 4 * np.sqrt(2 / (24 * 32 * 3)) * (t["reference_noise"] + true / np.sqrt(3))
        assert abs(t["relmse"] - true) < tol, (t, true, tol)
        assert t["relative_variance"] == pytest.approx(true, rel=1e-5), t
        assert t["reference_noise"] > 0


def test_paired_table_finds_a_halved_variance(tmp_path):
    rows, _ = _synthetic_folder(tmp_path, reps=3, sigma_ref=1e-3, scales={"a": 1.0, "b": np.sqrt(0.5), "c": 1.0})
    table, _ = summarize(_config(["a", "b", "c"]), tmp_path, rows)
    pairs = {p["strategy"]: p for p in paired_table(_config(["a", "b", "c"]), table)}
    assert set(pairs) == {"b", "c"} and all(p["baseline"] == "a" and p["pairs"] == 3 for p in pairs.values())
    b, c = pairs["b"], pairs["c"]
    assert b["variance_ratio"] == pytest.approx(0.5, rel=1e-4)
    assert b["relmse_ratio_low"] < 0.5 < b["relmse_ratio_high"] < 0.6
    assert b["error_verdict"] == paired.BETTER and b["efficiency_verdict"] == paired.BETTER
    assert b["efficiency_ratio"] == pytest.approx(1 / b["relmse_ratio"], rel=1e-9)
    # c is the baseline itself, sample for sample: no difference to find.
    assert c["relmse_ratio"] == pytest.approx(1.0) and c["error_verdict"] == paired.UNDECIDED


def test_baseline_key_picks_the_strategy_and_refuses_unknown_names(tmp_path):
    assert _config(["a", "b"]).baseline == "a"
    assert _config(["a", "b"], baseline="b").baseline == "b"
    from jaxrt.errors import JaxrtInputError

    with pytest.raises(JaxrtInputError, match=r"baseline: expected one of the strategy names a, b, got 'z'"):
        _config(["a", "b"], baseline="z")


def test_crop_window_finds_the_noisiest_region():
    from jaxrt.experiment.plots import crop_window

    v = np.zeros((40, 80))
    v[30:38, 5:20] = 1.0  # a noisy patch of 8 x 15 pixels
    y0, y1, x0, x1 = crop_window(v)
    assert (y1 - y0, x1 - x0) == (10, 20)
    assert y0 <= 30 and y1 >= 38 and x0 <= 5 and x1 >= 20
    assert crop_window(np.full((8, 8), np.nan)) == (0, 2, 0, 2)
