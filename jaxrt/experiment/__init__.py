"""Config-driven estimator experiments: render a scene under several strategies (MIS
heuristics, Russian-roulette policies, light and environment sampling), at several
budgets and repetitions, and measure error, variance, bias, time and efficiency.

    from jaxrt.experiment import run_experiment
    folder = run_experiment("configs/tiny.yaml", overrides=["rr_p=0.3,0.7"])

Modules: :mod:`~jaxrt.experiment.config` (format, overrides, sweeps, validation),
:mod:`~jaxrt.experiment.metrics` (numpy error and variance estimators),
:mod:`~jaxrt.experiment.runner` (rendering, results folder, resume),
:mod:`~jaxrt.experiment.summary` (tables), :mod:`~jaxrt.experiment.plots`.
The config format and the results folder are documented in ``configs/README.md``.
"""

from jaxrt.experiment.config import ExperimentConfig, load_config
from jaxrt.experiment.runner import run_experiment

__all__ = ["run_experiment", "load_config", "ExperimentConfig"]
