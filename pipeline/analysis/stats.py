"""The statistics of the analysis stage, in one place and on SciPy (``scipy.stats``).

Every interval, test and power figure the tables print comes from here: ``acclab compare``
(Welch's interval between two run selections) and the SUMO study's paired same-seed
differences (paired t and bootstrap intervals, power, equivalence) call the same functions.

- **Student's t quantile**: ``scipy.stats.t.ppf``.
- **Paired t interval** of the mean of n differences: mean ± t_{1-α/2, n-1} · sd / √n.
- **Bootstrap interval**: ``scipy.stats.bootstrap``, percentile method, 10 000 resamples of
  the differences, generator ``numpy.random.default_rng(0)``: the same data always give the
  same interval (SciPy draws the resamples as ``rng.integers(0, n, (10 000, n))`` and takes
  the linear-interpolation percentiles of their means).
- **Welch's interval** of mean_b - mean_a from the two sides' n, mean and sd:
  se = √(sd_a²/n_a + sd_b²/n_b), Welch-Satterthwaite degrees of freedom, the exact t
  quantile; it needs two runs a side; with zero spread on both sides it is the difference.
- **Power of the paired t test** (two-sided, level α) at a true mean difference δ, sd σ
  and n pairs: with λ = δ √n / σ and c = t_{1-α/2, n-1}, power = P(T' > c) + P(T' < -c),
  T' noncentral t with n - 1 degrees of freedom and noncentrality λ (``scipy.stats.nct``;
  no normal approximation; P(T' < -c) is evaluated as P(T'(-λ) > c)).
- **Minimum detectable difference** at n: the δ > 0 whose power is 80 % (root of the
  power function, ``scipy.optimize.brentq``).
- **Seeds needed** for a difference δ: the smallest n ≥ 2 whose power reaches 80 % (the
  power grows with n: doubling, then bisection on the integers).
- **Equivalence (TOST)** at ± a bound E: the two one-sided paired t tests of H0: μ ≤ -E
  and H0: μ ≥ E; the p value is the larger of the two, and p < α shows |μ| < E.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

LEVEL = 0.95  # every interval is a 95 % interval
ALPHA = 0.05  # two-sided level of the tests; each one-sided test of TOST at 5 %
POWER = 0.80  # the power behind a minimum detectable difference and the seeds needed
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
MAX_SEEDS = 1_000_000  # seeds_needed gives up (None) beyond this many


# SciPy is imported on first use: ``scipy.stats`` takes most of a second to import, which
# every CLI command would otherwise pay at start-up
def _scipy_stats():
    from scipy import stats

    return stats


def _scipy_optimize():
    from scipy import optimize

    return optimize


def t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t with ``df`` degrees of freedom."""
    if not 0.0 < p < 1.0:
        raise ValueError("p must be in (0, 1)")
    if not df > 0:
        raise ValueError("df must be positive")
    return float(_scipy_stats().t.ppf(p, df))


# ---------------------------------------------------------------- intervals


@dataclass(frozen=True)
class Interval:
    """The mean of paired differences with its paired t and bootstrap intervals; with one
    difference there is no spread and no interval (``None``)."""

    n: int
    mean: float
    sd: float | None
    t_low: float | None
    t_high: float | None
    boot_low: float | None
    boot_high: float | None


def t_interval(mean: float, sd: float, n: int, level: float = LEVEL) -> tuple[float, float]:
    """The t interval of a mean of ``n`` values with sample sd ``sd`` (n >= 2)."""
    if n < 2:
        raise ValueError("a t interval needs two values")
    half = t_quantile(0.5 + level / 2.0, n - 1) * sd / math.sqrt(n)
    return mean - half, mean + half


def bootstrap_interval(
    values: Iterable[float],
    level: float = LEVEL,
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """The percentile-bootstrap interval of the mean (SciPy, fixed generator seed)."""
    x = np.asarray(list(values), dtype=np.float64)
    if x.size < 2:
        raise ValueError("a bootstrap interval needs two values")
    ci = _scipy_stats().bootstrap(
        (x,), np.mean, n_resamples=resamples, confidence_level=level, method="percentile",
        rng=np.random.default_rng(seed), vectorized=True,
    ).confidence_interval  # fmt: skip
    return float(ci.low), float(ci.high)


def paired_interval(diffs: Iterable[float], level: float = LEVEL) -> Interval:
    """The mean of paired differences with its t and percentile-bootstrap intervals."""
    d = np.asarray(list(diffs), dtype=np.float64)
    n = int(d.size)
    if n == 0:
        raise ValueError("no differences")
    mean = float(d.mean())
    if n < 2:
        return Interval(n, mean, None, None, None, None, None)
    sd = float(d.std(ddof=1))
    t_low, t_high = t_interval(mean, sd, n, level)
    boot_low, boot_high = bootstrap_interval(d, level)
    return Interval(n, mean, sd, t_low, t_high, boot_low, boot_high)


@dataclass(frozen=True)
class Welch:
    """Welch's interval of mean_b - mean_a; ``df`` and ``t_crit`` are None when both sides
    have zero spread (the interval is then the difference itself)."""

    diff: float
    se: float
    df: float | None
    t_crit: float | None
    low: float
    high: float


def welch_interval(
    n_a: int, mean_a: float, sd_a: float, n_b: int, mean_b: float, sd_b: float,
    level: float = LEVEL,
) -> Welch | None:  # fmt: skip
    """Welch's interval from the two sides' summaries; None with fewer than two a side."""
    if n_a < 2 or n_b < 2:
        return None
    diff = mean_b - mean_a
    va, vb = sd_a**2 / n_a, sd_b**2 / n_b
    se = math.sqrt(va + vb)
    if se == 0.0:
        return Welch(diff, 0.0, None, None, diff, diff)
    df = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    t_crit = t_quantile(0.5 + level / 2.0, df)
    return Welch(diff, se, df, t_crit, diff - t_crit * se, diff + t_crit * se)


# ---------------------------------------------------------------- power and equivalence


def paired_t_power(diff: float, sd: float, n: int, alpha: float = ALPHA) -> float:
    """Power of the two-sided paired t test at level ``alpha`` with ``n`` pairs when the
    true mean difference is ``diff`` and the sd of the differences ``sd``."""
    if n < 2:
        raise ValueError("a paired t test needs two pairs")
    if sd <= 0.0:
        return 1.0 if diff != 0.0 else alpha
    df = n - 1
    c = t_quantile(1.0 - alpha / 2.0, df)
    nc = abs(diff) * math.sqrt(n) / sd
    # P(T' < -c) written as P(T'(-nc) > c): SciPy's nct.cdf far in the lower tail is NaN
    # for large nc (e.g. df 2, nc 11), its survival function is not
    return float(_scipy_stats().nct.sf(c, df, nc) + _scipy_stats().nct.sf(c, df, -nc))


def minimum_detectable_difference(
    sd: float, n: int, power: float = POWER, alpha: float = ALPHA
) -> float:
    """The smallest true difference (> 0, in the unit of ``sd``) that the two-sided paired
    t test at ``n`` pairs detects with probability ``power``."""
    if n < 2:
        raise ValueError("a paired t test needs two pairs")
    if not alpha < power < 1.0:
        raise ValueError("power must lie between alpha and 1")
    if sd <= 0.0:
        return 0.0
    se = sd / math.sqrt(n)
    hi = 4.0 * se
    while paired_t_power(hi, sd, n, alpha) < power:
        hi *= 2.0
    return float(
        _scipy_optimize().brentq(
            lambda d: paired_t_power(d, sd, n, alpha) - power, 0.0, hi, xtol=1e-12 * hi,
            rtol=1e-12,
        )
    )  # fmt: skip


def seeds_needed(
    diff: float, sd: float, power: float = POWER, alpha: float = ALPHA,
    max_n: int = MAX_SEEDS,
) -> int | None:  # fmt: skip
    """The smallest number of pairs (>= 2) at which the two-sided paired t test detects a
    true difference ``diff`` with probability ``power``, for differences of sd ``sd``;
    None when ``diff`` is 0 or more than ``max_n`` pairs would be needed."""
    if diff == 0.0:
        return None
    if sd <= 0.0:
        return 2

    def enough(n: int) -> bool:
        return paired_t_power(diff, sd, n, alpha) >= power

    if enough(2):
        return 2
    lo, hi = 2, 4  # enough(lo) is false
    while not enough(hi):
        if hi >= max_n:
            return None
        lo, hi = hi, min(2 * hi, max_n)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if enough(mid):
            hi = mid
        else:
            lo = mid
    return hi


def tost_p(mean: float, sd: float, n: int, bound: float) -> float:
    """p value of the two one-sided paired t tests of equivalence within ± ``bound``:
    the larger of P(T > (mean + bound) / se) (H0: μ <= -bound) and
    P(T < (mean - bound) / se) (H0: μ >= bound), T Student's t with n - 1 df."""
    if n < 2:
        raise ValueError("a paired t test needs two pairs")
    bound = abs(bound)
    se = sd / math.sqrt(n)
    if se <= 0.0:
        return 0.0 if abs(mean) < bound else 1.0
    df = n - 1
    p_lower = float(_scipy_stats().t.sf((mean + bound) / se, df))
    p_upper = float(_scipy_stats().t.cdf((mean - bound) / se, df))
    return max(p_lower, p_upper)
