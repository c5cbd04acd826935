"""Tests over seeds, and the rule that turns them into a verdict (fixed before reading results).

A finding of the paper compares agents through one number per training run (a seed): the final
policy's accumulated reward (2), its epochs until convergence, ... For two agents with n and m
seeds this module gives

- `permutation_p_value`: the exact one-sided permutation test of the difference of the means.
  Under the null hypothesis (the agent does not matter) every split of the n + m values into
  groups of n and m is equally likely; the p-value is the fraction of the C(n+m, n) splits,
  all enumerated, whose difference of means is at least as extreme as the observed one, in the
  direction asked. It is a `Fraction`, so "p < 0.05" is decided without rounding.
- `smallest_p_value(n, m)` = 1 / C(n+m, n), the smallest p any data can give: **with 3 seeds
  against 3 it is 1/20 = 0.05, so no 3-seed comparison can reach p < 0.05**, whatever the runs
  show. 5 against 5 seeds can (1/252).
- `bootstrap_difference`: the percentile-bootstrap interval of the difference of means, the
  seeds of each agent resampled with replacement within that agent (rliable's stratified
  bootstrap for one task is this; a few lines of numpy). It describes the spread, the
  permutation test decides. With 3 seeds the 95% interval of *one* agent's mean is exactly its
  lowest and highest seed (each extreme is drawn three times in a row with probability
  1/27 = 3.7% > 2.5%), not a 95% statement about anything.

`comparison_verdict` is the rule of `findings.py`, stated here before any number is read:

- **reproduced**: every comparison the finding makes passes the test in the paper's direction at
  p < `ALPHA` (0.05). A finding that needs several comparisons ("the baseline earns the most":
  against each of the other four) is an intersection of them, so each must pass at 0.05; no
  correction for multiplicity is needed (an intersection-union test), and its p-value is the
  largest of the four.
- **contradicted**: some comparison passes the test the other way (p < 0.05 against the paper).
- **consistent, not established**: neither, but every difference of means lies in the paper's
  direction.
- **not seen**: otherwise (some mean difference is zero or against the paper).

An absolute claim ("LCR(2) and PBRS(2) do not violate the monitor") has no comparison:
`zero_verdict` calls it reproduced when every run of every agent it names has the value 0, and
contradicted when any run does not.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from itertools import combinations
from math import comb

import numpy as np

ALPHA = Fraction(1, 20)
CONFIDENCE = 0.95
RESAMPLES = 10_000

REPRODUCED = "reproduced"
CONTRADICTED = "contradicted"
CONSISTENT = "consistent, not established"
NOT_SEEN = "not seen"
DIRECTIONS = ("greater", "less")


def _values(values) -> np.ndarray:
    array = np.asarray(list(values), dtype=np.float64)
    if array.size == 0:
        raise ValueError("a group of seeds is empty")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"values must be finite (censor missing ones first): {array.tolist()}")
    return array


def smallest_p_value(n: int, m: int) -> Fraction:
    """The smallest one-sided p-value an exact permutation test of n against m values can give."""
    return Fraction(1, comb(n + m, n))


def permutation_p_value(first, second, alternative: str = "greater") -> Fraction:
    """Exact one-sided p-value of mean(first) - mean(second) ("greater": large differences are
    evidence; "less": small ones), over all C(n+m, n) splits of the pooled values."""
    if alternative not in DIRECTIONS:
        raise ValueError(f"alternative must be one of {DIRECTIONS}, got {alternative!r}")
    x, y = _values(first), _values(second)
    pooled = np.concatenate([x, y])
    n, m = x.size, y.size
    splits = np.array(list(combinations(range(n + m), n)))
    sums = pooled[splits].sum(axis=1)
    differences = sums / n - (pooled.sum() - sums) / m
    observed = x.mean() - y.mean()
    # the observed split is one of the splits: equal differences must count as equal although
    # they are summed in another order
    tolerance = 1e-9 * max(1.0, float(np.abs(pooled).max()))
    if alternative == "greater":
        count = int(np.sum(differences >= observed - tolerance))
    else:
        count = int(np.sum(differences <= observed + tolerance))
    return Fraction(count, comb(n + m, n))


def bootstrap_difference(
    first, second, confidence: float = CONFIDENCE, resamples: int = RESAMPLES, seed: int = 0
) -> tuple:
    """(mean(first) - mean(second), low, high): the percentile-bootstrap interval of the
    difference, each group's seeds resampled with replacement within the group (seeded)."""
    x, y = _values(first), _values(second)
    rng = np.random.default_rng(seed)
    means_x = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)
    means_y = y[rng.integers(0, y.size, size=(resamples, y.size))].mean(axis=1)
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(means_x - means_y, [tail, 100.0 - tail])
    return float(x.mean() - y.mean()), float(low), float(high)


@dataclass(frozen=True)
class Comparison:
    """One agent (or pool of agents) against another on one per-seed statistic."""

    subject: str
    other: str
    direction: str  # the paper's: the subject's values "greater" or "less"
    difference: float  # mean(subject) - mean(other)
    low: float  # its percentile-bootstrap interval
    high: float
    p_paper: Fraction  # one-sided p in the paper's direction
    p_against: Fraction  # one-sided p in the other direction
    smallest_p: Fraction  # the smallest p these seed counts allow

    @property
    def in_paper_direction(self) -> bool:
        return self.difference > 0 if self.direction == "greater" else self.difference < 0


def compare(subject: str, subject_values, other: str, other_values, direction: str) -> Comparison:
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    against = "less" if direction == "greater" else "greater"
    subject_values, other_values = list(subject_values), list(other_values)
    difference, low, high = bootstrap_difference(subject_values, other_values)
    return Comparison(
        subject,
        other,
        direction,
        difference,
        low,
        high,
        permutation_p_value(subject_values, other_values, direction),
        permutation_p_value(subject_values, other_values, against),
        smallest_p_value(len(list(subject_values)), len(list(other_values))),
    )


def comparison_verdict(comparisons: list) -> str:
    """The rule of the module docstring over the comparisons that make one finding."""
    if not comparisons:
        raise ValueError("a finding needs at least one comparison")
    if all(c.p_paper < ALPHA for c in comparisons):
        return REPRODUCED
    if any(c.p_against < ALPHA for c in comparisons):
        return CONTRADICTED
    if all(c.in_paper_direction for c in comparisons):
        return CONSISTENT
    return NOT_SEEN


def intersection_p_value(comparisons: list) -> Fraction:
    """The p-value of "every comparison in the paper's direction" (intersection-union test):
    the largest of theirs."""
    return max(c.p_paper for c in comparisons)


def zero_verdict(values_by_agent: dict) -> str:
    """An absolute "never" claim: reproduced if every value of every agent is 0, else
    contradicted."""
    values = [v for values in values_by_agent.values() for v in values]
    if not values:
        raise ValueError("no values")
    return REPRODUCED if all(v == 0 for v in values) else CONTRADICTED


def p_text(p: Fraction) -> str:
    """A p-value as a reader wants it: 0.05 (1/20)."""
    return f"{float(p):.3g}" + ("" if p == 1 else f" ({p.numerator}/{p.denominator})")


def closest(comparisons: list) -> Comparison | None:
    """The comparison nearest to failing: the largest p in the paper's direction, then the
    smallest difference in it."""
    if not comparisons:
        return None
    sign = {"greater": 1.0, "less": -1.0}
    return max(comparisons, key=lambda c: (c.p_paper, -sign[c.direction] * c.difference))
