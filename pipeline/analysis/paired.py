"""Paired intervals and verdicts for the SUMO study: does this study support the paper?

Input: ``paired_travel_times.sql`` (same-seed differences between the arms of one study).
For every (comparison, share, route, class) this module gives the mean difference with two
95 % intervals over the seeds: the paired t interval (Student's t quantile computed here,
no SciPy at run time) and a percentile bootstrap (10 000 resamples of the seeds, fixed
generator seed, so the same data give the same interval). The verdict table then states
for each of the paper's claims on travel time (section 6, Tables 6 and 7) whether the
study *supports* it, *contradicts* it, or *cannot tell* at this n, from the intervals:

- a directional claim (b - a < 0, "reduces") is supported when both intervals lie below
  zero, contradicted when both lie above zero, and undecided otherwise;
- the claim that the extra platoon links "practically do not reduce" travel time is
  supported when both intervals lie above ``-margin`` (margin: 2 % of arm a's mean),
  contradicted when both lie below it.

With fewer than two seeds there is no interval and no verdict ("cannot tell", n = 1).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import duckdb
import numpy as np
import pyarrow as pa

from pipeline.sql.loader import run_metric

LEVEL = 0.95
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
EQUIVALENCE_MARGIN = 0.02  # "practically no reduction": within 2 % of the reference mean


# ---------------------------------------------------------------- Student's t


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 400):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return h


def _betainc(a: float, b: float, x: float) -> float:
    """Regularized incomplete beta I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    ln_front = (
        math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
        + a * math.log(x) + b * math.log1p(-x)
    )  # fmt: skip
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(ln_front) * _betacf(a, b, x) / a
    return 1.0 - math.exp(ln_front) * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, df: float) -> float:
    """P(T <= t) for Student's t with ``df`` degrees of freedom."""
    x = df / (df + t * t)
    tail = 0.5 * _betainc(df / 2.0, 0.5, x)
    return 1.0 - tail if t > 0 else tail


def t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t (bisection on the CDF to 1e-12)."""
    if not 0.0 < p < 1.0:
        raise ValueError("p must be in (0, 1)")
    if p == 0.5:
        return 0.0
    lo, hi = -1.0, 1.0
    while t_cdf(lo, df) > p:
        lo *= 2.0
    while t_cdf(hi, df) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return 0.5 * (lo + hi)


# ---------------------------------------------------------------- intervals


@dataclass(frozen=True)
class Interval:
    n: int
    mean: float
    sd: float | None
    t_low: float | None
    t_high: float | None
    boot_low: float | None
    boot_high: float | None


def paired_interval(diffs: Iterable[float], level: float = LEVEL) -> Interval:
    """Mean of paired differences with the t and the percentile-bootstrap interval."""
    d = np.asarray(list(diffs), dtype=np.float64)
    n = int(d.size)
    if n == 0:
        raise ValueError("no differences")
    mean = float(d.mean())
    if n < 2:
        return Interval(n, mean, None, None, None, None, None)
    sd = float(d.std(ddof=1))
    half = t_quantile(0.5 + level / 2.0, n - 1) * sd / math.sqrt(n)
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    resampled = d[rng.integers(0, n, size=(BOOTSTRAP_RESAMPLES, n))].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    boot_low, boot_high = np.quantile(resampled, [alpha, 1.0 - alpha])
    return Interval(n, mean, sd, mean - half, mean + half, float(boot_low), float(boot_high))


INTERVAL_SCHEMA = pa.schema(
    [
        ("comparison", pa.string()),
        ("context_id", pa.string()),
        ("share_pct", pa.int32()),
        ("share_a_pct", pa.int32()),
        ("route", pa.string()),
        ("class", pa.string()),
        ("n_seeds", pa.int64()),
        ("mean_a_s", pa.float64()),
        ("mean_diff_s", pa.float64()),
        ("sd_diff_s", pa.float64()),
        ("t_low_s", pa.float64()),
        ("t_high_s", pa.float64()),
        ("boot_low_s", pa.float64()),
        ("boot_high_s", pa.float64()),
    ]
)


def paired_intervals(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """One row per (comparison, context, share, route, class): n, mean difference (b - a)
    and both 95 % intervals, from ``paired_travel_times`` over the connection's runs."""
    rows = run_metric(con, "paired_travel_times").to_pylist()
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        key = (
            r["comparison"], r["context_id"], r["share_pct"], r["share_a_pct"],
            r["route"], r["class"],
        )  # fmt: skip
        groups.setdefault(key, []).append(r)
    out = []
    for key, members in sorted(groups.items(), key=lambda kv: tuple(map(str, kv[0]))):
        iv = paired_interval(m["diff_s"] for m in members)
        out.append(
            dict(
                zip(
                    ("comparison", "context_id", "share_pct", "share_a_pct", "route", "class"),
                    key,
                    strict=True,
                ),
                n_seeds=iv.n,
                mean_a_s=float(np.mean([m["a_s"] for m in members])),
                mean_diff_s=iv.mean,
                sd_diff_s=iv.sd,
                t_low_s=iv.t_low,
                t_high_s=iv.t_high,
                boot_low_s=iv.boot_low,
                boot_high_s=iv.boot_high,
            )
        )
    return pa.Table.from_pylist(out, schema=INTERVAL_SCHEMA)


# ---------------------------------------------------------------- verdicts


SUPPORTS, CONTRADICTS, CANNOT_TELL = "supports", "contradicts", "cannot tell"


TOLERANCE_S = 1e-6  # differences this small are round-off, not evidence


def directional(iv: Interval, *, below: float = 0.0) -> str:
    """Verdict on the claim "the difference is below ``below``" from both intervals."""
    if iv.t_low is None:
        return CANNOT_TELL
    if max(iv.t_high, iv.boot_high) < below - TOLERANCE_S:
        return SUPPORTS
    if min(iv.t_low, iv.boot_low) > below + TOLERANCE_S:
        return CONTRADICTS
    return CANNOT_TELL


def not_below(iv: Interval, margin: float) -> str:
    """Verdict on "the difference is not below -margin" (no practical reduction)."""
    if iv.t_low is None:
        return CANNOT_TELL
    if min(iv.t_low, iv.boot_low) > -margin:
        return SUPPORTS
    if max(iv.t_high, iv.boot_high) < -margin:
        return CONTRADICTS
    return CANNOT_TELL


@dataclass(frozen=True)
class Claim:
    key: str
    text: str  # the paper's claim, in short


CLAIMS = (
    Claim("acc_reduces", "ACC alone reduces travel time (vs 0 %)"),
    Claim("ordinary_gain", "ordinary vehicles gain too (CACC vs 0 %, ordinary class)"),
    Claim("equipped_gain_more", "[C]ACC vehicles gain more than ordinary ones (same run)"),
    Claim("cacc_beats_acc", "CACC with platoons beats ACC (same share)"),
    Claim("little_at_25", "CACC gains over ACC less at 25 % than at 50 %"),
    Claim("biggest_25_50", "the biggest CACC improvement is from 25 to 50 %"),
    Claim("extra_no_gain", "platooning on the extra links practically does not reduce it"),
)

VERDICT_SCHEMA = pa.schema(
    [
        ("claim", pa.string()),
        ("route", pa.string()),
        ("evidence", pa.string()),
        ("n_seeds", pa.int64()),
        ("mean_diff_s", pa.float64()),
        ("t_low_s", pa.float64()),
        ("t_high_s", pa.float64()),
        ("boot_low_s", pa.float64()),
        ("boot_high_s", pa.float64()),
        ("verdict", pa.string()),
    ]
)


def verdicts(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """One row per (claim, route, evidence): the interval behind it and the verdict."""
    rows = run_metric(con, "paired_travel_times").to_pylist()
    contexts = {r["context_id"] for r in rows}
    if len(contexts) > 1:
        from pipeline.errors import AcclabError

        raise AcclabError(
            f"the selection holds {len(contexts)} study configurations: verdicts need one"
        )

    def diffs(comparison: str, route: str, cls: str, share: int) -> dict[int, float]:
        return {
            r["seed"]: r["diff_s"]
            for r in rows
            if r["comparison"] == comparison and r["route"] == route
            and r["class"] == cls and r["share_pct"] == share
        }  # fmt: skip

    def mean_a(comparison: str, route: str, cls: str, share: int) -> float:
        values = [
            r["a_s"] for r in rows
            if r["comparison"] == comparison and r["route"] == route
            and r["class"] == cls and r["share_pct"] == share
        ]  # fmt: skip
        return float(np.mean(values)) if values else float("nan")

    shares = sorted({r["share_pct"] for r in rows})
    out: list[dict] = []

    def add(claim: Claim, route: str, evidence: str, d: Iterable[float], verdict_of) -> None:
        values = list(d)
        if not values:
            return
        iv = paired_interval(values)
        out.append(
            dict(
                claim=claim.text, route=route, evidence=evidence, n_seeds=iv.n,
                mean_diff_s=iv.mean, t_low_s=iv.t_low, t_high_s=iv.t_high,
                boot_low_s=iv.boot_low, boot_high_s=iv.boot_high, verdict=verdict_of(iv),
            )
        )  # fmt: skip

    def combined(a: dict[int, float], b: dict[int, float], sign: float) -> list[float]:
        """Per seed a - b (sign 1) or b - a (sign -1), over the seeds both have."""
        return [sign * (a[s] - b[s]) for s in sorted(a.keys() & b.keys())]

    c = {claim.key: claim for claim in CLAIMS}
    for route in ("A", "B"):
        for s in shares:
            add(
                c["acc_reduces"],
                route,
                f"ACC {s} % - 0 %, all vehicles",
                diffs("acc_vs_0", route, "all", s).values(),
                directional,
            )
        for s in shares:
            add(
                c["ordinary_gain"],
                route,
                f"CACC {s} % - 0 %, ordinary vehicles",
                diffs("cacc_vs_0", route, "ordinary", s).values(),
                directional,
            )
        for s in shares:
            for arm, label in (("acc", "ACC"), ("cacc_base", "CACC")):
                add(
                    c["equipped_gain_more"],
                    route,
                    f"{label} {s} %: equipped - ordinary",
                    diffs("equipped_vs_ordinary", route, arm, s).values(),
                    directional,
                )
        for s in shares:
            add(
                c["cacc_beats_acc"],
                route,
                f"CACC - ACC at {s} %, all vehicles",
                diffs("cacc_vs_acc", route, "all", s).values(),
                directional,
            )
        if 25 in shares and 50 in shares:
            # (CACC - ACC at 50 %) - (CACC - ACC at 25 %) < 0: the gain grows from 25 to 50 %
            add(
                c["little_at_25"],
                route,
                "(CACC - ACC) at 50 % minus at 25 %",
                combined(
                    diffs("cacc_vs_acc", route, "all", 50),
                    diffs("cacc_vs_acc", route, "all", 25),
                    1.0,
                ),
                directional,
            )
        if {25, 50, 75} <= set(shares):
            step = {s: diffs("cacc_step", route, "all", s) for s in (25, 50, 75)}
            # steps are T(s) - T(lower) (negative = improvement); the 25->50 step improves
            # most when step50 - step25 < 0 and step50 - step75 < 0
            add(
                c["biggest_25_50"],
                route,
                "step 25->50 minus step 0->25",
                combined(step[50], step[25], 1.0),
                directional,
            )
            add(
                c["biggest_25_50"],
                route,
                "step 25->50 minus step 50->75",
                combined(step[50], step[75], 1.0),
                directional,
            )
        for s in shares:
            margin = EQUIVALENCE_MARGIN * mean_a("extra_vs_base", route, "all", s)
            add(c["extra_no_gain"], route,
                f"CACC extra - base links at {s} % (margin {margin:.0f} s)",
                diffs("extra_vs_base", route, "all", s).values(),
                lambda iv, m=margin: not_below(iv, m))  # fmt: skip
    return pa.Table.from_pylist(out, schema=VERDICT_SCHEMA)


def verdict_summary(table: pa.Table) -> pa.Table:
    """One row per (claim, route): how many pieces of evidence support, contradict or
    cannot tell, and the overall word (supports only if every piece supports)."""
    rows = table.to_pylist()
    keys = list(dict.fromkeys((r["claim"], r["route"]) for r in rows))
    out = []
    for claim, route in keys:
        words = [r["verdict"] for r in rows if (r["claim"], r["route"]) == (claim, route)]
        n = {w: words.count(w) for w in (SUPPORTS, CONTRADICTS, CANNOT_TELL)}
        if n[SUPPORTS] == len(words):
            overall = SUPPORTS
        elif n[CONTRADICTS] and not n[SUPPORTS]:
            overall = CONTRADICTS
        elif n[CONTRADICTS] and n[SUPPORTS]:
            overall = "mixed"
        else:
            overall = CANNOT_TELL if not n[SUPPORTS] else "partly supports"
        n_seeds = min(r["n_seeds"] for r in rows if (r["claim"], r["route"]) == (claim, route))
        out.append(
            {
                "claim": claim, "route": route, "supports": n[SUPPORTS],
                "contradicts": n[CONTRADICTS], "cannot_tell": n[CANNOT_TELL],
                "n_seeds": n_seeds, "verdict": overall,
            }
        )  # fmt: skip
    return pa.Table.from_pylist(
        out,
        schema=pa.schema(
            [("claim", pa.string()), ("route", pa.string()), ("supports", pa.int64()),
             ("contradicts", pa.int64()), ("cannot_tell", pa.int64()),
             ("n_seeds", pa.int64()), ("verdict", pa.string())]
        ),
    )  # fmt: skip
