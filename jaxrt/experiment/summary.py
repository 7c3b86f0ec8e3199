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

from jaxrt.experiment import metrics
from jaxrt.experiment.config import ExperimentConfig
from jaxrt.image_io.exr import read_exr

#: Columns of summary.csv, one row per strategy x budget.
SUMMARY_FIELDS = (
    "strategy", "budget_kind", "budget", "repetitions", "spp", "mse", "mse_se", "relmse", "relmse_se",
    "variance_repetitions", "variance_moments", "variance_ratio", "bias", "bias_ci95",
    "render_seconds", "compile_seconds", "rays_traced", "efficiency", "time_to_target",
    "time_to_target_extrapolated", "slope", "slope_se",
)


def summarize(cfg: ExperimentConfig, out: Path, rows: list[dict]) -> tuple[list[dict], dict]:
    """Statistics per (strategy, budget) over its repetitions, and the variance maps.

    **Returns:** `(table, maps)`: `table` rows keyed by :data:`SUMMARY_FIELDS`
    (relMSE and MSE: mean and standard error over repetitions; variances: pixel
    averages of the per-pixel variance of one render's mean, radiance^2; bias: mean
    of (image - reference) with its 95% CI half-width; times in seconds, compile the
    largest over repetitions; efficiency in 1/s; time_to_target in seconds or None),
    and `maps`: (strategy, Budget) -> (variance across repetitions, mean over
    repetitions of the second-moment variance), each (H, W, 3).
    """
    from jaxrt.image_io import read_exr, read_exr_channels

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
            relmse, relmse_se = metrics.mean_and_standard_error([r["relmse"] for r in mine])
            mse, mse_se = metrics.mean_and_standard_error([r["mse"] for r in mine])
            bias, bias_ci = metrics.confidence_interval95([r["mean_difference"] for r in mine])
            seconds = float(np.mean([r["render_seconds"] for r in mine]))
            table.append({
                "strategy": s.name, "budget_kind": b.kind,
                "budget": int(b.value) if b.kind == "spp" else b.value,
                "repetitions": len(mine),
                "spp": float(np.mean([r["spp"] for r in mine])),
                "mse": mse, "mse_se": mse_se, "relmse": relmse, "relmse_se": relmse_se,
                "variance_repetitions": float(np.nanmean(across)) if np.isfinite(across).any() else math.nan,
                "variance_moments": float(np.nanmean(from_moments)) if np.isfinite(from_moments).any() else math.nan,
                "variance_ratio": metrics.variance_ratio(across, from_moments)
                if np.isfinite(across).any() and np.isfinite(from_moments).any() else math.nan,
                "bias": bias, "bias_ci95": bias_ci,
                "render_seconds": seconds,
                "compile_seconds": float(max(r["compile_seconds"] for r in mine)),
                "rays_traced": float(np.mean([r["rays_traced"] for r in mine])),
                "efficiency": metrics.efficiency(relmse, seconds),
                "time_to_target": None,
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


def _fmt(x, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{digits}g}"


def markdown(cfg: ExperimentConfig, table: list[dict], reference_compile_seconds: float = 0.0) -> str:
    """The summary as Markdown: one table per budget, one line per strategy, and the
    compile time (`reference_compile_seconds`: the reference render's)."""
    lines = [f"# {cfg.name}", ""]
    if "description" in cfg.resolved:
        lines += [str(cfg.resolved["description"]).strip(), ""]
    lines += [
        f"Scene `{cfg.scene.name}`, {cfg.repetitions} repetitions (seeds {cfg.seed}..{cfg.seed + cfg.repetitions - 1}, "
        f"shared by every strategy), relMSE eps = {cfg.eps:g}. Reference: "
        + (f"`{cfg.reference['file']}`" if "file" in cfg.reference
           else f"{cfg.reference['spp']} spp with `{cfg.reference['strategy']}`, seed {cfg.reference['seed']}")
        + ". Time is render wall time (compile excluded); efficiency = 1 / (relMSE x time). "
        "Bias is the mean of (image - reference) with its 95% confidence interval over repetitions "
        "(the reference's own noise not included).",
        "",
    ]
    target = cfg.target_relmse
    for b in cfg.budgets:
        rows = [t for t in table if t["budget_kind"] == b.kind and float(t["budget"]) == float(b.value)]
        if not rows:
            continue
        lines += [f"## Budget {b.label}" + (" spp" if b.kind == "spp" else ""), ""]
        head = ["strategy", "spp", "relMSE +- se", "time (s)", "efficiency (1/s)", "bias [95% CI]",
                "var ratio (reps / moments)"]
        if target is not None:
            head.append(f"time to relMSE {target:g} (s)")
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for t in rows:
            cells = [
                t["strategy"], _fmt(t["spp"]), f"{_fmt(t['relmse'])} +- {_fmt(t['relmse_se'], 2)}",
                _fmt(t["render_seconds"]), _fmt(t["efficiency"]),
                f"{_fmt(t['bias'], 2)} [{_fmt(t['bias'] - t['bias_ci95'], 2)}, {_fmt(t['bias'] + t['bias_ci95'], 2)}]",
                _fmt(t["variance_ratio"]),
            ]
            if target is not None:
                if t["time_to_target"] is not None:
                    cells.append(_fmt(t["time_to_target"]))
                elif t.get("time_to_target_extrapolated") is not None:
                    cells.append(f"~{_fmt(t['time_to_target_extrapolated'], 2)} (extrapolated as 1/time)")
                else:
                    cells.append("n/a")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    slopes = {t["strategy"]: (t.get("slope"), t.get("slope_se")) for t in table}
    if any(v[0] is not None and math.isfinite(v[0]) for v in slopes.values()):
        lines += ["## Convergence", "", "Least-squares slope of log relMSE against log spp (1/spp convergence is -1).", "",
                  "| strategy | slope +- se |", "|---|---|"]
        lines += [f"| {name} | {_fmt(v[0])} +- {_fmt(v[1], 2)} |" for name, v in slopes.items()]
        lines.append("")
    compile_s = max((t["compile_seconds"] for t in table), default=0.0)
    if reference_compile_seconds:
        # Strategies differ only in data, so the reference render compiles the program
        # that every measured render then reuses.
        lines.append(f"Compile time: {reference_compile_seconds:.2f} s, once, for the reference render; every "
                     "strategy shares that program (a measured render's largest compile time: "
                     f"{compile_s:.2f} s). Compile time is reported apart from render time.")
    else:
        lines.append(f"Largest compile time of a render: {compile_s:.2f} s (reported apart from render time).")
    return "\n".join(lines) + "\n"


def write_summary(cfg: ExperimentConfig, out: Path, table: list[dict]) -> None:
    """Write summary.csv and summary.md into the results folder."""
    with (out / "summary.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=SUMMARY_FIELDS)
        w.writeheader()
        w.writerows({k: ("" if v is None else v) for k, v in t.items()} for t in table)
    reference = out / "reference.exr"
    compile_s = float(read_exr(reference)[1].get("compile_time_s", 0.0)) if reference.is_file() else 0.0
    (out / "summary.md").write_text(markdown(cfg, table, compile_s), encoding="utf-8")
