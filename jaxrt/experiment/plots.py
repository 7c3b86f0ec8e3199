"""Plots of an experiment's summary (matplotlib, Agg backend: files only, no display),
each written as PNG and as PDF (vector, for a paper).

- ``relmse_vs_spp``, ``relmse_vs_time``: log-log error curves, one line per strategy
  with a band of +- one standard error, and a dashed slope -1 line: the rate of any
  unbiased Monte Carlo estimator, so parallel curves differ only by a constant.
- ``efficiency``: 1 / (relMSE x time) per strategy at the largest budget, on a log
  scale (weak strategies stay readable) with standard-error bars.
- ``variance_maps``: per-pixel variance (second-moment estimate, mean of RGB) of each
  strategy at the largest budget, in a grid of at most four columns on one
  logarithmic colour scale.
- ``variance_ratio_maps``: per pixel, each strategy's variance over the baseline's at
  the largest budget, on a logarithmic scale centred on 1 (blue: lower than the
  baseline).
- ``efficiency_ratio_maps``: per pixel, each strategy's efficiency 1 / (variance x
  time) over the baseline's at the largest budget (log scale centred on 1; blue:
  more efficient than the baseline).
- ``images``: the reference and each strategy's first repetition at the largest
  budget at one exposure, with the crop where the strategies' variance is largest
  magnified below each.
- ``efficiency_vs_p``, ``efficiency_vs_mis_beta``, ``efficiency_vs_env_compensation``:
  efficiency (log scale, standard-error bars) against a swept numeric key, when two
  or more strategies differ in nothing but it; the other strategies as levels.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from jaxrt.experiment.config import ExperimentConfig, image_name, technique_image_name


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
        line = ax.plot(x[ok], y[ok], marker="o", label=s.name)[0]
        ax.fill_between(x[ok], np.maximum(y[ok] - e[ok], 1e-3 * y[ok]), y[ok] + e[ok], color=line.get_color(),
                        alpha=0.2, lw=0)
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
    _save(plt, fig, path)


def _save(plt, fig, path: Path) -> None:
    """`path` as PNG and the same figure beside it as PDF."""
    fig.savefig(path, dpi=150)
    fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)


def _grid(n: int, columns: int = 4) -> tuple[int, int]:
    cols = max(1, min(n, columns))
    return -(-max(n, 1) // cols), cols


def _largest_budget_rows(cfg, table):
    b = cfg.budgets[-1]
    return [t for t in table if t["budget_kind"] == b.kind and float(t["budget"]) == float(b.value)], b


#: Numeric strategy keys whose sweeps get an efficiency plot, with their axis labels,
#: and the value a strategy has when it leaves the key out (where the key applies).
SWEPT_KEYS = {
    "rr_p": "Russian-roulette survival probability rr_p",
    "mis_beta": "power-heuristic exponent mis_beta",
    "env_compensation": "MIS compensation env_compensation (x mean luminance)",
}
_DEFAULTS = {
    "rr_p": ("rr", "fixed", 0.5),
    "mis_beta": ("mis", "power", 2.0),
    "env_compensation": ("env_sampling", "compensated", 1.0),
}


def parameter_sweep(cfg: ExperimentConfig, key: str) -> list[tuple[float, str]] | None:
    """(value, strategy name) pairs of the largest group of two or more strategies
    that differ only in the numeric strategy key `key` (a sweep, e.g. from
    ``strategies[1].rr_p=0.1,0.3,...``); a strategy that leaves `key` out has its
    default where the key applies (``mis_beta`` 2 under ``mis: power``).  None
    without one."""
    mode_key, mode, default = _DEFAULTS[key]
    groups: dict = {}
    for s in cfg.strategies:
        value = s.integrator.get(key)
        if value is None and s.integrator.get(mode_key) == mode:
            value = default
        if value is None:
            continue
        rest = tuple(sorted((k, str(v)) for k, v in s.integrator.items() if k != key))
        groups.setdefault(rest, []).append((float(value), s.name))
    sweeps = [sorted(g) for g in groups.values() if len({p for p, _ in g}) == len(g) >= 2]
    return max(sweeps, key=len) if sweeps else None


def rr_sweep(cfg: ExperimentConfig) -> list[tuple[float, str]] | None:
    """:func:`parameter_sweep` of ``rr_p``."""
    return parameter_sweep(cfg, "rr_p")


def write_plots(cfg: ExperimentConfig, out: Path, table: list[dict], maps: dict) -> list[Path]:
    """Write every plot that applies into `out`; returns their paths."""
    plt = _pyplot()
    written = [out / "relmse_vs_spp.png", out / "relmse_vs_time.png"]
    _error_plot(plt, cfg, table, "spp", "samples per pixel", written[0])
    _error_plot(plt, cfg, table, "render_seconds", "render time (s)", written[1])

    rows, budget = _largest_budget_rows(cfg, table)
    fig, ax = plt.subplots(figsize=(max(4, 0.9 * len(rows) + 2), 3.6))
    eff = np.array([t["efficiency"] for t in rows], float)
    err = np.array([t.get("efficiency_se", math.nan) for t in rows], float)
    err = np.where(np.isfinite(err), np.minimum(err, 0.999 * eff), 0.0)
    ax.bar([t["strategy"] for t in rows], eff, yerr=err, capsize=3, color="tab:blue")
    if np.any(eff > 0):
        ax.set_yscale("log")
    ax.set_ylabel("efficiency 1 / (relMSE x time)  (1/s)")
    ax.set_title(f"{cfg.name}: budget {budget.label}")
    ax.tick_params(axis="x", rotation=30)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    written.append(out / "efficiency.png")
    _save(plt, fig, written[-1])

    from matplotlib.colors import LogNorm

    shown = [(t["strategy"], maps[(t["strategy"], budget)]) for t in rows if (t["strategy"], budget) in maps]
    # The second-moment estimate is far less noisy than R repetitions; at 1 spp it is
    # undefined and the repetition estimate is shown instead.
    grey = [(n, np.mean(m if np.isfinite(m).all() else a, axis=-1)) for n, (a, m) in shown]
    positive = np.concatenate([g[g > 0].ravel() for _, g in grey] or [np.array([1.0])])
    positive = positive[np.isfinite(positive)]
    vmin, vmax = (np.percentile(positive, 1), positive.max()) if positive.size else (1e-6, 1.0)
    vmax = max(vmax, vmin * 10)
    written.append(out / "variance_maps.png")
    _map_grid(plt, grey, LogNorm(vmin=vmin, vmax=vmax), "inferno", "variance of the pixel mean (radiance^2)",
              f"{cfg.name}: per-pixel variance at {budget.label}", written[-1], floor=vmin)

    base = dict(grey).get(cfg.baseline)
    if base is not None and len(grey) > 1:
        ratios = {}
        for name, g in grey:
            if name != cfg.baseline:
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratios[name] = np.where((base > 0) & (g > 0), g / base, np.nan)
        label = lambda name: f"{name} / {cfg.baseline}"  # noqa: E731
        written.append(out / "variance_ratio_maps.png")
        _ratio_grid(plt, [(label(n), r) for n, r in ratios.items()], "coolwarm", "variance ratio to the baseline",
                    f"{cfg.name}: variance against {cfg.baseline} at {budget.label}", written[-1])
        # Per pixel, efficiency against the baseline: (var_b t_b) / (var_s t_s), the
        # variance ratio's inverse scaled by the render-time ratio (blue: better).
        seconds = {t["strategy"]: t["render_seconds"] for t in rows}
        t_base = seconds.get(cfg.baseline, math.nan)
        efficiency = [(label(n), t_base / seconds[n] / r) for n, r in ratios.items() if seconds.get(n, 0) > 0]
        if efficiency and math.isfinite(t_base):
            written.append(out / "efficiency_ratio_maps.png")
            _ratio_grid(plt, efficiency, "coolwarm_r", "efficiency ratio to the baseline, 1 / (variance x time)",
                        f"{cfg.name}: per-pixel efficiency against {cfg.baseline} at {budget.label}", written[-1])

    grid = write_image_grid(plt, cfg, out, table, maps)
    if grid is not None:
        written.append(grid)
    techniques = write_technique_images(plt, cfg, out)
    if techniques is not None:
        written.append(techniques)

    for key, label in SWEPT_KEYS.items():
        sweep = parameter_sweep(cfg, key)
        if sweep is None:
            continue
        fig, ax = plt.subplots(figsize=(6, 4.5))
        swept = {n for _, n in sweep}
        for b in cfg.budgets:
            by_name = {t["strategy"]: t for t in table if t["budget_kind"] == b.kind and float(t["budget"]) == float(b.value)}
            pts = [(p, by_name[n]["efficiency"], by_name[n].get("efficiency_se", math.nan)) for p, n in sweep if n in by_name]
            if pts:
                x, y, e = (np.array(v, float) for v in zip(*pts))
                e = np.where(np.isfinite(e), np.minimum(e, 0.999 * y), 0.0)
                ax.errorbar(x, y, yerr=e, marker="o", capsize=3, label=f"{key} swept, budget {b.label}")
            # The other strategies (other policies) as levels to compare with.
            if b == cfg.budgets[-1]:
                for i, (name, t) in enumerate(sorted((n, t) for n, t in by_name.items() if n not in swept)):
                    ax.axhline(t["efficiency"], ls=(0, (4, 2)), lw=1, color=f"C{(i + 1) % 10}", label=f"{name}, budget {b.label}")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("efficiency 1 / (relMSE x time)  (1/s)")
        ax.set_title(cfg.name)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
        fig.tight_layout()
        # rr_p keeps its historical file name.
        written.append(out / ("efficiency_vs_p.png" if key == "rr_p" else f"efficiency_vs_{key}.png"))
        _save(plt, fig, written[-1])
    return written


def crop_window(relative_variance: np.ndarray, fraction: float = 0.25) -> tuple[int, int, int, int]:
    """``(y0, y1, x0, x1)``: the window of `fraction` of the film's height and width
    whose mean relative variance (an (H, W) map) is largest, where estimators
    differ most (a summed-area table; ties go to the first)."""
    h, w = relative_variance.shape
    ch, cw = max(1, round(h * fraction)), max(1, round(w * fraction))
    v = np.nan_to_num(np.asarray(relative_variance, np.float64), nan=0.0, posinf=0.0)
    table = np.pad(v, ((1, 0), (1, 0))).cumsum(0).cumsum(1)
    sums = table[ch:, cw:] - table[:-ch, cw:] - table[ch:, :-cw] + table[:-ch, :-cw]
    y0, x0 = np.unravel_index(int(np.argmax(sums)), sums.shape)
    return int(y0), int(y0 + ch), int(x0), int(x0 + cw)


def _exposure(reference: np.ndarray):
    """The display of linear images at one exposure for all: the reference's 99th
    percentile maps to white (a small light seen directly stays above it, the lit
    scene keeps its tones), then sRGB."""
    from jaxrt.image_io.transfer import encode_srgb

    white = max(float(np.percentile(reference, 99)), 1e-12)
    return lambda img: np.clip(encode_srgb(np.clip(img / white, 0.0, 1.0)), 0.0, 1.0)


def write_image_grid(plt, cfg: ExperimentConfig, out: Path, table: list[dict], maps: dict) -> Path | None:
    """``images``: the reference and each strategy's first repetition at the largest
    budget, sRGB at one exposure, and below each the same crop magnified: the
    window where the strategies' summed relative variance is largest."""
    from jaxrt.image_io import read_exr

    rows, budget = _largest_budget_rows(cfg, table)
    reference_file = out / "reference.exr"
    if not rows or not reference_file.is_file():
        return None
    reference = read_exr(reference_file)[0].astype(np.float64)
    panels = [("reference", reference)]
    for t in rows:
        f = out / image_name(t["strategy"], budget, 0)
        if f.is_file():
            panels.append((t["strategy"], read_exr(f)[0].astype(np.float64)))
    denominator = np.mean(reference, axis=-1) ** 2 + cfg.eps
    spread = sum(np.mean(m, axis=-1) / denominator for (n, b), (_, m) in maps.items() if b == budget)
    y0, y1, x0, x1 = crop_window(spread if np.ndim(spread) == 2 else np.zeros(reference.shape[:2]))
    show = _exposure(reference)
    n = len(panels)
    h, w = reference.shape[:2]
    size = 2.4
    fig, axes = plt.subplots(2, n, figsize=(size * n, size * (h / w + (y1 - y0) / (x1 - x0)) + 0.6), squeeze=False,
                             layout="constrained")
    for i, (name, img) in enumerate(panels):
        top, bottom = axes[0, i], axes[1, i]
        top.imshow(show(img), interpolation="nearest")
        top.add_patch(plt.Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0, y1 - y0, fill=False, ec="yellow", lw=1))
        top.set_title(name, fontsize="small")
        bottom.imshow(show(img[y0:y1, x0:x1]), interpolation="nearest")
        for ax in (top, bottom):
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"{cfg.name}: repetition 0 at {budget.label}, crop where the variance is largest", fontsize="medium")
    path = out / "images.png"
    _save(plt, fig, path)
    return path


def _ratio_grid(plt, panels, cmap: str, label: str, title: str, path: Path) -> None:
    """Ratio maps on one logarithmic scale centred on 1, spanning the 99th percentile
    of their |log10| (at least 0.1)."""
    from matplotlib.colors import LogNorm

    finite = np.concatenate([r[np.isfinite(r) & (r > 0)].ravel() for _, r in panels] or [np.array([1.0])])
    span = max(float(np.percentile(np.abs(np.log10(finite)), 99)) if finite.size else 1.0, 0.1)
    _map_grid(plt, panels, LogNorm(vmin=10**-span, vmax=10**span), cmap, label, title, path)


def _map_grid(plt, panels, norm, cmap: str, label: str, title: str, path: Path, floor: float | None = None) -> None:
    """Images in a compact grid of at most four columns sharing one colour scale."""
    rows, cols = _grid(len(panels))
    h, w = panels[0][1].shape if panels else (1, 1)
    size = 2.6
    fig, axes = plt.subplots(rows, cols, figsize=(size * cols + 1.2, size * rows * h / w + 0.6), squeeze=False,
                             layout="constrained")
    image = None
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (name, g) in zip(axes.ravel(), panels):
        image = ax.imshow(g if floor is None else np.clip(g, floor, None), norm=norm, cmap=cmap, interpolation="nearest")
        ax.set_title(name, fontsize="small")
    if image is not None:
        # A wide film makes a short bar: wrap its label to the bar's height.
        height = size * rows * h / w + 0.6
        wrapped = textwrap.fill(label, max(16, int(height * 9)))
        fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.9).set_label(wrapped, fontsize="small")
    fig.suptitle(title, fontsize="medium")
    _save(plt, fig, path)


def write_technique_images(plt, cfg: ExperimentConfig, out: Path) -> Path | None:
    """``technique_images``: Veach's figure, each strategy of ``technique_images``
    split into the MIS-weighted contributions of light sampling and of BSDF
    sampling (emitters seen directly are in neither), at one exposure (the
    reference's 99th percentile is white)."""
    from jaxrt.image_io import read_exr

    files = [(n, [out / technique_image_name(n, t) for t in ("nee", "bsdf")]) for n in cfg.technique_images]
    files = [(n, f) for n, f in files if all(x.is_file() for x in f)]
    reference_file = out / "reference.exr"
    if not files or not reference_file.is_file():
        return None
    show = _exposure(read_exr(reference_file)[0])
    first = read_exr(files[0][1][0])[0]
    h, w = first.shape[:2]
    size = 2.8
    fig, axes = plt.subplots(len(files), 2, figsize=(2 * size, len(files) * size * h / w + 0.7), squeeze=False,
                             layout="constrained")
    for row, (name, (nee, bsdf)) in enumerate(files):
        for col, (label, f) in enumerate((("light sampling", nee), ("BSDF sampling", bsdf))):
            ax = axes[row, col]
            ax.imshow(show(read_exr(f)[0]), interpolation="nearest")
            ax.set_title(f"{name}: {label}", fontsize="small")
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"{cfg.name}: each technique's weighted contribution at {cfg.budgets[-1].label} spp", fontsize="medium")
    path = out / "technique_images.png"
    _save(plt, fig, path)
    return path
