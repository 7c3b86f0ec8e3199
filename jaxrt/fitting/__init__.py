"""Fitting scene parameters to images: ``jaxrt fit CONFIG.yaml`` and :func:`fit`.

- :mod:`jaxrt.fitting.config`: the config format, validated before the first render.
- :mod:`jaxrt.fitting.objective`: coordinates, residuals, the forward-mode Jacobian.
- :mod:`jaxrt.fitting.solve`: the optimistix solvers, driven step by step.
- :mod:`jaxrt.fitting.report`: the results folder.
"""

from jaxrt.fitting.config import FitConfig, load_fit_config
from jaxrt.fitting.solve import FitResult, fit

__all__ = ["FitConfig", "FitResult", "fit", "load_fit_config"]
