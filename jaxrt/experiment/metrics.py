"""Error and variance metrics of rendered images: pure numpy functions.

Images are (H, W, 3) linear radiance arrays; a stack of repetitions is (R, H, W, 3).
Every error is measured against a reference image of the same shape.  The two
variance estimators below estimate the same quantity, the per-pixel variance of one
render's mean at a given spp, in independent ways; their agreement checks both the
renderer's second-moment bookkeeping and the independence of repetitions.
"""

from __future__ import annotations

import math

import numpy as np

# Two-sided 95% quantiles of Student's t distribution, by degrees of freedom (1-30);
# above 30 the normal quantile 1.96 is within 4%.
_T95 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)


def t95(dof: int) -> float:
    """Half-width factor of a two-sided 95% confidence interval for a mean estimated
    with `dof` degrees of freedom (Student's t; NaN for dof < 1)."""
    if dof < 1:
        return math.nan
    return _T95[dof - 1] if dof <= len(_T95) else 1.96


def mse(image: np.ndarray, reference: np.ndarray) -> float:
    """Mean over pixels and channels of (image - reference)^2, in radiance^2."""
    d = np.asarray(image, np.float64) - np.asarray(reference, np.float64)
    return float(np.mean(d * d))


def relmse(image: np.ndarray, reference: np.ndarray, eps: float) -> float:
    """Relative MSE: mean over pixels and channels of (x - ref)^2 / (ref^2 + eps).

    `eps` (radiance^2) keeps dark pixels from dominating; the value is dimensionless
    for radiances well above sqrt(eps)."""
    x = np.asarray(image, np.float64)
    ref = np.asarray(reference, np.float64)
    return float(np.mean((x - ref) ** 2 / (ref * ref + eps)))


def mean_difference(image: np.ndarray, reference: np.ndarray) -> float:
    """Mean over pixels and channels of (image - reference): the image's bias in its
    average radiance (plus the noise of one render)."""
    return float(np.mean(np.asarray(image, np.float64) - np.asarray(reference, np.float64)))


def mean_and_standard_error(values) -> tuple[float, float]:
    """Mean of per-repetition values and its standard error (sample std / sqrt(R));
    the error is NaN with a single repetition."""
    v = np.asarray(values, np.float64)
    if v.size < 2:
        return float(v.mean()), math.nan
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(v.size))


def confidence_interval95(values) -> tuple[float, float]:
    """(mean, half-width) of a 95% confidence interval for the mean of independent
    per-repetition values (Student's t with R - 1 degrees of freedom)."""
    mean, se = mean_and_standard_error(values)
    return mean, se * t95(np.asarray(values).size - 1)


def variance_across_repetitions(images: np.ndarray) -> np.ndarray:
    """Per-pixel unbiased sample variance (divides by R - 1) of R independent renders
    (R, H, W, 3): an estimate of the variance of one render's mean.  NaN for R < 2."""
    images = np.asarray(images, np.float64)
    if images.shape[0] < 2:
        return np.full(images.shape[1:], np.nan)
    return images.var(axis=0, ddof=1)


def variance_from_moments(mean: np.ndarray, second_moment: np.ndarray, spp: int) -> np.ndarray:
    """Per-pixel variance of a render's mean from its per-sample moments: the unbiased
    sample variance of the `spp` samples, (m2 - m1^2) * spp / (spp - 1), divided by
    spp.  NaN for spp < 2.  It is the estimator behind RenderResult.variance."""
    if spp < 2:
        return np.full(np.shape(mean), np.nan)
    m1 = np.asarray(mean, np.float64)
    m2 = np.asarray(second_moment, np.float64)
    return np.maximum(m2 - m1 * m1, 0.0) / (spp - 1)


def variance_ratio(across_repetitions: np.ndarray, from_moments: np.ndarray) -> float:
    """Ratio of the pixel averages of the two variance estimates (should be near 1).
    Averaging before dividing keeps the ratio stable with few repetitions."""
    a = float(np.nanmean(across_repetitions))
    b = float(np.nanmean(from_moments))
    return a / b if b > 0 else math.nan


def efficiency(relmse_value: float, seconds: float) -> float:
    """Estimator efficiency 1 / (relMSE x time), in 1/s: higher is better, and it is
    independent of the budget for an unbiased estimator whose error falls as 1/time."""
    denom = relmse_value * seconds
    return 1.0 / denom if denom > 0 else math.nan


def time_to_target(seconds, relmses, target: float) -> float | None:
    """Time (s) at which the error curve reaches `target` relMSE, interpolated linearly
    in log time against log relMSE between the two measured budgets that bracket it.
    The first crossing along increasing time counts.  None when the target lies outside
    the measured relMSE range (not reached, or already beaten at the smallest budget)."""
    order = np.argsort(np.asarray(seconds, np.float64))
    t = np.asarray(seconds, np.float64)[order]
    e = np.asarray(relmses, np.float64)[order]
    for i in range(len(t) - 1):
        lo, hi = sorted((e[i], e[i + 1]))
        if lo <= target <= hi and t[i] > 0 and t[i + 1] > 0 and lo > 0:
            if e[i] == e[i + 1]:
                return float(t[i])
            w = (math.log(target) - math.log(e[i])) / (math.log(e[i + 1]) - math.log(e[i]))
            return float(math.exp(math.log(t[i]) + w * (math.log(t[i + 1]) - math.log(t[i]))))
    if len(t) == 1 and e[0] == target:
        return float(t[0])
    return None


def convergence_slope(spp, relmse) -> tuple[float, float]:
    """Least-squares slope of log relMSE against log spp, and its standard error.

    An unbiased estimator's relMSE falls as 1/spp (slope -1) once the reference's
    own error is negligible; a slope flatter than -1 at high spp means bias or a
    noisy reference.  Needs at least three budgets for the standard error (NaN
    otherwise)."""
    x = np.log(np.asarray(spp, np.float64))
    y = np.log(np.asarray(relmse, np.float64))
    if x.size < 2:
        return math.nan, math.nan
    a = np.stack([x, np.ones_like(x)], axis=1)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    if x.size < 3:
        return float(coef[0]), math.nan
    resid = y - a @ coef
    s2 = float(resid @ resid) / (x.size - 2)
    se = math.sqrt(s2 / float(np.sum((x - x.mean()) ** 2)))
    return float(coef[0]), se


def time_to_target_extrapolated(seconds, relmses, target: float) -> float | None:
    """Where :func:`time_to_target` finds no bracket: the time an estimator whose
    relMSE falls as 1/time would need, from the nearest measured budget (the
    smallest if the target is already beaten there, else the largest).  Only a
    guide: it assumes the 1/time law, which heavy-tailed estimators have not reached
    (check the convergence slope)."""
    t = np.asarray(seconds, np.float64)
    e = np.asarray(relmses, np.float64)
    ok = (t > 0) & (e > 0) & np.isfinite(e)
    if not ok.any() or not target > 0:
        return None
    t, e = t[ok], e[ok]
    i = int(np.argmin(t)) if e[np.argmin(t)] <= target else int(np.argmax(t))
    return float(t[i] * e[i] / target)
