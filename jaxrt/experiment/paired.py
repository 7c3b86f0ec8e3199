"""Paired comparisons of strategies against a baseline: ratios with 95% confidence
intervals from repetitions that share their random numbers.

Every strategy's repetition r renders with the same seed (common random numbers), so
the errors of two strategies in one repetition are correlated: much of what one
repetition gets wrong (a firefly path, a lucky pixel) the other gets wrong too.  An
interval built from the *paired* per-repetition values keeps that covariance and is
far tighter than one that treats the two strategies' repetitions as independent.

A ratio here is a ratio of products of means, ``prod mean(a_i) / prod mean(b_j)``
(error, variance or efficiency), with its interval from the delta method on the log
scale: the per-repetition vectors' sample covariance, Student's t with R - 1 degrees
of freedom.  The log scale keeps the interval positive and symmetric in ratio terms
(a 2x gain and a 2x loss are equally far from 1).  With few repetitions the interval
is wide; that is the honest answer.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from jaxrt.experiment.metrics import t95

#: Verdicts of :func:`verdict`.
BETTER, WORSE, UNDECIDED = "better", "worse", "not distinguishable"


def ratio_interval(numerators: Sequence, denominators: Sequence) -> tuple[float, float, float]:
    """``(ratio, low, high)``: ratio = prod_i mean(numerators[i]) / prod_j mean(denominators[j])
    with its 95% confidence interval.

    Each argument is a list of per-repetition arrays of equal length R, paired by
    repetition (entry r of every array comes from repetition r).  The interval is the
    delta method on log(ratio), whose gradient is 1/mean for a numerator and -1/mean
    for a denominator, with the R x R sample covariance of the arrays; it needs R >= 2
    (NaN bounds otherwise).  Any mean <= 0 or non-finite gives NaN throughout: a ratio
    of a non-positive error is not defined (e.g. relMSE after removing the reference's
    noise, where that noise dominates)."""
    rows = [np.asarray(a, np.float64) for a in (*numerators, *denominators)]
    sign = np.array([1.0] * len(numerators) + [-1.0] * len(denominators))
    if not rows or len({r.size for r in rows}) != 1 or rows[0].size < 1:
        raise ValueError("expected non-empty per-repetition arrays of one length")
    means = np.array([r.mean() for r in rows])
    if not (np.all(np.isfinite(means)) and np.all(means > 0)):
        return math.nan, math.nan, math.nan
    log_ratio = float(np.sum(sign * np.log(means)))
    n = rows[0].size
    if n < 2:
        return math.exp(log_ratio), math.nan, math.nan
    grad = sign / means
    cov = np.atleast_2d(np.cov(np.stack(rows), ddof=1))
    var = float(grad @ cov @ grad) / n
    half = t95(n - 1) * math.sqrt(max(var, 0.0))
    return math.exp(log_ratio), math.exp(log_ratio - half), math.exp(log_ratio + half)


def difference_interval(values, baseline) -> tuple[float, float]:
    """``(mean difference, 95% half-width)`` of paired per-repetition values: the
    mean of ``values[r] - baseline[r]`` and Student's t half-width (NaN for R < 2)."""
    d = np.asarray(values, np.float64) - np.asarray(baseline, np.float64)
    if d.size < 2:
        return float(d.mean()), math.nan
    return float(d.mean()), t95(d.size - 1) * float(d.std(ddof=1)) / math.sqrt(d.size)


def verdict(low: float, high: float, higher_is_better: bool) -> str:
    """Plain reading of a ratio's 95% interval against 1: ``better``, ``worse`` or
    ``not distinguishable`` (the interval covers 1, or is undefined)."""
    if not (math.isfinite(low) and math.isfinite(high)) or low <= 1.0 <= high:
        return UNDECIDED
    above = low > 1.0
    return BETTER if above == higher_is_better else WORSE
