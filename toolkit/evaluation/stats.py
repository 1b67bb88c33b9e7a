"""Confidence intervals used by the aggregation (no SciPy needed).

- Means: Student-t interval, ``mean ± t_{(1+c)/2, n-1} · s / √n``. Chosen over the bootstrap because
  the across-seed level has only 3-5 values (a bootstrap of 3 numbers is meaningless), and with 1000
  episodes the t interval is what a bootstrap would give anyway. Needs n >= 2, else the bounds are NaN.
- Orderings between two groups (is style A above style B?): Welch's one-sided t test over the groups'
  per-seed means, which assumes neither equal variances nor equal seed counts.
- Rates (collision rate): Wilson score interval. The plain ``p ± z·√(p(1-p)/n)`` collapses to zero
  width at 0 collisions (Table 3.1) and is too narrow near 0.5%; Wilson stays sensible there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval and the sample size behind it."""

    mean: float
    low: float
    high: float
    n: int

    @property
    def half_width(self) -> float:
        return (self.high - self.low) / 2


def t_interval(values: np.typing.ArrayLike, confidence: float = 0.95) -> Interval:
    """Student-t CI of the mean; NaNs are dropped first."""
    x = np.asarray(values, dtype=float)
    x = x[~np.isnan(x)]
    n = int(x.size)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    if n < 2:
        return Interval(mean, math.nan, math.nan, n)
    half = t_quantile((1 + confidence) / 2, n - 1) * float(x.std(ddof=1)) / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n)


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> Interval:
    """Wilson score CI of a proportion ``successes / n`` (values in [0, 1])."""
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    p = successes / n
    z = NormalDist().inv_cdf((1 + confidence) / 2)
    z2 = z * z
    center = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return Interval(p, max(0.0, center - half), min(1.0, center + half), n)


def welch_greater(a: np.typing.ArrayLike, b: np.typing.ArrayLike) -> float:
    """One-sided p-value of Welch's t test for mean(a) > mean(b); NaNs are dropped, each side needs n >= 2.

    Where both samples are constant the test is degenerate: p is 0 if mean(a) > mean(b), else 1.
    """
    x, y = (np.asarray(v, dtype=float) for v in (a, b))
    x, y = x[~np.isnan(x)], y[~np.isnan(y)]
    if x.size < 2 or y.size < 2:
        raise ValueError(f"Welch's test needs at least 2 values per group, got {x.size} and {y.size}")
    vx, vy = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    diff = float(x.mean() - y.mean())
    if vx + vy == 0:
        return 0.0 if diff > 0 else 1.0
    df = (vx + vy) ** 2 / (vx**2 / (x.size - 1) + vy**2 / (y.size - 1))
    return 1 - t_cdf(diff / math.sqrt(vx + vy), df)


SIGNIFICANCE = 0.05  # the one-sided level of the reports' claim tests
VERDICT_RULE = (f"Verdict: holds (p < {SIGNIFICANCE}), the same or the opposite direction but not significant, tie, "
                f"or reversed (the opposite direction with p < {SIGNIFICANCE}).")


def claim_verdict(a: np.typing.ArrayLike, b: np.typing.ArrayLike) -> tuple[str, str]:
    """(p as text, verdict) of the claim mean(a) > mean(b) over per-seed values, Welch one-sided
    (``VERDICT_RULE``); fewer than 2 seeds a side is no test."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if min(x.size, y.size) < 2:
        return "—", "needs 2 seeds a side"
    p = welch_greater(x, y)
    diff = np.nanmean(x) - np.nanmean(y)
    if p < SIGNIFICANCE:
        return f"{p:.3f}", "holds"
    if diff == 0:
        return f"{p:.3f}", "tie"
    if diff > 0:
        return f"{p:.3f}", "same direction, not significant"
    return f"{p:.3f}", "reversed" if welch_greater(y, x) < SIGNIFICANCE else "opposite direction, not significant"


def claim_row(claim: str, tested: str, metric: str, a: Any, b: Any, thesis: str) -> str:
    """One markdown row of a claims table: the claim mean(a) > mean(b) over per-seed values (Series or arrays)."""
    p_text, verdict = claim_verdict(a, b)
    return (f"| {claim} | {tested} | {metric} | {a.mean():.2f} ({len(a)}) | {b.mean():.2f} ({len(b)}) | "
            f"{a.mean() - b.mean():+.2f} | {p_text} | {verdict} | {thesis} |")


def claims_markdown(title: str, values: str, per_seed: str, rows: list[str], higher: str = "higher",
                    lower: str = "lower") -> str:
    """A claims table (the reports' ``claims.md`` and ``style_ordering.md``): ``values`` says what each side's
    value is, ``per_seed`` what the test runs over (``claim_row``'s rows)."""
    return "\n".join([
        title,
        "",
        f"{values} (the seed count in brackets); p is the one-sided p-value of Welch's t test over the per-seed "
        f"{per_seed} for the claimed direction. {VERDICT_RULE}",
        "",
        f"| claim | tested | metric | {higher} | {lower} | difference | p | verdict | thesis |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
    ])


def t_cdf(t: float, df: float) -> float:
    """Student-t CDF via the regularized incomplete beta function."""
    if math.isinf(df):
        return NormalDist().cdf(t)
    tail = 0.5 * _betainc(df / 2, 0.5, df / (df + t * t))
    return 1 - tail if t > 0 else tail


def t_quantile(p: float, df: float) -> float:
    """Inverse Student-t CDF by bisection (|error| < 1e-12), e.g. ``t_quantile(0.975, 9) = 2.2622``."""
    if not 0 < p < 1:
        raise ValueError(f"p must be in (0, 1), got {p}")
    if df <= 0:
        raise ValueError(f"df must be > 0, got {df}")
    if p < 0.5:
        return -t_quantile(1 - p, df)
    low, high = 0.0, 1.0
    while t_cdf(high, df) < p:
        low, high = high, high * 2
    while high - low > 1e-12 * max(1.0, high):
        mid = (low + high) / 2
        low, high = (mid, high) if t_cdf(mid, df) < p else (low, mid)
    return (low + high) / 2


def _betainc(a: float, b: float, x: float) -> float:
    """Regularized incomplete beta I_x(a, b) (Numerical Recipes, continued fraction)."""
    if x <= 0:
        return 0.0
    if x >= 1:
        return 1.0
    log_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1) / (a + b + 2):
        return math.exp(log_front) * _beta_continued_fraction(a, b, x) / a
    return 1 - math.exp(log_front) * _beta_continued_fraction(b, a, 1 - x) / b


def _beta_continued_fraction(a: float, b: float, x: float) -> float:
    tiny = 1e-300
    c, d = 1.0, 1 - (a + b) * x / (a + 1)
    d = 1 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        for numerator in (
            m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1)),
        ):
            d = 1 + numerator * d
            d = 1 / (d if abs(d) > tiny else tiny)
            c = 1 + numerator / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1) < 1e-15:
            break
    return h
