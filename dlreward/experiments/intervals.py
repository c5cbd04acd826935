"""Interval estimates over a few seeds: the mean with a 95% percentile-bootstrap interval.

With the handful of seeds an RL study can afford, the spread of the mean is what a reader needs,
and min-max bands understate or overstate it at random. Following the recommendation of Agarwal
et al. ("Deep RL at the Edge of the Statistical Precipice", the basis of rliable), every number
over runs is the mean over seeds with a percentile bootstrap interval: the seeds are resampled
with replacement `RESAMPLES` times and the interval spans the 2.5th to 97.5th percentile of the
resampled means. For a single task rliable's stratified bootstrap is this one, so a few lines of
numpy do it; the generator is seeded, so a report is the same bytes every time.

With n seeds the bootstrap can only produce means of n values, and the lowest of them (every
draw the lowest seed) comes with probability 1/n^n: above the 2.5% tail for n = 2 (1/4) and
n = 3 (1/27), so for 2 or 3 seeds the "95% interval" is exactly the lowest to the highest seed,
a description of the seeds and not a 95% statement; the report says so beside it. Deciding
whether one agent beats another is `significance.py`'s (exact permutation tests over seeds).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RESAMPLES = 10_000
CURVE_RESAMPLES = 2_000  # per epoch of a curve: runs x epochs x resamples stays small
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Estimate:
    mean: float
    low: float  # the interval; equal to the mean for one run
    high: float
    runs: int


def bootstrap_mean(
    values, confidence: float = CONFIDENCE, resamples: int = RESAMPLES, seed: int = 0
) -> Estimate | None:
    """The mean of `values` (one per seed) and its percentile bootstrap interval; None for no
    values."""
    values = np.asarray([v for v in values if v is not None], dtype=np.float64)
    if values.size == 0:
        return None
    mean = float(values.mean())
    if values.size == 1:
        return Estimate(mean, mean, mean, 1)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, values.size, size=(resamples, values.size))].mean(axis=1)
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return Estimate(mean, float(low), float(high), int(values.size))


def bootstrap_curve(
    curves: np.ndarray,
    confidence: float = CONFIDENCE,
    resamples: int = CURVE_RESAMPLES,
    seed: int = 0,
) -> tuple:
    """(mean, low, high) per column of `curves` (runs x epochs): the interval of Fig. 4's
    band, resampling whole runs (a seed's curve stays together)."""
    curves = np.asarray(curves, dtype=np.float64)
    mean = curves.mean(axis=0)
    if len(curves) == 1:
        return mean, mean, mean
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(curves), size=(resamples, len(curves)))
    means = curves[picks].mean(axis=1)  # resamples x epochs
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(means, [tail, 100.0 - tail], axis=0)
    return mean, low, high
