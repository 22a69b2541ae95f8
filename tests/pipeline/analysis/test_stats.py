"""pipeline.analysis.stats against textbook values, SciPy's own tests on raw samples,
direct numerical integration and brute-force searches."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate
from scipy import stats as sps

from pipeline.analysis import stats

# Student's t quantiles, as printed in the usual tables (3 decimals) and t_{0.975, 9} to 10
TEXTBOOK_T = [
    (0.975, 1, 12.706),
    (0.975, 2, 4.303),
    (0.975, 5, 2.571),
    (0.975, 29, 2.045),
    (0.975, 120, 1.980),
    (0.95, 4, 2.132),
    (0.995, 2, 9.925),
    (0.9, 10, 1.372),
]


def test_t_quantile_textbook_values() -> None:
    assert stats.t_quantile(0.975, 9) == pytest.approx(2.2621571628, abs=1e-9)
    for p, df, t in TEXTBOOK_T:
        assert stats.t_quantile(p, df) == pytest.approx(t, abs=5e-4), (p, df)
        assert stats.t_quantile(1 - p, df) == pytest.approx(-t, abs=5e-4)
    assert stats.t_quantile(0.975, 1e9) == pytest.approx(1.959964, abs=1e-6)  # the normal's
    with pytest.raises(ValueError):
        stats.t_quantile(1.0, 3)


def test_paired_t_interval_equals_scipy() -> None:
    d = np.array([-35.0, -115.0, 384.0, -12.0, -60.0, 20.0, -8.0, -90.0, 5.0, -41.0])
    iv = stats.paired_interval(d)
    low, high = sps.ttest_1samp(d, 0.0).confidence_interval(0.95)
    assert (iv.t_low, iv.t_high) == pytest.approx((low, high), rel=1e-12)
    assert (
        iv.n == 10 and iv.mean == pytest.approx(d.mean()) and iv.sd == pytest.approx(d.std(ddof=1))
    )
    one = stats.paired_interval([4.0])
    assert (one.n, one.mean, one.sd, one.t_low, one.boot_low) == (1, 4.0, None, None, None)


def test_bootstrap_is_the_seeded_percentile_of_resampled_means() -> None:
    rng = np.random.default_rng(3)
    d = rng.normal(-20.0, 30.0, size=12)
    low, high = stats.bootstrap_interval(d)
    # the documented draw, written out: 10 000 resamples of the indices from
    # default_rng(0), the means, their 2.5 and 97.5 % linear-interpolation percentiles
    idx = np.random.default_rng(0).integers(0, d.size, size=(10_000, d.size))
    means = d[idx].mean(axis=1)
    assert (low, high) == pytest.approx(tuple(np.quantile(means, [0.025, 0.975])), rel=1e-12)
    assert stats.bootstrap_interval(d) == (low, high)  # fixed generator: the same interval
    # and it is close to the t interval for normal data
    iv = stats.paired_interval(d)
    assert (iv.boot_low, iv.boot_high) == (low, high)
    assert low == pytest.approx(iv.t_low, abs=0.2 * (iv.t_high - iv.t_low))
    assert stats.bootstrap_interval([2.0, 2.0, 2.0]) == (2.0, 2.0)  # no spread, no warning


def test_welch_interval_equals_scipy_on_raw_samples() -> None:
    a = np.array([19.1, 21.4, 20.2, 18.7, 22.9, 20.5])
    b = np.array([24.3, 22.8, 27.9, 25.1])
    w = stats.welch_interval(a.size, a.mean(), a.std(ddof=1), b.size, b.mean(), b.std(ddof=1))
    ref = sps.ttest_ind(b, a, equal_var=False)
    low, high = ref.confidence_interval(0.95)
    assert (w.low, w.high) == pytest.approx((low, high), rel=1e-12)
    assert w.df == pytest.approx(ref.df, rel=1e-12)
    assert w.diff / w.se == pytest.approx(ref.statistic, rel=1e-12)
    # Welch-Satterthwaite by hand: two runs a side, variances 50 and 8 -> df = 841 / 641
    w2 = stats.welch_interval(2, 115.0, math.sqrt(50.0), 2, 92.0, math.sqrt(8.0))
    assert w2.df == pytest.approx(841 / 641) and w2.t_crit == pytest.approx(
        sps.t.ppf(0.975, 841 / 641)
    )
    flat = stats.welch_interval(3, 1.0, 0.0, 3, 4.0, 0.0)  # no spread: the difference itself
    assert (flat.low, flat.high, flat.df, flat.t_crit, flat.se) == (3.0, 3.0, None, None, 0.0)
    assert stats.welch_interval(1, 1.0, 0.0, 5, 2.0, 1.0) is None


def _power_by_integration(diff: float, sd: float, n: int, alpha: float = 0.05) -> float:
    """P(|T'| > c) with T' = (Z + λ) / sqrt(V / df), V ~ chi2(df), integrated over V."""
    df = n - 1
    c = sps.t.ppf(1 - alpha / 2, df)
    lam = abs(diff) * math.sqrt(n) / sd

    def given_v(v: float) -> float:
        s = c * math.sqrt(v / df)
        return (sps.norm.sf(s - lam) + sps.norm.cdf(-s - lam)) * sps.chi2.pdf(v, df)

    return integrate.quad(given_v, 0, np.inf, epsabs=1e-13, epsrel=1e-11, limit=400)[0]


@pytest.mark.parametrize("n", [2, 3, 5, 10, 30])
@pytest.mark.parametrize("d", [0.0, 0.3, 1.0, 2.5, 6.0])
def test_power_equals_direct_integration(n: int, d: float) -> None:
    sd = 12.0
    power = stats.paired_t_power(d * sd, sd, n)
    assert power == pytest.approx(_power_by_integration(d * sd, sd, n), abs=1e-9)
    assert stats.paired_t_power(-d * sd, sd, n) == power  # two-sided: the sign does not matter


def test_power_far_in_the_tail_is_finite() -> None:
    # SciPy's nct.cdf is NaN in this corner (df 2, noncentrality 11.25): the solver is not
    assert stats.paired_t_power(65.0, 10.0, 3) == pytest.approx(
        _power_by_integration(65.0, 10.0, 3), abs=1e-9
    )
    assert stats.paired_t_power(0.0, 10.0, 10) == pytest.approx(0.05, abs=1e-12)


@pytest.mark.parametrize("n", [2, 4, 10, 40])
def test_minimum_detectable_difference_has_80_percent_power(n: int) -> None:
    sd = 25.0
    mdd = stats.minimum_detectable_difference(sd, n)
    assert _power_by_integration(mdd, sd, n) == pytest.approx(0.80, abs=1e-8)
    assert stats.minimum_detectable_difference(2 * sd, n) == pytest.approx(2 * mdd, rel=1e-9)
    assert stats.minimum_detectable_difference(0.0, n) == 0.0


def test_minimum_detectable_difference_tends_to_the_normal_formula() -> None:
    # large n: (z_0.975 + z_0.8) sd / sqrt(n)
    z = sps.norm.ppf(0.975) + sps.norm.ppf(0.8)
    assert stats.minimum_detectable_difference(1.0, 20_000) == pytest.approx(
        z / math.sqrt(20_000), rel=1e-3
    )


def test_seeds_needed_published_values() -> None:
    # G*Power 3 (Faul et al. 2007), t test of one mean / matched pairs, two-tailed, alpha
    # 0.05, power 0.80: total sample size 199, 34, 15 for effect sizes d = 0.2, 0.5, 0.8
    assert [stats.seeds_needed(d, 1.0) for d in (0.2, 0.5, 0.8)] == [199, 34, 15]


def _brute_force(diff: float, sd: float) -> int:
    n = 2
    while True:
        df = n - 1
        c = sps.t.ppf(0.975, df)
        lam = abs(diff) * math.sqrt(n) / sd
        if sps.nct.sf(c, df, lam) + sps.nct.sf(c, df, -lam) >= 0.8:
            return n
        n += 1


def test_seeds_needed_matches_brute_force_and_is_monotone() -> None:
    sd = 20.0
    effects = [3.0, 5.0, 8.0, 13.0, 21.0, 40.0, 80.0, 200.0]
    needed = [stats.seeds_needed(e, sd) for e in effects]
    assert needed == [_brute_force(e, sd) for e in effects]
    assert needed == sorted(needed, reverse=True) and needed[-1] == 3
    assert [stats.seeds_needed(-e, sd) for e in effects] == needed
    by_sd = [stats.seeds_needed(13.0, s) for s in (5.0, 10.0, 20.0, 40.0, 80.0)]
    assert by_sd == sorted(by_sd)
    for e, n in zip(effects, needed, strict=True):  # just enough: n reaches 80 %, n - 1 not
        assert stats.paired_t_power(e, sd, n) >= 0.8
        assert n == 2 or stats.paired_t_power(e, sd, n - 1) < 0.8
    assert stats.seeds_needed(0.0, sd) is None
    assert stats.seeds_needed(1e-3, sd, max_n=10_000) is None  # more than max_n
    assert stats.seeds_needed(5.0, 0.0) == 2


def test_tost_p_is_the_larger_one_sided_p() -> None:
    rng = np.random.default_rng(7)
    for shift, bound in [(0.0, 10.0), (3.0, 10.0), (-8.0, 10.0), (12.0, 10.0), (0.0, 2.0)]:
        x = rng.normal(shift, 6.0, size=10)
        p = stats.tost_p(x.mean(), x.std(ddof=1), x.size, bound)
        lower = sps.ttest_1samp(x, -bound, alternative="greater").pvalue
        upper = sps.ttest_1samp(x, bound, alternative="less").pvalue
        assert p == pytest.approx(max(lower, upper), rel=1e-12)
        # p < 0.05 exactly when the 90 % t interval lies inside (-bound, bound)
        low, high = sps.ttest_1samp(x, 0.0).confidence_interval(0.90)
        assert (p < 0.05) == (-bound < low and high < bound)
    assert stats.tost_p(1.0, 0.0, 5, 2.0) == 0.0 and stats.tost_p(3.0, 0.0, 5, 2.0) == 1.0
