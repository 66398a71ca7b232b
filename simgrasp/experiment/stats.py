"""Intervals over seeds: Student-t confidence intervals of a mean and of paired differences; the
bootstrap standard error over test views; the power of a paired comparison over seeds.

Owns the statistics of the experiment tables. Each cell of a table is one number per seed (a seed fixes
the overlay's randomness and the network's initialisation and sample order), so an interval here
describes the spread over seeds on a fixed test set, not the sampling of test scenes.

Rules, so that a table never claims more than it measured:

* values that are not finite (a metric undefined for that seed) are left out; `n` counts the rest;
* n >= 2: mean ± t_{1-(1-level)/2, n-1} · s / sqrt(n), s the sample standard deviation (ddof = 1);
* n = 1: the mean, and the spread is *undefined* (no half-width; printed as such, never as ± 0);
* n = 0: nothing (printed as a dash);
* a paired difference (method − baseline per seed) is resolved "+" when its whole interval lies above
  0, "−" when below, and otherwise "not resolved" (n = 1: "undefined").
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

LEVEL = 0.95
SIGN_UP, SIGN_DOWN, SIGN_NONE, SIGN_UNDEFINED = "+", "−", "not resolved", "undefined"


def t_quantile(level: float, dof: int) -> float:
    """The two-sided Student-t critical value t_{1-(1-level)/2, dof} (scipy.stats.t)."""
    from scipy.stats import t

    if dof < 1:
        raise ValueError(f"t_quantile needs dof >= 1, got {dof}")
    return float(t.ppf(1.0 - (1.0 - level) / 2.0, dof))


@dataclass(frozen=True)
class Interval:
    """Mean and confidence interval of n values; `half_width` is None when the spread is undefined."""

    n: int
    mean: float | None
    half_width: float | None
    sd: float | None
    level: float = LEVEL

    @property
    def low(self) -> float | None:
        return None if self.mean is None or self.half_width is None else self.mean - self.half_width

    @property
    def high(self) -> float | None:
        return None if self.mean is None or self.half_width is None else self.mean + self.half_width

    def to_json(self) -> dict[str, Any]:
        return {
            "n": self.n,
            "mean": self.mean,
            "half_width": self.half_width,
            "sd": self.sd,
            "low": self.low,
            "high": self.high,
            "level": self.level,
        }

    def text(self, digits: int = 2) -> str:
        """'12.34 ± 1.20' (n >= 2), '12.34 (±undef.)' (n = 1), '–' (n = 0)."""
        if self.mean is None:
            return "–"
        if self.half_width is None:
            return f"{self.mean:.{digits}f} (±undef.)"
        return f"{self.mean:.{digits}f} ± {self.half_width:.{digits}f}"


def finite(values: Iterable[float | None]) -> np.ndarray:
    """The finite values, as float64 (None and NaN dropped)."""
    out = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return np.asarray(out, dtype=np.float64)


def t_interval(values: Iterable[float | None], level: float = LEVEL) -> Interval:
    """Mean ± Student-t half-width of the finite `values` (see the module docstring for n < 2)."""
    x = finite(values)
    n = len(x)
    if n == 0:
        return Interval(0, None, None, None, level)
    mean = float(x.mean())
    if n == 1:
        return Interval(1, mean, None, None, level)
    sd = float(x.std(ddof=1))
    return Interval(n, mean, t_quantile(level, n - 1) * sd / math.sqrt(n), sd, level)


@dataclass(frozen=True)
class Paired:
    """method − baseline per seed: the seeds paired, their differences, the interval and its sign."""

    seeds: tuple[int, ...]
    differences: tuple[float, ...]
    interval: Interval

    @property
    def sign(self) -> str:
        iv = self.interval
        if iv.mean is None or iv.half_width is None:
            return SIGN_UNDEFINED
        if iv.low is not None and iv.low > 0:
            return SIGN_UP
        if iv.high is not None and iv.high < 0:
            return SIGN_DOWN
        return SIGN_NONE

    def to_json(self) -> dict[str, Any]:
        return {
            "seeds": list(self.seeds),
            "differences": list(self.differences),
            **self.interval.to_json(),
            "sign": self.sign,
        }

    def text(self, digits: int = 2) -> str:
        """'+1.20 ± 0.80 (+)', '-0.10 ± 0.50 (not resolved)', '+1.20 (±undef.)', '–'."""
        iv = self.interval
        if iv.mean is None:
            return "–"
        if iv.half_width is None:
            return f"{iv.mean:+.{digits}f} (±undef.)"
        return f"{iv.mean:+.{digits}f} ± {iv.half_width:.{digits}f} ({self.sign})"


def paired_difference(
    method: Mapping[int, float | None], baseline: Mapping[int, float | None], level: float = LEVEL
) -> Paired:
    """Differences method[s] − baseline[s] over the seeds s where both are finite, with their interval."""
    seeds = sorted(
        s for s in set(method) & set(baseline) if len(finite([method[s]])) and len(finite([baseline[s]]))
    )
    diffs = tuple(float(method[s]) - float(baseline[s]) for s in seeds)  # type: ignore[arg-type]
    return Paired(tuple(int(s) for s in seeds), diffs, t_interval(diffs, level))


def bootstrap_se(per_view: Iterable[float], n_boot: int = 2000, rng: np.random.Generator | None = None,
                 paired_with: Iterable[float] | None = None) -> float:
    """Bootstrap standard error of a mean over test views (the spread that sampling the test views alone
    gives, for one trained network): the views are resampled with replacement `n_boot` times. With
    `paired_with` (another network's values on the same views, same order) it is the SE of the mean
    difference, resampling the views jointly. NaN with fewer than 2 views."""
    a = np.asarray(list(per_view), dtype=float)
    if paired_with is not None:
        b = np.asarray(list(paired_with), dtype=float)
        if b.shape != a.shape:
            raise ValueError(f"paired bootstrap needs the same views: {a.shape} vs {b.shape}")
        a = a - b
    if len(a) < 2:
        return float("nan")
    rng = np.random.default_rng(0) if rng is None else rng
    idx = rng.integers(0, len(a), size=(int(n_boot), len(a)))
    return float(a[idx].mean(axis=1).std(ddof=1))


def paired_power(n: int, effect: float, sd_diff: float, level: float = LEVEL) -> float:
    """Power of the two-sided paired t-test over `n` seeds to detect a mean difference `effect` when the
    per-seed differences have standard deviation `sd_diff` (noncentral t, scipy.stats.nct)."""
    from scipy.stats import nct

    if n < 2:
        return float("nan")
    if sd_diff <= 0:
        return 1.0 if effect != 0 else 1.0 - level
    crit = t_quantile(level, n - 1)
    nc = abs(effect) / (sd_diff / math.sqrt(n))
    return float(nct.sf(crit, n - 1, nc) + nct.cdf(-crit, n - 1, nc))


def seeds_for_power(effect: float, sd_diff: float, power: float = 0.8, level: float = LEVEL,
                    max_n: int = 10_000) -> int | None:
    """The fewest seeds whose paired t-test detects `effect` with `power` (None beyond `max_n`)."""
    for n in range(2, max_n + 1):
        if paired_power(n, effect, sd_diff, level) >= power:
            return n
    return None


def detectable_effect(n: int, sd_diff: float, power: float = 0.8, level: float = LEVEL) -> float:
    """The smallest paired mean difference `n` seeds detect with `power` (bisection on `paired_power`)."""
    if n < 2:
        return float("inf")
    lo, hi = 0.0, 1.0 + 50.0 * sd_diff
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if paired_power(n, mid, sd_diff, level) < power else (lo, mid)
    return hi
