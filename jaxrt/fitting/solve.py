"""Fit scene parameters to a target image with an optimistix solver, step by step.

The solver's ``init`` and ``step`` (with ``terminate``) are each compiled once
(:mod:`jaxrt.fitting.programs`) and driven from Python, so every step is recorded (loss, parameters, gradient norm, spp, seconds),
the results folder is written as the fit goes, a progress bar runs, and Ctrl-C
stops after the current step with the best parameters so far.

Least-squares solvers (Gauss-Newton, Levenberg-Marquardt, dogleg) see a deterministic
objective: fixed keys for the whole solve (:mod:`jaxrt.fitting.objective` says when
the value and the Jacobian take two).  When one converges at ``spp`` samples per
pixel, the sample count is multiplied by four (up to ``spp_max``) and the solve goes
on from where it stopped, on the same program (the count is an argument).  BFGS keeps
its keys too, and climbs the same schedule when ``spp_max`` is set above ``spp``.  Adam (``optimistix.OptaxMinimiser`` over optax) draws new, independent
keys for the value and the gradient at every step and runs ``max_steps`` steps.
"""

from __future__ import annotations

import dataclasses
import signal
import threading
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optax
import optimistix as optx

from jaxrt.fitting.config import LEAST_SQUARES_SOLVERS, FitConfig, load_fit_config
from jaxrt.fitting.objective import Objective
from jaxrt.fitting.programs import SolverPrograms
from jaxrt.sampling.rng import base_key
from jaxrt.xla.compile_cache import enable_compile_cache

__all__ = ["FitResult", "fit", "run_fit"]


@dataclasses.dataclass
class FitResult:
    """The outcome of a fit.

    - `parameters`: name -> final value (numpy, natural units); `loss`: its loss.
    - `best_parameters`, `best_loss`: the lowest loss at the last spp for
      Gauss-Newton and BFGS; the last accepted point for Levenberg-Marquardt and
      dogleg (they accept only steps that lower the loss); Adam's last iterate.
    - `history`: one dict per step: ``step``, ``loss``, ``gradient_norm`` (of the loss
      in the solver's coordinates), ``spp``, ``seconds`` (since the start),
      ``parameters`` (name -> list; those of more than ``HISTORY_MAX_SCALARS``
      scalars, such as texels, only in `parameters`).
    - `steps`, `seconds` (wall time from the solver's init on, compilation
      included; loading the problem is not), `first_step_seconds` (the init and the
      first step, which trace and compile the programs), `converged`, `interrupted`.
    - `out`: the results folder, if one was written.
    """

    parameters: dict[str, np.ndarray]
    loss: float
    best_parameters: dict[str, np.ndarray]
    best_loss: float
    history: list[dict]
    steps: int
    seconds: float
    first_step_seconds: float
    converged: bool
    interrupted: bool
    out: Path | None = None


class _RecordNormState(NamedTuple):
    norm: jax.Array


#: A parameter of more scalars (an environment map's texels) is left out of the
#: per-step history, which is rewritten after every step; fit.json's `parameters`
#: holds its final value.
HISTORY_MAX_SCALARS = 12


def _record_gradient_norm() -> optax.GradientTransformation:
    """An optax stage that passes updates through and keeps their global norm in its
    state, so the driver can log the gradient norm of a first-order solver."""
    return optax.GradientTransformation(
        lambda params: _RecordNormState(jnp.zeros((), jnp.float32)),
        lambda updates, state, params=None: (updates, _RecordNormState(optax.tree.norm(updates))),
    )


def _solver(cfg: FitConfig):
    rtol, atol = cfg.rtol, cfg.atol
    if cfg.solver == "levenberg-marquardt":
        return optx.LevenbergMarquardt(rtol=rtol, atol=atol)
    if cfg.solver == "gauss-newton":
        # The SVD's minimum-norm step: a direction's length, or an intensity against a
        # reflectance it scales, leaves the Jacobian rank-deficient, and QR would step
        # arbitrarily far along the null space.
        return optx.GaussNewton(rtol=rtol, atol=atol, linear_solver=lx.AutoLinearSolver(well_posed=False))
    if cfg.solver == "dogleg":
        return optx.Dogleg(rtol=rtol, atol=atol)
    if cfg.solver == "bfgs":
        return optx.BFGS(rtol=rtol, atol=atol)
    # Adam's steps never settle under fresh noise: it runs max_steps (no Cauchy stop).
    return optx.OptaxMinimiser(optax.chain(_record_gradient_norm(), optax.adam(cfg.learning_rate)), rtol=0.0, atol=0.0)


#: An intermediate stage of the spp schedule ends once the solver's next step is below
#: this fraction of the estimate's standard error at that spp, in every coordinate
#: (``stage_exit: noise``): the next stage, at 4x the samples, moves the fixed point
#: by about that error anyway, so iterating further is wasted.
SETTLE_FRACTION = 0.25


def _diagnostics(y, state, least_squares: bool):
    """(loss at the accepted point, gradient norm, settled) from a solver state.

    `settled`, for the least-squares solvers: every coordinate of the next step
    (``state.y_eval - y``) is within SETTLE_FRACTION of its standard error,
    ``sigma^2 (J^T J)^+`` with ``sigma^2 = |r|^2 / (m - n)``; that counts the target's
    noise and any mismatch of the model as noise too, which only ends a stage
    sooner."""
    if least_squares:
        r = state.f_info.residual
        jac = state.f_info.jac.as_matrix()
        m, n = jac.shape
        sigma2 = jnp.sum(r * r) / max(m - n, 1)
        sd = jnp.sqrt(jnp.clip(jnp.diag(jnp.linalg.pinv(jac.T @ jac)), 0.0) * sigma2)
        settled = jnp.all(jnp.abs(state.y_eval - y) <= SETTLE_FRACTION * sd)
        return jnp.sum(r * r), jnp.linalg.norm(2.0 * jac.T @ r), settled
    if hasattr(state, "opt_state"):  # OptaxMinimiser: the loss before its update
        return state.f, state.opt_state[0].norm, jnp.array(False)
    return state.f_info.f, jnp.linalg.norm(state.f_info.grad), jnp.array(False)


def run_fit(cfg: FitConfig, *, progress: bool = True, on_step=None, objective: Objective | None = None,
            program_cache: bool = False) -> FitResult:
    """Fit `cfg` (a loaded :class:`~jaxrt.fitting.config.FitConfig`).  `on_step(result)`
    is called after every step with the result so far (the results folder is
    written through it).  Ctrl-C ends the fit after the current step.  With
    `program_cache` the solver's programs are filed on disk, and a later process
    fitting the same problem skips their trace (:mod:`jaxrt.fitting.programs`)."""
    from tqdm import tqdm

    enable_compile_cache()  # as the command line does; JAXRT_CACHE_DIR= turns it off
    obj = objective or Objective(cfg)
    coords = obj.coords
    least_squares = cfg.solver in LEAST_SQUARES_SOLVERS
    solver = _solver(cfg)
    scene = cfg.scene.scene
    key = base_key(cfg.seed)

    def args_at(step: int, spp: int):
        if cfg.solver == "adam":
            return obj.args(scene, jax.random.fold_in(key, 2 * step), jax.random.fold_in(key, 2 * step + 1), spp)
        return obj.args(scene, key, jax.random.fold_in(key, 1) if obj.decorrelated else key, spp)

    if least_squares:
        def fn(z, a):
            return obj.residual(z, a), None
    else:
        def fn(z, a):
            return obj.loss(z, a), None

    # On the host (numpy), as every later iterate: see below.
    z = coords.from_values({f.parameter.name: f.init for f in cfg.parameters})
    spp = cfg.spp
    args = args_at(0, spp)
    # The residual's (or loss's) shape, without tracing the render once more.
    m = cfg.target.size
    f_struct = jax.ShapeDtypeStruct((m,) if least_squares else (), jnp.float32)
    options: dict[str, Any] = {"jac": "fwd"} if least_squares else {}
    programs = SolverPrograms(cfg, obj, solver, fn, options, f_struct,
                              lambda y, st: _diagnostics(y, st, least_squares), program_cache=program_cache)
    # The clock starts before the solver's init, whose trace and compile are part of
    # the wait (several seconds: Gauss-Newton's init traces the linearised residual).
    start = time.perf_counter()
    # The iterate and the state's arrays go through the host (a few hundred kB), so
    # every call of the step sees inputs placed alike (the render inside is sharded
    # over the host devices, and its outputs come back placed on their mesh).
    dynamic = programs.init(z, args)

    def values(zz) -> dict[str, np.ndarray]:
        return {n: np.asarray(v, np.float64) for n, v in coords.to_values(jnp.asarray(zz)).items()}

    history: list[dict] = []
    best = (np.inf, values(z))
    converged = interrupted = False
    first_step_seconds = 0.0
    bar = tqdm(total=cfg.max_steps, desc="fit", unit="step", disable=not progress, leave=False)
    # Ctrl-C sets a flag that ends the loop after the step in flight is recorded (a
    # KeyboardInterrupt raised inside the step would lose it).
    stop = []
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    try:
        for step in range(cfg.max_steps):
            if cfg.solver == "adam":
                args = args_at(step, spp)
            z_before = z
            z, dynamic, loss, grad_norm, done, settled = programs.step(z, args, dynamic)
            loss, grad_norm = float(loss), float(grad_norm)
            if step == 0:
                first_step_seconds = time.perf_counter() - start  # the solver's init included
            # Adam's state holds the loss before its update; the others' at the new point.
            at = z_before if cfg.solver == "adam" else z
            current = values(at)
            if cfg.solver in ("levenberg-marquardt", "dogleg", "adam"):
                # Trust regions accept only improving steps; Adam's losses are single
                # noisy draws, so its newest iterate stands rather than the luckiest.
                best = (loss, current)
            elif np.isfinite(loss) and loss < best[0]:
                best = (loss, current)
            history.append({
                "step": step + 1, "loss": loss, "gradient_norm": grad_norm, "spp": spp,
                "seconds": time.perf_counter() - start,
                "parameters": {n: v.tolist() for n, v in current.items() if v.size <= HISTORY_MAX_SCALARS},
            })
            bar.update(1)
            bar.set_postfix(loss=f"{loss:.4g}", spp=spp)
            result = _result(values(z), loss, best, history, start, first_step_seconds, converged, interrupted)
            if on_step is not None:
                on_step(result)
            if stop:
                interrupted = True
                break
            if bool(done) or (spp < cfg.spp_max and cfg.stage_exit == "noise" and bool(settled)):
                if spp >= cfg.spp_max:
                    converged = True
                    break
                spp = min(4 * spp, cfg.spp_max)
                best = (np.inf, best[1])  # losses at a new spp are not comparable with the old
                args = args_at(step + 1, spp)
                dynamic = programs.init(z, args)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    final_loss = history[-1]["loss"] if history else float("nan")
    # Adam's last loss was measured before its last update: report that point.
    final = best[1] if cfg.solver == "adam" and history else values(z)
    return _result(final, final_loss, best, history, start, first_step_seconds, converged, interrupted)


def _result(params, loss, best, history, start, first_step_seconds, converged, interrupted) -> FitResult:
    return FitResult(
        parameters=params, loss=loss, best_parameters=best[1], best_loss=float(best[0]), history=list(history),
        steps=len(history), seconds=time.perf_counter() - start, first_step_seconds=first_step_seconds,
        converged=converged, interrupted=interrupted,
    )


def fit(
    source: str | Path | Mapping | FitConfig,
    overrides: Iterable = (),
    out: str | Path | None = None,
    *,
    progress: bool = True,
    write: bool = True,
    program_cache: bool = False,
) -> FitResult:
    """Fit a scene's parameters to a target image: ``jaxrt fit`` from Python.

    **Arguments:** `source`: a fit config file, a mapping of the same keys, or a
    loaded :class:`~jaxrt.fitting.config.FitConfig`; `overrides`: ``key=value`` strings;
    `out`: the results folder (default ``results/fit-NAME-<time>/``); `progress`: a
    progress bar on stderr; `write`: write the results folder; `program_cache`: file
    the solver's compiled programs on disk, as ``jaxrt fit`` does, so that a later
    process fitting the same problem does not trace them (a function replaced at run
    time is not seen, hence off by default).

    **Returns:** a :class:`FitResult`.  Bad input raises
    :class:`~jaxrt.errors.JaxrtInputError` naming the file and key.
    """
    from jaxrt.fitting.report import Report

    cfg = source if isinstance(source, FitConfig) else load_fit_config(source, overrides)
    obj = Objective(cfg)
    report = Report(cfg, obj, out) if write else None
    result = run_fit(cfg, progress=progress, objective=obj, on_step=report.write_history if report else None,
                     program_cache=program_cache)
    if report is not None:
        report.finish(result, program_cache=program_cache)
        result.out = report.out
    return result
