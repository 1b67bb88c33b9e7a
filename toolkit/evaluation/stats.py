"""Confidence intervals used by the aggregation (no SciPy needed).

- Means: Student-t interval, ``mean ± t_{(1+c)/2, n-1} · s / √n``. Chosen over the bootstrap because
  the across-seed level has only 3-5 values (a bootstrap of 3 numbers is meaningless), and with 1000
  episodes the t interval is what a bootstrap would give anyway. Needs n >= 2, else the bounds are NaN.
- Orderings between two groups (is style A above style B?): Welch's one-sided t test over the groups'
  per-seed means, which assumes neither equal variances nor equal seed counts.
- Rates (collision rate): Wilson score interval. The plain ``p ± z·√(p(1-p)/n)`` collapses to zero
  width at 0 collisions (Table 3.1) and is too narrow near 0.5%; Wilson stays sensible there, and never leaves
  [0, 1]. Over training seeds the rate's Wilson interval is taken at the effective number of episodes that the
  spread between the seeds leaves (``seed_wilson_interval``): a t interval over 2 seeds (t = 12.7) runs far
  outside [0, 100]%.
- Bounded means (an episode length capped at 60 s, a count): the t interval cut to the values the quantity can
  take (``clip_interval``); the mean cannot lie outside them, so the cut interval covers it whenever the uncut one
  does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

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
    low, high = _wilson_bounds(p, n, NormalDist().inv_cdf((1 + confidence) / 2))
    return Interval(p, low, high, n)


def seed_wilson_interval(rates: np.typing.ArrayLike, episodes: np.typing.ArrayLike,
                         confidence: float = 0.95) -> Interval:
    """Wilson score CI of a rate estimated over training seeds: the mean of the per-seed ``rates`` (in [0, 1]), each
    over its ``episodes``; NaN bounds with fewer than 2 seeds.

    The interval is Wilson's at the effective number of episodes the spread between seeds leaves, as Korn and
    Graubard (1998, Survey Methodology 24(2)) do for clustered samples: n* = p(1-p) / var(mean of the rates),
    shrunk by (z / t_{k-1})² because that variance comes from k seeds, and at most all the episodes (seeds can add
    spread, not remove it: seeds that agree give the pooled Wilson interval, not a zero width).
    """
    p_seed, counts = np.asarray(rates, dtype=float), np.asarray(episodes, dtype=float)
    k = int(p_seed.size)
    if k == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    p = float(p_seed.mean())
    if k < 2:
        return Interval(p, math.nan, math.nan, k)
    z = NormalDist().inv_cdf((1 + confidence) / 2)
    total = float(counts.sum())
    variance = float(p_seed.var(ddof=1)) / k
    effective = total if variance == 0 else min(
        total, p * (1 - p) / variance * (z / t_quantile((1 + confidence) / 2, k - 1)) ** 2)
    low, high = _wilson_bounds(p, effective, z)
    return Interval(p, low, high, k)


def _wilson_bounds(p: float, n: float, z: float) -> tuple[float, float]:
    """Wilson's interval of ``p`` over ``n`` (not necessarily whole) observations; it holds ``p`` (at p = 0 its low
    end computes as a rounding error above 0)."""
    z2 = z * z
    center = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return min(max(0.0, center - half), p), max(min(1.0, center + half), p)


def clip_interval(ci: Interval, low: float, high: float) -> Interval:
    """``ci`` cut to [low, high], the values its quantity can take (a missing bound stays missing)."""
    return Interval(ci.mean, float(np.clip(ci.low, low, high)), float(np.clip(ci.high, low, high)), ci.n)


Side = np.typing.ArrayLike | float  # a claim's side: values (per seed, or per episode), or a float given exactly


def welch_greater(a: Side, b: Side) -> float:
    """One-sided p-value of Welch's t test for mean(a) > mean(b); NaNs are dropped, each side needs n >= 2 (a float
    side is a given value, e.g. the thesis's: the test is then a one-sample t test).

    Where both samples are constant the test is degenerate: p is 0 if mean(a) > mean(b), else 1.
    """
    diff, se, df = _welch(a, b)
    if se == 0:
        return 0.0 if diff > 0 else 1.0
    return 1 - t_cdf(diff / se, df)


def welch_lower_bound(a: Side, b: Side, confidence: float = 0.95) -> float:
    """Welch's one-sided lower confidence bound of mean(a) - mean(b): the claim mean(a) > mean(b) holds at level
    1 - ``confidence`` exactly when it is above 0 (as ``welch_greater``'s p is below that level)."""
    diff, se, df = _welch(a, b)
    return diff if se == 0 else diff - t_quantile(confidence, df) * se


def _values(side: Side) -> np.ndarray | None:
    """The side's values without NaNs; None for a given value."""
    if np.ndim(side) == 0:
        return None
    x = np.asarray(side, dtype=float)
    return x[~np.isnan(x)]


def _count(side: Side) -> int:
    x = _values(side)
    return 0 if x is None else int(x.size)


def _mean(side: Side) -> float:
    x = _values(side)
    return float(side) if x is None else float(x.mean())


def _welch(a: Side, b: Side) -> tuple[float, float, float]:
    """(mean(a) - mean(b), its standard error, Welch's degrees of freedom)."""
    sides = [x for x in (_values(a), _values(b)) if x is not None]
    if any(x.size < 2 for x in sides):
        raise ValueError(f"Welch's test needs at least 2 values per group, got {_count(a)} and {_count(b)}")
    variances = [(x.var(ddof=1) / x.size, x.size - 1) for x in sides]
    total = sum(v for v, _ in variances)
    df = total**2 / sum(v**2 / d for v, d in variances) if total > 0 else math.inf
    return _mean(a) - _mean(b), math.sqrt(total), df


SIGNIFICANCE = 0.05  # the one-sided level of the reports' claim tests
TOO_FEW = "inconclusive: fewer than 2 values a side"
VERDICT_RULE = (f"Verdict: holds (p < {SIGNIFICANCE}), the same or the opposite direction but not significant, tie, "
                f"reversed (the opposite direction with p < {SIGNIFICANCE}), or {TOO_FEW} (no test).")


def claim_verdict(a: Side, b: Side) -> tuple[str, str]:
    """(p as text, verdict) of the claim mean(a) > mean(b) over per-seed values (or episodes, or a given value),
    Welch one-sided (``VERDICT_RULE``); fewer than 2 values a side is no test."""
    if any(x is not None and x.size < 2 for x in (_values(a), _values(b))):
        return "—", TOO_FEW
    p = welch_greater(a, b)
    diff = _mean(a) - _mean(b)
    if p < SIGNIFICANCE:
        return f"{p:.3f}", "holds"
    if diff == 0:
        return f"{p:.3f}", "tie"
    if diff > 0:
        return f"{p:.3f}", "same direction, not significant"
    return f"{p:.3f}", "reversed" if welch_greater(b, a) < SIGNIFICANCE else "opposite direction, not significant"


def claim_row(claim: str, tested: str, metric: str, a: Side, b: Side, thesis: str, decimals: int = 2) -> str:
    """One markdown row of a claims table: the claim mean(a) > mean(b) over per-seed values (Series or arrays; the
    episodes of a side that is one evaluation; or a float given exactly), with the difference's one-sided CI at
    the test's level (above 0 exactly when the claim holds)."""
    p_text, verdict = claim_verdict(a, b)
    d = decimals
    difference = f"{_mean(a) - _mean(b):+.{d}f}"
    if verdict != TOO_FEW:
        difference += f" [{welch_lower_bound(a, b, 1 - SIGNIFICANCE):+.{d}f}, ∞)"
    return (f"| {claim} | {tested} | {metric} | {_side_text(a, d)} | {_side_text(b, d)} | {difference} | {p_text} | "
            f"{verdict} | {thesis} |")


def _side_text(side: Side, decimals: int) -> str:
    count = "given" if _values(side) is None else str(_count(side))
    return f"{_mean(side):.{decimals}f} ({count})"


def claims_markdown(title: str, values: str, per_seed: str, rows: list[str], higher: str = "higher",
                    lower: str = "lower") -> str:
    """A claims table (the reports' ``claims.md`` and ``style_ordering.md``): ``values`` says what each side's
    value is, ``per_seed`` what the test runs over (``claim_row``'s rows)."""
    return "\n".join([
        title,
        "",
        f"{values} (in brackets the number of values behind it: seeds, or the episodes of a side that is one "
        "evaluation; given: a value taken as exact, as the thesis's); the difference's one-sided 95% CI (its lower "
        "bound above 0 exactly when the claim holds) and p, the one-sided p-value for the claimed direction, are "
        f"Welch's t test over the per-seed {per_seed} (or those episodes). {VERDICT_RULE}",
        "",
        f"| claim | tested | metric | {higher} | {lower} | difference [one-sided 95% CI] | p | verdict | thesis |",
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
