"""The experiment runner: a tiny end-to-end run, its numbers, resume, the variance
estimators, the unbiasedness check, config validation and sweeps.

One module-scoped tiny run (16x16 Cornell box, MIS strategies that share one compiled
program) feeds most tests, so the XLA compile happens once.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np
import pytest

from jaxrt.cli import main
from jaxrt.errors import JaxrtInputError
from jaxrt.experiment import load_config, metrics, run_experiment
from jaxrt.image_io import read_exr
from jaxrt.progressive import RenderResult

SCENE = str(Path(__file__).resolve().parent.parent / "scenes" / "cornell-box.yaml")

# Four repetitions: with two, the pixel-averaged variance estimates are too noisy
# (Cornell-box fireflies) for a factor-of-2 agreement check to be reliable.
TINY = {
    "name": "tiny-test",
    "scene": SCENE,
    "film": {"width": 16, "height": 16},
    "spp": [1, 2, 4],
    "repetitions": 4,
    "seed": 0,
    "reference": {"spp": 32, "seed": 1000, "strategy": "power"},
    "eps": 1e-2,
    "target_relmse": 1.2,
    "strategies": [
        {"name": "bsdf", "mis": "bsdf"},
        {"name": "nee", "mis": "nee"},
        {"name": "power", "mis": "power", "mis_beta": 2},
    ],
}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("exp") / "tiny"
    return run_experiment(TINY, out_dir=out)


def _summary(folder: Path) -> list[dict]:
    with (folder / "summary.csv").open() as f:
        return list(csv.DictReader(f))


def test_end_to_end_writes_every_file(tiny_run):
    for name in ("config.yaml", "meta.json", "measurements.csv", "measurements.json", "summary.csv",
                 "summary.md", "reference.exr", "relmse_vs_spp.png", "relmse_vs_time.png",
                 "efficiency.png", "variance_maps.png", "variance_ratio_maps.png", "efficiency_ratio_maps.png", "images.png", "paired.csv",
                 "relmse_vs_spp.pdf", "efficiency.pdf", "variance_maps.pdf"):
        assert (tiny_run / name).is_file() and (tiny_run / name).stat().st_size > 0, name
    rows = json.loads((tiny_run / "measurements.json").read_text())
    assert len(rows) == 3 * 3 * 4
    for s in ("bsdf", "nee", "power"):
        for b in (1, 2, 4):
            assert (tiny_run / f"images/variance_{s}_{b}.exr").is_file()
            for r in range(4):
                assert (tiny_run / f"images/{s}_{b}_r{r}.exr").is_file()
    for row in rows:
        for k in ("mse", "relmse", "mean_difference", "render_seconds"):
            assert np.isfinite(row[k]), (k, row)
        assert row["rays_traced"] > 0
    meta = json.loads((tiny_run / "meta.json").read_text())
    assert meta["jaxrt_version"] and meta["date"] and "machine" in meta
    for t in _summary(tiny_run):
        for k in ("relmse", "relmse_se", "mse", "bias", "bias_ci95", "render_seconds", "efficiency"):
            assert np.isfinite(float(t[k])), (k, t)
    md = (tiny_run / "summary.md").read_text()
    assert "| strategy |" in md and "Budget 4" in md
    # Every strategy but the baseline (the first) is compared with it at every budget.
    with (tiny_run / "paired.csv").open() as f:
        pairs = list(csv.DictReader(f))
    assert {(p["strategy"], p["budget"]) for p in pairs} == {(s, b) for s in ("nee", "power") for b in ("1", "2", "4")}
    assert all(p["baseline"] == "bsdf" and p["pairs"] == "4" for p in pairs)
    # NEE's 70x lower error on the box's small light is far outside any interval.
    assert {p["error_verdict"] for p in pairs if p["budget"] == "4"} == {"better"}
    assert "Against `bsdf` (paired by repetition)" in md and "reference's own noise" in md
    # The program compiles once, for the reference; the summary reports that, not 0 s.
    compiled = float(read_exr(tiny_run / "reference.exr")[1]["compile_time_s"])
    assert compiled > 0 and f"Compile time: {compiled:.2f} s, once, for the reference render" in md


def test_relmse_recomputed_from_saved_images(tiny_run):
    reference, _ = read_exr(tiny_run / "reference.exr")
    with (tiny_run / "measurements.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 36
    for row in rows:
        image, _ = read_exr(tiny_run / row["image"])
        x, ref = image.astype(np.float64), reference.astype(np.float64)
        expected = np.mean((x - ref) ** 2 / (ref**2 + 1e-2))
        assert float(row["relmse"]) == pytest.approx(expected, rel=1e-6)


def test_resume_renders_nothing_new(tiny_run):
    before = (tiny_run / "measurements.json").read_bytes()
    summary = (tiny_run / "summary.csv").read_text()
    start = time.perf_counter()
    run_experiment(TINY, out_dir=tiny_run)
    assert time.perf_counter() - start < 20
    assert (tiny_run / "measurements.json").read_bytes() == before
    assert (tiny_run / "summary.csv").read_text() == summary


def test_resume_finishes_an_interrupted_run(tiny_run, tmp_path):
    """Dropping the last rows (as if the run had been killed) re-renders exactly those."""
    import shutil

    out = tmp_path / "partial"
    shutil.copytree(tiny_run, out)
    rows = json.loads((out / "measurements.json").read_text())
    (out / "measurements.json").write_text(json.dumps(rows[:-3]))
    run_experiment(TINY, out_dir=out)
    again = json.loads((out / "measurements.json").read_text())
    assert len(again) == len(rows)
    assert again[:-3] == rows[:-3]
    # Same seeds and strategy: the re-rendered images are identical.
    assert [r["relmse"] for r in again[-3:]] == pytest.approx([r["relmse"] for r in rows[-3:]], rel=1e-6)


def test_resume_with_damaged_measurements_names_the_file(tiny_run, tmp_path):
    import shutil

    out = tmp_path / "damaged"
    shutil.copytree(tiny_run, out)
    text = (out / "measurements.json").read_text()
    (out / "measurements.json").write_text(text[: len(text) // 2])  # truncated, as by a full disk
    with pytest.raises(JaxrtInputError, match=r"measurements\.json.*damaged.*delete this file") as info:
        run_experiment(TINY, out_dir=out)
    assert "\n" not in str(info.value)


def test_resume_under_a_new_baseline_summarises_again_without_rendering(tiny_run, tmp_path):
    import shutil

    out = tmp_path / "rebased"
    shutil.copytree(tiny_run, out)
    before = (out / "measurements.json").read_bytes()
    run_experiment(TINY, overrides=["baseline=power"], out_dir=out)
    assert (out / "measurements.json").read_bytes() == before
    with (out / "paired.csv").open() as f:
        assert {(p["strategy"], p["baseline"]) for p in csv.DictReader(f)} == {("bsdf", "power"), ("nee", "power")}
    assert "baseline: power" in (out / "config.yaml").read_text()


def test_resume_refuses_a_different_config(tiny_run):
    with pytest.raises(JaxrtInputError, match="different config"):
        run_experiment(TINY, overrides=["eps=0.5"], out_dir=tiny_run)


def test_variance_estimators_are_unbiased_on_gaussian_samples():
    """Known variance: samples N(mu, sigma^2) give a mean of variance sigma^2 / spp."""
    rng = np.random.default_rng(7)
    sigma, spp, reps, pixels = 0.7, 8, 6, 4000
    samples = rng.normal(2.0, sigma, size=(reps, spp, pixels, 1, 3))
    means, second = samples.mean(axis=1), (samples**2).mean(axis=1)
    truth = sigma**2 / spp
    across = metrics.variance_across_repetitions(means)
    moments = np.stack([metrics.variance_from_moments(m, s, spp) for m, s in zip(means, second)])
    for estimate in (across.ravel(), moments.ravel()):
        se = estimate.std(ddof=1) / np.sqrt(estimate.size)
        assert abs(estimate.mean() - truth) < 3 * se
        assert se < 0.02 * truth  # the test has power: 3 se is a tight band
    # The renderer's own estimator is the same one.
    result = RenderResult(image=means[0].astype(np.float32), second_moment=second[0].astype(np.float32),
                          spp=spp, seed=0, compile_seconds=0.0, render_seconds=0.0, rays_traced=0)
    np.testing.assert_allclose(result.variance, moments[0], rtol=1e-3, atol=1e-7)
    assert metrics.variance_ratio(across, moments.mean(axis=0)) == pytest.approx(1.0, abs=0.05)


def test_rendered_variance_estimates_agree(tiny_run):
    ratios = [float(t["variance_ratio"]) for t in _summary(tiny_run) if float(t["spp"]) >= 2]
    assert len(ratios) == 6 and all(np.isfinite(ratios))
    geometric_mean = float(np.exp(np.mean(np.log(ratios))))
    assert 0.5 < geometric_mean < 2.0, ratios


def test_unbiased_strategies_agree_within_confidence_intervals(tiny_run):
    table = [t for t in _summary(tiny_run) if t["budget"] == "4"]
    assert {t["strategy"] for t in table} == {"bsdf", "nee", "power"}
    for a in table:
        for b in table:
            lo = max(float(a["bias"]) - float(a["bias_ci95"]), float(b["bias"]) - float(b["bias_ci95"]))
            hi = min(float(a["bias"]) + float(a["bias_ci95"]), float(b["bias"]) + float(b["bias_ci95"]))
            assert lo <= hi, (a["strategy"], b["strategy"])
        # and each interval covers zero bias against the reference
        assert abs(float(a["bias"])) <= float(a["bias_ci95"]) + 1e-6, a


def test_time_to_target_interpolates_log_log():
    assert metrics.time_to_target([1, 4], [1.0, 0.25], 0.5) == pytest.approx(2.0)
    assert metrics.time_to_target([1, 4], [1.0, 0.25], 0.1) is None
    assert metrics.time_to_target([1, 4], [1.0, 0.25], 2.0) is None


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"strategies": [{"name": "a", "mis": "bsdf", "bogus": 1}]}, r"strategies\[0\]\.bogus: unknown key"),
        ({"strategies": [{"mis": "bsdf"}, {"mis": "nonsense"}]}, r"strategies\[1\]\.mis: expected one of bsdf, nee"),
        ({"spp": [1, 0]}, r"spp\[1\]: expected an integer >= 1, got 0"),
        ({"spp": [-4]}, r"spp\[0\]: expected an integer >= 1"),
        ({"scene": "no/such/scene.yaml"}, r"scene: scene file does not exist"),
        ({"colour": 1}, r"colour: unknown key"),
        ({"technique_images": ["nope"]}, r"technique_images\[0\]: expected one of the strategy names"),
        ({"technique_images": "power"}, r"technique_images: expected a list of strategy names"),
    ],
)
def test_bad_configs_fail_before_rendering(monkeypatch, change, message):
    import jaxrt

    def no_render(*args, **kwargs):
        raise AssertionError("rendered before validating")

    monkeypatch.setattr(jaxrt, "render", no_render)
    with pytest.raises(JaxrtInputError, match=message):
        run_experiment({**TINY, **change}, out_dir="/nonexistent/never-created")


def test_cli_bad_config_exits_2_with_one_line(tmp_path, capsys):
    config = tmp_path / "bad.yaml"
    config.write_text(f"name: bad\nscene: {SCENE}\nspp: [1]\nstrategies:\n  - {{mis: bsdf}}\n  - {{mis: bogus}}\n")
    assert main(["experiment", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert f"{config}: strategies[1].mis: expected one of" in err
    assert not (tmp_path / "out").exists()


def test_sweep_override_multiplies_strategies():
    cfg = load_config({**TINY, "reference": {"spp": 16}, "strategies": [{"name": "fixed", "rr": "fixed"}]},
                      ["rr_p=0.3,0.7"])
    assert [(s.name, s.integrator) for s in cfg.strategies] == [
        ("fixed+rr_p=0.3", {"rr": "fixed", "rr_p": 0.3}),
        ("fixed+rr_p=0.7", {"rr": "fixed", "rr_p": 0.7}),
    ]
    targeted = load_config({**TINY, "reference": {"spp": 16}}, ["strategies[2].rr_p=0.2,0.4", "film.width=8"])
    assert [s.name for s in targeted.strategies] == ["bsdf", "nee", "power+rr_p=0.2", "power+rr_p=0.4"]
    assert targeted.width == 8 and targeted.resolved["film"]["width"] == 8
    with pytest.raises(JaxrtInputError, match=r"strategies\[0\]\.rr_p: expected a number"):
        load_config(TINY, ["strategies[0].rr_p=2"])


def test_rr_sweep_plots_efficiency_against_p(tiny_run, tmp_path):
    """A sweep that differs only in rr_p also gets efficiency_vs_p.png (one budget, same
    compiled program as the tiny run)."""
    config = {**TINY, "spp": [2], "repetitions": 2, "reference": {"spp": 16}, "strategies": [{"name": "fixed", "rr": "fixed", "rr_depth": 1}]}
    out = run_experiment(config, ["rr_p=0.3,0.7"], out_dir=tmp_path / "rr")
    assert (out / "efficiency_vs_p.png").stat().st_size > 0
    assert {t["strategy"] for t in _summary(out)} == {"fixed+rr_p=0.3", "fixed+rr_p=0.7"}


def test_convergence_slope_recovers_a_known_power_law():
    from jaxrt.experiment.metrics import convergence_slope

    spp = np.array([1, 2, 4, 8, 16, 32])
    rng = np.random.default_rng(0)
    relmse = 3.0 / spp * np.exp(rng.normal(0, 0.05, spp.size))
    slope, se = convergence_slope(spp, relmse)
    assert abs(slope + 1) < 4 * se + 1e-9 and se < 0.05
    biased = 3.0 / spp + 0.5  # a bias floor flattens the curve
    assert convergence_slope(spp, biased)[0] > -0.8


def test_rr_sweep_is_found_among_other_policies():
    """A fixed-p sweep inside a config that also has other RR policies still gets its
    efficiency-against-p plot (the other policies become reference levels)."""
    from jaxrt.experiment.config import load_config
    from jaxrt.experiment.plots import rr_sweep

    root = Path(__file__).resolve().parents[1]
    cfg = load_config(root / "configs" / "rr-survival.yaml", ["strategies[1].rr_p=0.2,0.6"])
    assert [p for p, _ in rr_sweep(cfg)] == [0.2, 0.6]
    assert rr_sweep(load_config(root / "configs" / "tiny.yaml")) is None


def test_sweeps_of_other_numeric_keys_are_found_with_their_defaults():
    """A strategy that leaves a swept key at its default is part of the sweep
    (env-compensation.yaml's `compensated` has c = 1 unwritten), and sweeping the
    reference's own strategy keeps the config valid (the reference takes the first
    value)."""
    from jaxrt.experiment.plots import parameter_sweep

    root = Path(__file__).resolve().parents[1]
    cfg = load_config(root / "configs" / "env-compensation.yaml")
    assert parameter_sweep(cfg, "env_compensation") == [
        (0.5, "compensated-0.5"), (1.0, "compensated"), (2.0, "compensated-2")]
    cfg = load_config(root / "configs" / "mis-veach.yaml", ["strategies[4].mis_beta=1,3"])
    assert parameter_sweep(cfg, "mis_beta") == [(1.0, "power+mis_beta=1"), (3.0, "power+mis_beta=3")]
    assert cfg.reference["strategy"] == "power+mis_beta=1"
    assert parameter_sweep(load_config(root / "configs" / "tiny.yaml"), "mis_beta") is None  # one power strategy


def test_time_budgets_and_a_stored_reference(tiny_run, tmp_path):
    """`seconds:` budgets render passes until the time is used (more time, more
    spp), and `reference: {file: ...}` reads a stored EXR instead of rendering one:
    the relMSE against it is recomputed from the saved images."""
    config = dict(TINY, name="timed", spp=None, seconds=[0.05, 0.3], repetitions=1,
                  reference={"file": str(tiny_run / "reference.exr")},
                  strategies=[{"name": "power", "mis": "power"}])
    del config["spp"]
    folder = run_experiment(config, out_dir=tmp_path / "timed")
    rows = _summary(folder)
    assert [r["budget_kind"] for r in rows] == ["seconds", "seconds"]
    spp = [float(r["spp"]) for r in rows]
    assert spp[0] >= 1 and spp[1] > spp[0]  # more time bought more samples
    assert all(float(r["render_seconds"]) >= float(r["budget"]) for r in rows)
    reference = read_exr(tiny_run / "reference.exr")[0]
    with (folder / "measurements.csv").open() as f:
        measured = list(csv.DictReader(f))
    for m in measured:
        image = read_exr(folder / m["image"])[0]
        np.testing.assert_allclose(metrics.relmse(image, reference, 1e-2), float(m["relmse"]), rtol=1e-6)


def test_time_to_target_extrapolates_only_outside_the_measured_range():
    seconds, relmse = [1.0, 2.0, 4.0], [0.4, 0.2, 0.1]
    assert metrics.time_to_target(seconds, relmse, 0.15) == pytest.approx(2 * 2**0.415, rel=1e-2)
    assert metrics.time_to_target(seconds, relmse, 0.05) is None
    assert metrics.time_to_target_extrapolated(seconds, relmse, 0.05) == pytest.approx(8.0)
    assert metrics.time_to_target_extrapolated(seconds, relmse, 0.8) == pytest.approx(0.5)


@pytest.mark.parametrize(
    "name", sorted(p.name for p in (Path(__file__).resolve().parent.parent / "configs").glob("*.yaml")
                   if not p.name.startswith("fit-"))
)
def test_bundled_experiment_configs_load(name):
    cfg = load_config(Path(__file__).resolve().parent.parent / "configs" / name)
    assert cfg.strategies and cfg.baseline in {s.name for s in cfg.strategies}
