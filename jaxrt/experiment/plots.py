"""Plots of an experiment's summary (matplotlib, Agg backend: files only, no display).

- ``relmse_vs_spp.png``, ``relmse_vs_time.png``: log-log error curves, one line per
  strategy with standard-error bars, and a dashed slope -1 line: the rate of any
  unbiased Monte Carlo estimator, so parallel curves differ only by a constant.
- ``efficiency.png``: 1 / (relMSE x time) per strategy at the largest budget.
- ``variance_maps.png``: per-pixel variance (second-moment estimate, mean of RGB) of
  each strategy at the largest budget, side by side on one logarithmic colour scale.
- ``efficiency_vs_p.png``: efficiency against the survival probability ``rr_p``, only
  when the strategies differ in nothing but ``rr_p`` (a Russian-roulette sweep).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from jaxrt.experiment.config import ExperimentConfig


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _curve(table, strategy, x_key):
    rows = sorted((t for t in table if t["strategy"] == strategy), key=lambda t: t[x_key])
    x = np.array([t[x_key] for t in rows], float)
    y = np.array([t["relmse"] for t in rows], float)
    e = np.array([0.0 if not math.isfinite(t["relmse_se"]) else t["relmse_se"] for t in rows], float)
    return x, y, e


def _error_plot(plt, cfg, table, x_key, xlabel, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 4.5))
    anchor = None
    for s in cfg.strategies:
        x, y, e = _curve(table, s.name, x_key)
        ok = (x > 0) & (y > 0)
        if not ok.any():
            continue
        ax.errorbar(x[ok], y[ok], yerr=np.minimum(e[ok], 0.999 * y[ok]), marker="o", capsize=3, label=s.name)
        anchor = anchor or (x[ok][0], y[ok][0], x[ok][-1])
    if anchor is not None:
        x0, y0, x1 = anchor
        xs = np.array([x0, max(x1, x0 * 2)])
        ax.plot(xs, y0 * x0 / xs, "k--", lw=1, label="slope -1")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"relMSE (eps = {cfg.eps:g})")
    ax.set_title(cfg.name)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _largest_budget_rows(cfg, table):
    b = cfg.budgets[-1]
    return [t for t in table if t["budget_kind"] == b.kind and float(t["budget"]) == float(b.value)], b


def rr_sweep(cfg: ExperimentConfig) -> list[tuple[float, str]] | None:
    """(rr_p, strategy name) pairs of the largest group of two or more strategies
    that differ only in ``rr_p`` (a Russian-roulette sweep, e.g. from
    ``strategies[1].rr_p=0.1,0.3,...``); None without one."""
    groups: dict = {}
    for s in cfg.strategies:
        if s.integrator.get("rr_p") is None:
            continue
        rest = tuple(sorted((k, str(v)) for k, v in s.integrator.items() if k != "rr_p"))
        groups.setdefault(rest, []).append((float(s.integrator["rr_p"]), s.name))
    sweeps = [sorted(g) for g in groups.values() if len({p for p, _ in g}) == len(g) >= 2]
    return max(sweeps, key=len) if sweeps else None


def write_plots(cfg: ExperimentConfig, out: Path, table: list[dict], maps: dict) -> list[Path]:
    """Write every plot that applies into `out`; returns their paths."""
    plt = _pyplot()
    written = [out / "relmse_vs_spp.png", out / "relmse_vs_time.png"]
    _error_plot(plt, cfg, table, "spp", "samples per pixel", written[0])
    _error_plot(plt, cfg, table, "render_seconds", "render time (s)", written[1])

    rows, budget = _largest_budget_rows(cfg, table)
    fig, ax = plt.subplots(figsize=(max(4, 1.2 * len(rows) + 2), 4))
    ax.bar([t["strategy"] for t in rows], [t["efficiency"] for t in rows], color="tab:blue")
    ax.set_ylabel("efficiency 1 / (relMSE x time)  (1/s)")
    ax.set_title(f"{cfg.name}: budget {budget.label}")
    ax.tick_params(axis="x", rotation=30)
    fig.tight_layout()
    written.append(out / "efficiency.png")
    fig.savefig(written[-1], dpi=100)
    plt.close(fig)

    from matplotlib.colors import LogNorm

    shown = [(t["strategy"], maps[(t["strategy"], budget)]) for t in rows if (t["strategy"], budget) in maps]
    # The second-moment estimate is far less noisy than R repetitions; at 1 spp it is
    # undefined and the repetition estimate is shown instead.
    grey = [(n, np.mean(m if np.isfinite(m).all() else a, axis=-1)) for n, (a, m) in shown]
    positive = np.concatenate([g[g > 0].ravel() for _, g in grey] or [np.array([1.0])])
    positive = positive[np.isfinite(positive)]
    vmin, vmax = (np.percentile(positive, 1), positive.max()) if positive.size else (1e-6, 1.0)
    vmax = max(vmax, vmin * 10)
    fig, axes = plt.subplots(1, max(len(grey), 1), figsize=(3 * max(len(grey), 1) + 1, 3.4), squeeze=False)
    image = None
    for ax, (name, g) in zip(axes[0], grey):
        image = ax.imshow(np.clip(g, vmin, None), norm=LogNorm(vmin=vmin, vmax=vmax), cmap="inferno")
        ax.set_title(name, fontsize="small")
        ax.axis("off")
    if image is not None:
        fig.colorbar(image, ax=list(axes[0]), label="variance of the pixel mean (radiance^2)")
    fig.suptitle(f"{cfg.name}: per-pixel variance at {budget.label}")
    written.append(out / "variance_maps.png")
    fig.savefig(written[-1], dpi=100)
    plt.close(fig)

    sweep = rr_sweep(cfg)
    if sweep is not None:
        fig, ax = plt.subplots(figsize=(6, 4.5))
        for b in cfg.budgets:
            by_name = {t["strategy"]: t for t in table if t["budget_kind"] == b.kind and float(t["budget"]) == float(b.value)}
            pts = [(p, by_name[n]["efficiency"]) for p, n in sweep if n in by_name]
            if pts:
                line = ax.plot(*zip(*pts), marker="o", label=f"fixed p, budget {b.label}")[0]
            # The other strategies (other RR policies) as levels to compare with.
            if b == cfg.budgets[-1]:
                swept = {n for _, n in sweep}
                for i, (name, t) in enumerate(sorted((n, t) for n, t in by_name.items() if n not in swept)):
                    ax.axhline(t["efficiency"], ls=(0, (4, 2)), lw=1, color=f"C{(i + 1) % 10}", label=f"{name}, budget {b.label}")

        ax.set_xlabel("Russian-roulette survival probability rr_p")
        ax.set_ylabel("efficiency 1 / (relMSE x time)  (1/s)")
        ax.set_title(cfg.name)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        fig.tight_layout()
        written.append(out / "efficiency_vs_p.png")
        fig.savefig(written[-1], dpi=100)
        plt.close(fig)
    return written
