"""Run an experiment: render every strategy x budget x repetition, write each result
as soon as it exists, and resume an interrupted run.

The results folder is the record of the run (layout in ``configs/README.md``).  Each
finished render adds its EXR image (with the per-pixel variance of its mean from the
per-sample second moments as an extra ``variance`` channel) and one row to
``measurements.json`` / ``measurements.csv``; the summary, variance maps and plots are
recomputed from those files at the end.  Running again on the same folder skips
every (strategy, budget, repetition) already recorded, so Ctrl-C loses at most the
render in progress.
"""

from __future__ import annotations

import csv
import datetime
import functools
import io
import json
import platform
import subprocess
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

import yaml

from jaxrt._version import __version__
from jaxrt.atomic_file import replace_file
from jaxrt.api import load_scene
from jaxrt.errors import JaxrtInputError
from jaxrt.experiment import metrics
from jaxrt.experiment.config import Budget, ExperimentConfig, image_name, load_config, technique_image_name
from jaxrt.experiment.plots import write_plots
from jaxrt.experiment.summary import summarize, write_summary
from jaxrt.image_io import read_exr, write_exr
from jaxrt.progressive import render

#: Columns of measurements.csv, one row per render.
MEASUREMENT_FIELDS = (
    "strategy", "budget_kind", "budget", "repetition", "seed", "spp", "render_seconds",
    "compile_seconds", "rays_traced", "rr_terminated", "path_vertices", "mse", "relmse", "mean_difference",
    "image",
)


def variance_name(strategy: str, budget: Budget) -> str:
    """Path of a (strategy, budget)'s variance map inside the results folder."""
    return f"images/variance_{strategy}_{budget.label}.exr"


#: Config keys that change only the summary, not a render: a folder resumes under
#: new values of them (and its config.yaml takes them).
SUMMARY_ONLY = ("description", "baseline", "target_relmse", "technique_images")  # (the last adds renders, changes none)


def write_measurements(out: Path, rows: list[dict]) -> None:
    """Write every measurement row so far to measurements.json and .csv (each replaced
    atomically, so an interrupted write never leaves a half file)."""
    replace_file(out / "measurements.json", json.dumps(rows, indent=1))
    table = io.StringIO(newline="")
    w = csv.DictWriter(table, fieldnames=MEASUREMENT_FIELDS)
    w.writeheader()
    w.writerows(rows)
    replace_file(out / "measurements.csv", table.getvalue())


def _git_commit() -> str | None:
    """HEAD of the git checkout holding jaxrt's source, if it is one."""
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
            capture_output=True, text=True, timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def _meta() -> dict:
    import jax


    return {
        "jaxrt_version": __version__,
        "git_commit": _git_commit(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "node": platform.node(),
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "jax": jax.__version__,
            "devices": [str(d) for d in jax.devices()],
        },
    }


def _prepare_folder(cfg: ExperimentConfig, out_dir) -> Path:
    if out_dir is None:
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
        out_dir = Path("results") / f"{cfg.name}-{stamp}"
    out = Path(out_dir)
    config_file = out / "config.yaml"
    if config_file.is_file():
        previous = yaml.safe_load(config_file.read_text(encoding="utf-8"))
        renders = lambda c: {k: v for k, v in (c or {}).items() if k not in SUMMARY_ONLY}  # noqa: E731
        if not isinstance(previous, dict) or renders(previous) != renders(cfg.resolved):
            raise JaxrtInputError(
                "the folder holds results of a different config; resume only with the same "
                "config and overrides, or choose another --out", file=str(out),
            )
        if previous != cfg.resolved:
            config_file.unlink()  # the same renders, summarised anew: the new keys are written below
    try:
        (out / "images").mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise JaxrtInputError(f"cannot create the results folder: {e.strerror or e}", file=str(out)) from None
    if not config_file.is_file():
        replace_file(config_file, yaml.safe_dump(cfg.resolved, sort_keys=False))
    if not (out / "meta.json").is_file():
        replace_file(out / "meta.json", json.dumps(_meta(), indent=1))
    return out


def _render(draw, scene, budget: Budget, seed: int):
    """One render at `budget` with `draw` (:func:`jaxrt.render` and the run's options);
    a time budget adds passes until its seconds are used (the pass in flight
    finishes, so it runs over by at most one pass)."""

    if budget.kind == "spp":
        result = draw(scene, int(budget.value), seed)
        if result.interrupted:
            raise KeyboardInterrupt
        return result
    # The budget runs on the render's own clock, so render_seconds >= budget (a clock
    # started before the call also counted the setup, and a fast pass could end the
    # render before render_seconds reached the budget).
    result = draw(scene, 1 << 30, seed, seconds=float(budget.value))
    if result.interrupted:
        raise KeyboardInterrupt  # a real Ctrl-C: keep what was finished, stop the run
    return result


def _read_rows(rows_file: Path) -> list[dict]:
    """The measurements of an earlier run, or an error saying the file is damaged."""
    try:
        rows = json.loads(rows_file.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise JaxrtInputError(
            f"the measurements of the run being resumed are damaged ({' '.join(str(e).split())}); delete this "
            "file to measure every render again, or give another --out", file=str(rows_file)) from None
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise JaxrtInputError("the measurements of the run being resumed are not a list of rows; delete this "
                              "file to measure every render again, or give another --out", file=str(rows_file))
    return rows


def run_experiment(
    config: str | Path | Mapping,
    overrides: Iterable = (),
    out_dir: str | Path | None = None,
    *,
    log: Callable[[str], None] | None = None,
    program_cache: bool = False,
) -> Path:
    """Run (or resume) an experiment and return its results folder.

    **Arguments:**

    - `config`: an experiment YAML file or mapping (format: ``configs/README.md``).
    - `overrides`: ``"key.path=value"`` strings (sweeps: ``"rr_p=0.1,0.5"``).
    - `out_dir`: the results folder; default ``results/<name>-<timestamp>`` under the
      current directory.  An existing folder of the same config is resumed.
    - `log`: called with a one-line message after each render (None: silent).
    - `program_cache`: keep the compiled passes on disk by jaxrt's own key, as
      ``jaxrt.render(..., program_cache=True)`` does (the command line sets it).

    **Raises:** :class:`JaxrtInputError` for a bad config, before anything renders.
    Ctrl-C stops after the current render; everything finished is kept.
    """

    say = log or (lambda _msg: None)
    draw = functools.partial(render, progress=False, program_cache=program_cache)
    cfg = load_config(config, overrides)
    scenes = {
        s.name: load_scene(cfg.scene, width=cfg.width, height=cfg.height, overrides=s.overrides())
        for s in cfg.strategies
    }
    spec = next(iter(scenes.values())).spec
    if "file" in cfg.reference:
        reference, _ = read_exr(cfg.reference["file"])
        if reference.shape[:2] != (spec.height, spec.width):
            raise JaxrtInputError(
                f"reference image is {reference.shape[1]}x{reference.shape[0]}, the film is "
                f"{spec.width}x{spec.height}", file=cfg.file or "<experiment config>", key="reference.file",
            )
    out = _prepare_folder(cfg, out_dir)

    ref_file = out / "reference.exr"
    if ref_file.is_file():
        reference, _ = read_exr(ref_file)
    elif "file" in cfg.reference:
        write_exr(ref_file, reference, {"source": cfg.reference["file"]})
    else:
        ref = cfg.reference
        result = draw(scenes[ref["strategy"]], ref["spp"], ref["seed"])
        if result.interrupted:
            raise KeyboardInterrupt
        reference = result.image
        write_exr(ref_file, reference, {**result.metadata(), "strategy": ref["strategy"]},
                  extra_channels={"variance": result.variance})
        say(f"reference: {ref['spp']} spp in {result.render_seconds:.2f} s")

    rows_file = out / "measurements.json"
    rows = _read_rows(rows_file) if rows_file.is_file() else []
    done = {(r["strategy"], r["budget_kind"], float(r["budget"]), int(r["repetition"])) for r in rows}
    warmed: set = set()
    # Repetition by repetition, the strategies side by side: the renders a paired
    # comparison divides are taken minutes apart at most, so a machine whose speed
    # drifts (a shared one does) moves every strategy's times alike.
    order = [(s, b, rep) for rep in range(cfg.repetitions) for b in cfg.budgets for s in cfg.strategies]
    for s, b, rep in order:
        if (s.name, b.kind, float(b.value), rep) in done:
            continue
        compile_seconds = 0.0
        if b.kind == "seconds" and s.name not in warmed:
            # Compile before the clock starts, so a time budget is all rendering.
            compile_seconds = draw(scenes[s.name], 1, 0).compile_seconds
        warmed.add(s.name)
        seed = cfg.seed + rep
        result = _render(draw, scenes[s.name], b, seed)
        name = image_name(s.name, b, rep)
        write_exr(out / name, result.image, {**result.metadata(), "strategy": s.name},
                  extra_channels={"variance": result.variance})
        row = {
            "strategy": s.name, "budget_kind": b.kind,
            "budget": int(b.value) if b.kind == "spp" else b.value,
            "repetition": rep, "seed": seed, "spp": result.spp,
            "render_seconds": result.render_seconds,
            "compile_seconds": result.compile_seconds + compile_seconds,
            "rays_traced": result.rays_traced, "rr_terminated": result.rr_terminated,
            "path_vertices": int(result.counters.get("vertices", 0)),
            "mse": metrics.mse(result.image, reference),
            "relmse": metrics.relmse(result.image, reference, cfg.eps),
            "mean_difference": metrics.mean_difference(result.image, reference),
            "image": name,
        }
        rows.append(row)
        write_measurements(out, rows)
        say(f"{s.name} {b.label} r{rep}: {result.spp} spp, relMSE {row['relmse']:.4g}, "
            f"{result.render_seconds:.3f} s")
    if not (out / "measurements.csv").is_file():
        write_measurements(out, rows)
    by_name = {s.name: s for s in cfg.strategies}
    for name in cfg.technique_images:
        for technique in ("nee", "bsdf"):
            file = out / technique_image_name(name, technique)
            if file.is_file():
                continue
            overrides = {**by_name[name].overrides(), "integrator.technique": technique}
            scene = load_scene(cfg.scene, width=cfg.width, height=cfg.height, overrides=overrides)
            result = draw(scene, int(cfg.budgets[-1].value), cfg.seed)
            if result.interrupted:
                raise KeyboardInterrupt
            write_exr(file, result.image, {**result.metadata(), "strategy": name, "technique": technique})
            say(f"{name}: the {technique} technique's weighted part at {cfg.budgets[-1].label} spp")


    table, maps = summarize(cfg, out, rows)
    for (strategy, budget), (across, moments) in maps.items():
        write_exr(out / variance_name(strategy, budget), across, {"strategy": strategy, "budget": budget.label},
                  extra_channels={"moments": moments})
    write_summary(cfg, out, table)
    write_plots(cfg, out, table, maps)
    say(f"results in {out}")
    return out
