"""Per (strategy, budget) statistics of an experiment, and its Markdown summary.

Everything here is computed from the results folder (measurement rows and the saved
repetition images), never from renders held in memory, so a resumed run summarises
exactly what a single uninterrupted run would.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from jaxrt.experiment import metrics, paired
from jaxrt.experiment.config import ExperimentConfig
from jaxrt.image_io.exr import read_exr

#: Columns of summary.csv, one row per strategy x budget.
SUMMARY_FIELDS = (
    "strategy", "budget_kind", "budget", "repetitions", "spp", "mse", "mse_se", "relmse", "relmse_se",
    "relmse_raw", "reference_noise", "relative_variance",
    "variance_repetitions", "variance_moments", "variance_ratio", "bias", "bias_ci95", "bias_ci95_moments",
    "render_seconds", "render_seconds_se", "compile_seconds", "rays_traced", "efficiency", "efficiency_se",
    "efficiency_per_mray", "path_vertices_per_sample", "rr_deaths_per_vertex", "time_to_target",
    "time_to_target_extrapolated", "slope", "slope_se",
)
#: Columns of paired.csv, one row per strategy x budget other than the baseline.
PAIRED_FIELDS = (
    "strategy", "baseline", "budget_kind", "budget", "pairs",
    "relmse_ratio", "relmse_ratio_low", "relmse_ratio_high", "relmse_difference", "relmse_difference_ci95",
    "variance_ratio", "variance_ratio_low", "variance_ratio_high",
    "efficiency_ratio", "efficiency_ratio_low", "efficiency_ratio_high",
    "ray_efficiency_ratio", "ray_efficiency_ratio_low", "ray_efficiency_ratio_high",
    "error_verdict", "efficiency_verdict",
)
#: The reference's own noise counts as negligible below this share of the smallest
#: measured relMSE; above it the summary says so (it has been subtracted either way).
REFERENCE_NOISE_WARNING = 0.1


def read_reference(out: Path) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The run's ``reference.exr`` as float64 ``(image, variance of its pixel means)``;
    None for a missing file, and a None variance for a reference given as a file
    without a finite ``variance`` layer."""
    from jaxrt.image_io import read_exr, read_exr_channels

    path = out / "reference.exr"
    if not path.is_file():
        return None, None
    variance = read_exr_channels(path).get("variance")
    variance = variance.astype(np.float64) if variance is not None and np.isfinite(variance).all() else None
    return read_exr(path)[0].astype(np.float64), variance


def reference_noise(reference: np.ndarray | None, variance: np.ndarray | None, eps: float) -> float | None:
    """The reference's own contribution to every relMSE: mean over pixels and channels
    of var(ref) / (ref^2 + eps), from the per-pixel variance of its mean (None
    without one).

    A render x and an independent reference r have E[(x - r)^2] = Var x + Var r +
    bias^2, so this term inflates every measured relMSE by the same amount; it is
    subtracted in the summary (``relmse``; ``relmse_raw`` keeps the measured mean)."""
    if reference is None or variance is None:
        return None
    return float(np.mean(variance / (reference * reference + eps)))


def summarize(cfg: ExperimentConfig, out: Path, rows: list[dict]) -> tuple[list[dict], dict]:
    """Statistics per (strategy, budget) over its repetitions, and the variance maps.

    **Returns:** `(table, maps)`: `table` rows keyed by :data:`SUMMARY_FIELDS`
    (relMSE and MSE: mean and standard error over repetitions, relMSE with the
    reference's noise (:func:`reference_noise`) subtracted, ``relmse_raw`` as
    measured; ``relative_variance``: the relMSE expected from each render's own
    second moments, mean of var / (ref^2 + eps); variances: pixel averages of the
    per-pixel variance of one render's mean, radiance^2; bias: mean of (image -
    reference) with its 95% CI half-width over the repetitions (Student's t) and
    the reference's own error in its mean (``bias_ci95_moments``: the same from the
    renders' second moments instead of their spread); times in seconds, compile the largest over
    repetitions; efficiency 1 / (relMSE x time) in 1/s with its standard error,
    ``efficiency_per_mray`` 1 / (relMSE x million rays traced); path vertices per
    sample and roulette deaths per vertex; time_to_target in seconds or None), and
    `maps`: (strategy, Budget) -> (variance across repetitions, mean over repetitions
    of the second-moment variance), each (H, W, 3).  Each row also holds its
    per-repetition values under ``"_series"`` for :func:`paired_table`.
    """
    from jaxrt.image_io import read_exr, read_exr_channels

    reference, reference_variance = read_reference(out)
    noise = reference_noise(reference, reference_variance, cfg.eps)
    # The variance of the reference's image mean (pixels independent).
    reference_mean_variance = None if reference_variance is None else float(
        np.sum(reference_variance) / reference_variance.size**2)
    table, maps = [], {}
    for s in cfg.strategies:
        for b in cfg.budgets:
            mine = sorted(
                (r for r in rows if r["strategy"] == s.name and r["budget_kind"] == b.kind
                 and float(r["budget"]) == float(b.value)),
                key=lambda r: r["repetition"],
            )
            if not mine:
                continue
            images = np.stack([read_exr(out / r["image"])[0] for r in mine])
            moments = np.stack([read_exr_channels(out / r["image"])["variance"] for r in mine])
            across = metrics.variance_across_repetitions(images)
            from_moments = moments.astype(np.float64).mean(axis=0)
            maps[(s.name, b)] = (across, from_moments)
            raw = np.array([r["relmse"] for r in mine], np.float64)
            corrected = raw - (noise or 0.0)
            relative_variance = (
                np.array([np.mean(m.astype(np.float64) / (reference**2 + cfg.eps)) for m in moments])
                if reference is not None else np.full(len(mine), np.nan)
            )
            seconds = np.array([r["render_seconds"] for r in mine], np.float64)
            rays = np.array([r["rays_traced"] for r in mine], np.float64)
            spp = np.array([r["spp"] for r in mine], np.float64)
            vertices = np.array([r.get("path_vertices") or 0 for r in mine], np.float64)
            deaths = np.array([r.get("rr_terminated") or 0 for r in mine], np.float64)
            relmse, relmse_se = metrics.mean_and_standard_error(corrected)
            mse, mse_se = metrics.mean_and_standard_error([r["mse"] for r in mine])
            bias, bias_ci = metrics.confidence_interval95([r["mean_difference"] for r in mine])
            # The reference's own error in its mean is in every mean difference alike.
            ref_ci = 1.96 * math.sqrt(reference_mean_variance or 0.0)
            bias_ci = math.hypot(bias_ci, ref_ci)
            # Beside it, the interval from each render's own second moments (hundreds of
            # thousands of samples each): Student's t over 2-4 repetitions is as
            # uncertain as the spread it estimates.
            means_var = moments.astype(np.float64).reshape(len(mine), -1)
            mean_var = float(np.sum(means_var) / (means_var.shape[1] ** 2 * len(mine) ** 2))
            bias_ci_moments = math.hypot(1.96 * math.sqrt(mean_var), ref_ci) if np.isfinite(mean_var) else math.nan
            time_mean, time_se = metrics.mean_and_standard_error(seconds)
            efficiency = metrics.efficiency(relmse, time_mean)
            # Delta method: relative errors of the two means add in quadrature.
            rel = math.hypot(relmse_se / relmse if relmse > 0 else math.nan, time_se / time_mean)
            pixels = images.shape[1] * images.shape[2]
            table.append({
                "strategy": s.name, "budget_kind": b.kind,
                "budget": int(b.value) if b.kind == "spp" else b.value,
                "repetitions": len(mine),
                "spp": float(spp.mean()),
                "mse": mse, "mse_se": mse_se, "relmse": relmse, "relmse_se": relmse_se,
                "relmse_raw": float(raw.mean()),
                "reference_noise": math.nan if noise is None else noise,
                "relative_variance": float(np.mean(relative_variance)),
                "variance_repetitions": float(np.nanmean(across)) if np.isfinite(across).any() else math.nan,
                "variance_moments": float(np.nanmean(from_moments)) if np.isfinite(from_moments).any() else math.nan,
                "variance_ratio": metrics.variance_ratio(across, from_moments)
                if np.isfinite(across).any() and np.isfinite(from_moments).any() else math.nan,
                "bias": bias, "bias_ci95": bias_ci, "bias_ci95_moments": bias_ci_moments,
                "render_seconds": time_mean, "render_seconds_se": time_se,
                "compile_seconds": float(max(r["compile_seconds"] for r in mine)),
                "rays_traced": float(rays.mean()),
                "efficiency": efficiency, "efficiency_se": efficiency * rel if math.isfinite(efficiency) else math.nan,
                "efficiency_per_mray": metrics.efficiency(relmse, rays.mean() / 1e6),
                "path_vertices_per_sample": float(vertices.mean() / (spp.mean() * pixels)) if vertices.any() else math.nan,
                "rr_deaths_per_vertex": float(deaths.sum() / vertices.sum()) if vertices.any() else math.nan,
                "time_to_target": None,
                "_series": {
                    "repetition": np.array([r["repetition"] for r in mine]), "relmse": corrected,
                    "relative_variance": relative_variance, "seconds": seconds, "rays": rays,
                },
            })
    for s in cfg.strategies:
        curve = [t for t in table if t["strategy"] == s.name and t["budget_kind"] == "spp"]
        slope, slope_se = metrics.convergence_slope([t["spp"] for t in curve], [t["relmse"] for t in curve])
        for t in table:
            if t["strategy"] == s.name:
                t["slope"], t["slope_se"] = slope, slope_se
    if cfg.target_relmse is not None:
        for s in cfg.strategies:
            curve = [t for t in table if t["strategy"] == s.name]
            times, errors = [t["render_seconds"] for t in curve], [t["relmse"] for t in curve]
            reached = metrics.time_to_target(times, errors, cfg.target_relmse)
            guess = None if reached is not None else metrics.time_to_target_extrapolated(times, errors, cfg.target_relmse)
            for t in curve:
                t["time_to_target"] = reached
                t["time_to_target_extrapolated"] = guess
    return table, maps


def paired_table(cfg: ExperimentConfig, table: list[dict]) -> list[dict]:
    """Each strategy against the baseline (``cfg.baseline``) at each budget, over the
    repetitions both have (same seeds): rows keyed by :data:`PAIRED_FIELDS`.

    Ratios are strategy / baseline with 95% intervals (:func:`jaxrt.experiment.paired.ratio_interval`):
    relMSE (reference noise removed; below 1 is better), the second-moment relative
    variance (below 1 is better; it carries no reference noise, and no bias),
    efficiency 1 / (relMSE x time) and per traced ray (above 1 is better).  The
    relMSE difference is paired too.  Verdicts read the relMSE and efficiency
    intervals: ``better``, ``worse`` or ``not distinguishable`` at 95%."""
    by_key = {(t["strategy"], t["budget_kind"], float(t["budget"])): t for t in table}
    out = []
    for t in table:
        if t["strategy"] == cfg.baseline:
            continue
        base = by_key.get((cfg.baseline, t["budget_kind"], float(t["budget"])))
        if base is None:
            continue
        mine, theirs = t["_series"], base["_series"]
        common = np.intersect1d(mine["repetition"], theirs["repetition"])
        pick = lambda series, k: series[k][np.searchsorted(series["repetition"], common)]  # noqa: E731
        a = {k: pick(mine, k) for k in ("relmse", "relative_variance", "seconds", "rays")}
        b = {k: pick(theirs, k) for k in ("relmse", "relative_variance", "seconds", "rays")}
        err = paired.ratio_interval([a["relmse"]], [b["relmse"]])
        diff, diff_ci = paired.difference_interval(a["relmse"], b["relmse"])
        var = paired.ratio_interval([a["relative_variance"]], [b["relative_variance"]])
        eff = paired.ratio_interval([b["relmse"], b["seconds"]], [a["relmse"], a["seconds"]])
        ray = paired.ratio_interval([b["relmse"], b["rays"]], [a["relmse"], a["rays"]])
        out.append({
            "strategy": t["strategy"], "baseline": cfg.baseline, "budget_kind": t["budget_kind"],
            "budget": t["budget"], "pairs": int(common.size),
            "relmse_ratio": err[0], "relmse_ratio_low": err[1], "relmse_ratio_high": err[2],
            "relmse_difference": diff, "relmse_difference_ci95": diff_ci,
            "variance_ratio": var[0], "variance_ratio_low": var[1], "variance_ratio_high": var[2],
            "efficiency_ratio": eff[0], "efficiency_ratio_low": eff[1], "efficiency_ratio_high": eff[2],
            "ray_efficiency_ratio": ray[0], "ray_efficiency_ratio_low": ray[1], "ray_efficiency_ratio_high": ray[2],
            "error_verdict": paired.verdict(err[1], err[2], higher_is_better=False),
            "efficiency_verdict": paired.verdict(eff[1], eff[2], higher_is_better=True),
        })
    return out


def _fmt(x, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{digits}g}"


def _interval(ratio: float, low: float, high: float) -> str:
    if not math.isfinite(ratio):
        return "n/a"
    if not (math.isfinite(low) and math.isfinite(high)):
        return f"{ratio:.3g}"
    return f"{ratio:.3g} [{low:.3g}, {high:.3g}]"


def _noise_lines(table: list[dict]) -> list[str]:
    noise = next((t["reference_noise"] for t in table), math.nan)
    if not math.isfinite(noise):
        return ["The reference's own noise is unknown (a reference file without a variance channel): "
                "it is in every relMSE, and ratios are pulled towards 1 by it.", ""]
    smallest = min((t["relmse_raw"] for t in table), default=math.nan)
    share = noise / smallest if smallest > 0 else math.nan
    line = (f"The reference's own noise, mean var(ref) / (ref^2 + eps) = {_fmt(noise)}, is "
            f"{_fmt(100 * share, 2)}% of the smallest measured relMSE; it has been subtracted from every relMSE "
            "below (relmse_raw in summary.csv keeps the measured value).")
    if share > REFERENCE_NOISE_WARNING:
        line += (f" **Warning:** that is more than {REFERENCE_NOISE_WARNING:.0%}: the subtracted relMSEs carry "
                 "the reference's noise in their spread, and a reference with more spp would measure them better.")
    return [line, ""]


def _paired_lines(cfg: ExperimentConfig, pairs: list[dict], budget) -> list[str]:
    rows = [p for p in pairs if p["budget_kind"] == budget.kind and float(p["budget"]) == float(budget.value)]
    if not rows:
        return []
    head = ["strategy", "relMSE ratio [95% CI]", "relMSE difference", "variance ratio [95% CI]",
            "efficiency ratio [95% CI]", "per-ray efficiency ratio", "error", "efficiency"]
    lines = [f"Against `{cfg.baseline}` (paired by repetition):", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in rows:
        lines.append("| " + " | ".join([
            p["strategy"],
            _interval(p["relmse_ratio"], p["relmse_ratio_low"], p["relmse_ratio_high"]),
            f"{_fmt(p['relmse_difference'])} +- {_fmt(p['relmse_difference_ci95'], 2)}",
            _interval(p["variance_ratio"], p["variance_ratio_low"], p["variance_ratio_high"]),
            _interval(p["efficiency_ratio"], p["efficiency_ratio_low"], p["efficiency_ratio_high"]),
            _interval(p["ray_efficiency_ratio"], p["ray_efficiency_ratio_low"], p["ray_efficiency_ratio_high"]),
            p["error_verdict"], p["efficiency_verdict"],
        ]) + " |")
    return lines + [""]


def markdown(cfg: ExperimentConfig, table: list[dict], reference_compile_seconds: float = 0.0,
             pairs: list[dict] | None = None) -> str:
    """The summary as Markdown: one table per budget, one line per strategy, each
    budget's paired comparison against the baseline (`pairs`, from
    :func:`paired_table`), and the compile time (`reference_compile_seconds`: the
    reference render's)."""
    pairs = [] if pairs is None else pairs
    lines = [f"# {cfg.name}", ""]
    if "description" in cfg.resolved:
        lines += [str(cfg.resolved["description"]).strip(), ""]
    lines += [
        f"Scene `{cfg.scene.name}`, {cfg.repetitions} repetitions (seeds {cfg.seed}..{cfg.seed + cfg.repetitions - 1}, "
        f"shared by every strategy), relMSE eps = {cfg.eps:g}. Reference: "
        + (f"`{cfg.reference['file']}`" if "file" in cfg.reference
           else f"{cfg.reference['spp']} spp with `{cfg.reference['strategy']}`, seed {cfg.reference['seed']}")
        + ". Time is render wall time (compile excluded), mean +- standard error; efficiency = 1 / (relMSE x time), "
        "per Mray = 1 / (relMSE x million rays traced). "
        "Bias is the mean of (image - reference) with its 95% confidence interval over repetitions (Student's t) "
        "and the reference's own error in its mean (summary.csv's bias_ci95_moments: the interval from the renders' "
        "second moments instead). With few repetitions sharing their seeds, every strategy's interval moves with "
        "the same luck; the paired comparisons are the test between strategies.",
        "",
        *_noise_lines(table),
        f"Paired comparisons: each strategy against the baseline `{cfg.baseline}` over the repetitions that share "
        "their seeds (95% intervals by the delta method, Student's t). Ratios are strategy / baseline: below 1 is "
        "better for relMSE and for the variance from each render's second moments (no reference noise, no bias); "
        "above 1 is better for efficiency. A verdict is 'better' or 'worse' only when the interval excludes 1.",
        "",
    ]
    target = cfg.target_relmse
    for b in cfg.budgets:
        rows = [t for t in table if t["budget_kind"] == b.kind and float(t["budget"]) == float(b.value)]
        if not rows:
            continue
        lines += [f"## Budget {b.label}" + (" spp" if b.kind == "spp" else ""), ""]
        head = ["strategy", "spp", "relMSE +- se", "time (s)", "efficiency (1/s)", "per Mray", "bias [95% CI]",
                "var ratio (reps / moments)"]
        if any(math.isfinite(t["path_vertices_per_sample"]) for t in rows):
            head += ["vertices / sample", "RR deaths / vertex"]
        if target is not None:
            head.append(f"time to relMSE {target:g} (s)")
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for t in rows:
            cells = [
                t["strategy"], _fmt(t["spp"]), f"{_fmt(t['relmse'])} +- {_fmt(t['relmse_se'], 2)}",
                f"{_fmt(t['render_seconds'])} +- {_fmt(t['render_seconds_se'], 2)}",
                f"{_fmt(t['efficiency'])} +- {_fmt(t['efficiency_se'], 2)}", _fmt(t["efficiency_per_mray"]),
                f"{_fmt(t['bias'], 2)} [{_fmt(t['bias'] - t['bias_ci95'], 2)}, {_fmt(t['bias'] + t['bias_ci95'], 2)}]",
                _fmt(t["variance_ratio"]),
            ]
            if "vertices / sample" in head:
                cells += [_fmt(t["path_vertices_per_sample"]), _fmt(t["rr_deaths_per_vertex"], 2)]
            if target is not None:
                if t["time_to_target"] is not None:
                    cells.append(_fmt(t["time_to_target"]))
                elif t.get("time_to_target_extrapolated") is not None:
                    cells.append(f"~{_fmt(t['time_to_target_extrapolated'], 2)} (extrapolated as 1/time)")
                else:
                    cells.append("n/a")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        lines += _paired_lines(cfg, pairs, b)
    slopes = {t["strategy"]: (t.get("slope"), t.get("slope_se")) for t in table}
    if any(v[0] is not None and math.isfinite(v[0]) for v in slopes.values()):
        lines += ["## Convergence", "", "Least-squares slope of log relMSE against log spp (1/spp convergence is -1).", "",
                  "| strategy | slope +- se |", "|---|---|"]
        lines += [f"| {name} | {_fmt(v[0])} +- {_fmt(v[1], 2)} |" for name, v in slopes.items()]
        lines.append("")
    compile_s = max((t["compile_seconds"] for t in table), default=0.0)
    # (Over half a second: a program read back from the disk cache costs a few tenths.)
    own = [t["strategy"] for t in table if t["compile_seconds"] > 0.5 and t["strategy"] != cfg.reference.get("strategy")]
    if reference_compile_seconds:
        # Strategies that differ only in data reuse the reference render's program; a
        # strategy that changes the program's structure (nee_samples, mis: optimal)
        # compiles its own, once.
        shared = ("every strategy shares that program" if not own else
                  f"{', '.join(dict.fromkeys(own))} compiled a program of its own")
        lines.append(f"Compile time: {reference_compile_seconds:.2f} s, once, for the reference render; {shared} "
                     f"(a measured render's largest compile time: {compile_s:.2f} s). Compile time is reported "
                     "apart from render time.")
    else:
        lines.append(f"Largest compile time of a render: {compile_s:.2f} s (reported apart from render time).")
    return "\n".join(lines) + "\n"


def write_summary(cfg: ExperimentConfig, out: Path, table: list[dict]) -> list[dict]:
    """Write summary.csv, paired.csv and summary.md into the results folder; returns
    the paired rows (:func:`paired_table`)."""
    pairs = paired_table(cfg, table)
    with (out / "summary.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=SUMMARY_FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows({k: ("" if v is None else v) for k, v in t.items()} for t in table)
    with (out / "paired.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=PAIRED_FIELDS)
        w.writeheader()
        w.writerows(pairs)
    reference = out / "reference.exr"
    compile_s = float(read_exr(reference)[1].get("compile_time_s", 0.0)) if reference.is_file() else 0.0
    (out / "summary.md").write_text(markdown(cfg, table, compile_s, pairs), encoding="utf-8")
    return pairs
