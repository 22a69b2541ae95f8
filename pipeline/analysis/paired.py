"""Paired intervals, power and verdicts for the SUMO study: does this study support the paper?

Input: ``paired_summary.sql`` (the same-seed differences of ``paired_travel_times.sql``
grouped in SQL, one row per comparison, share, route and class, with the seeds' differences
in seed order). For every group this module adds, with the one statistics module
(:mod:`pipeline.analysis.stats`, SciPy), two 95 % intervals of the mean difference over the
seeds: the paired t interval and a percentile bootstrap (10 000 resamples, fixed generator
seed, so the same data give the same interval).

The verdict table states for each of the paper's claims on travel time (section 6, Tables 6
and 7) whether the study *supports* it, *contradicts* it, or *cannot tell* at this n. The
claims are declared once, in :data:`CLAIMS`: each names its evidence (a comparison, class
and share of ``paired_summary``), the side of a threshold the claim puts the difference on
and the threshold (0 s, or minus a margin of 2 % of arm a's mean for "practically does not
reduce"). A piece of evidence supports its claim when both intervals lie on the claimed
side of the threshold, contradicts it when both lie on the other side, and cannot tell
otherwise (with fewer than two seeds there is no interval: cannot tell, n = 1).

Every verdict carries its power (two-sided paired t test at 5 %, 80 % power, from the
observed sd of the paired differences; :mod:`pipeline.analysis.stats`):

- ``mdd_s``: the minimum difference the study detects at its n;
- ``paper_diff_s``: the paper's own difference for that evidence (Tables 6 and 7,
  :data:`pipeline.analysis.paper.CLAIM_DIFFERENCES_S`; the published, rescaled values);
  ``paper_effect_s``: the same measured from the claim's threshold ``threshold_s`` (for a
  directional claim the paper's difference itself; for "practically does not reduce" its
  distance above minus the margin): the effect the study must resolve;
- ``seeds_needed``: the seeds at which the paired t test resolves ``paper_effect_s`` with
  80 % power (None: the paper's effect is 0, or more than a million seeds);
  ``power_at_paper``: that power at the study's n;
- ``tost_p``: the equivalence test of the difference, two one-sided t tests at
  ± ``tost_bound_s`` (5 % each): the paper's difference, or for "practically does not
  reduce" the margin. p < 0.05 shows that the difference is smaller than the paper's
  (within the margin);
- ``reason``: why the verdict is what it is: ``resolved`` (supports or contradicts); for
  cannot tell ``smaller than the paper's`` / ``within the margin`` (the equivalence test
  holds), ``underpowered`` (the paper's effect needs more seeds than the study has), ``not
  resolved`` (the study has the power for the paper's effect, yet neither a side nor
  equivalence is shown), ``paper's difference 0`` (nothing to resolve) or ``one seed``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import duckdb
import pyarrow as pa

from pipeline.analysis import paper, stats
from pipeline.analysis.stats import Interval, paired_interval
from pipeline.errors import AcclabError
from pipeline.sql.loader import run_metric

LEVEL = stats.LEVEL
EQUIVALENCE_MARGIN = 0.02  # "practically no reduction": within 2 % of the reference mean
TOLERANCE_S = 1e-6  # differences this small are round-off, not evidence

SUPPORTS, CONTRADICTS, CANNOT_TELL = "supports", "contradicts", "cannot tell"
BELOW, ABOVE = "below", "above"  # the side of the threshold a claim puts the difference on

# the reasons of a verdict (column ``reason``)
RESOLVED = "resolved"
SMALLER = "smaller than the paper's"
WITHIN_MARGIN = "within the margin"
UNDERPOWERED = "underpowered"
NOT_RESOLVED = "not resolved"
PAPER_ZERO = "paper's difference 0"
ONE_SEED = "one seed"
NO_PAPER = "no paper value"


# ---------------------------------------------------------------- intervals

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
        ("mdd_s", pa.float64()),
    ]
)


def _groups(con: duckdb.DuckDBPyConnection) -> list[dict[str, Any]]:
    """The rows of ``paired_summary`` (grouped and sorted in SQL)."""
    return run_metric(con, "paired_summary").to_pylist()


def _mdd(iv: Interval) -> float | None:
    return None if iv.sd is None else stats.minimum_detectable_difference(iv.sd, iv.n)


def paired_intervals(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """One row per (comparison, context, share, route, class) of ``paired_summary``: n,
    the mean difference (b - a), both 95 % intervals and the minimum detectable
    difference at n (80 % power, 5 % two-sided)."""
    out = []
    for g in _groups(con):
        iv = paired_interval(g["diffs_s"])
        out.append(
            {
                **{k: g[k] for k in ("comparison", "context_id", "share_pct", "share_a_pct",
                                     "route", "class", "n_seeds", "mean_a_s")},
                "mean_diff_s": iv.mean, "sd_diff_s": iv.sd, "t_low_s": iv.t_low,
                "t_high_s": iv.t_high, "boot_low_s": iv.boot_low, "boot_high_s": iv.boot_high,
                "mdd_s": _mdd(iv),
            }
        )  # fmt: skip
    return pa.Table.from_pylist(out, schema=INTERVAL_SCHEMA)


# ---------------------------------------------------------------- verdict rules


def decide(iv: Interval, side: str, threshold: float = 0.0) -> str:
    """The verdict on "the difference lies ``side`` (below/above) ``threshold``": supports
    when both intervals lie on that side, contradicts when both lie on the other."""
    if iv.t_low is None or iv.boot_low is None:
        return CANNOT_TELL
    low, high = min(iv.t_low, iv.boot_low), max(iv.t_high, iv.boot_high)
    below = high < threshold - TOLERANCE_S
    above = low > threshold + TOLERANCE_S
    if below or above:
        return SUPPORTS if below == (side == BELOW) else CONTRADICTS
    return CANNOT_TELL


def directional(iv: Interval, *, below: float = 0.0) -> str:
    """Verdict on the claim "the difference is below ``below``" from both intervals."""
    return decide(iv, BELOW, below)


def not_below(iv: Interval, margin: float) -> str:
    """Verdict on "the difference is not below -margin" (no practical reduction)."""
    return decide(iv, ABOVE, -margin)


# ---------------------------------------------------------------- the claims


@dataclass(frozen=True)
class Evidence:
    """One piece of evidence for a claim: the groups of ``paired_summary`` with this
    comparison and class (at every share of the study, or at ``share_pct`` only, against
    ``share_a_pct``), and the side of the threshold the claim puts their difference on.
    ``label`` is formatted with ``share`` and ``margin`` (s)."""

    comparison: str
    cls: str
    label: str
    side: str = BELOW
    share_pct: int | None = None
    share_a_pct: int | None = None


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims (section 6) and its evidence. With ``margin`` the
    threshold is minus that share of arm a's mean (``practically does not reduce``), else
    0 s; ``needs_shares``: the shares the study must have for the evidence to exist."""

    key: str
    text: str  # the paper's claim, in short
    evidence: tuple[Evidence, ...]
    margin: float | None = None
    needs_shares: tuple[int, ...] = ()


CLAIMS: tuple[Claim, ...] = (
    Claim(
        "acc_reduces", "ACC alone reduces travel time (vs 0 %)",
        (Evidence("acc_vs_0", "all", "ACC {share} % - 0 %, all vehicles"),),
    ),
    Claim(
        "ordinary_gain", "ordinary vehicles gain too (CACC vs 0 %, ordinary class)",
        (Evidence("cacc_vs_0", "ordinary", "CACC {share} % - 0 %, ordinary vehicles"),),
    ),
    Claim(
        "equipped_gain_more", "[C]ACC vehicles gain more than ordinary ones (same run)",
        (Evidence("equipped_vs_ordinary", "acc", "ACC {share} %: equipped - ordinary"),
         Evidence("equipped_vs_ordinary", "cacc_base", "CACC {share} %: equipped - ordinary")),
    ),
    Claim(
        "cacc_beats_acc", "CACC with platoons beats ACC (same share)",
        (Evidence("cacc_vs_acc", "all", "CACC - ACC at {share} %, all vehicles"),),
    ),
    Claim(
        "little_at_25", "CACC gains over ACC less at 25 % than at 50 %",
        # (CACC - ACC at 50 %) - (CACC - ACC at 25 %) < 0: the gain grows from 25 to 50 %
        (Evidence("cacc_vs_acc_change", "all", "(CACC - ACC) at 50 % minus at 25 %",
                  share_pct=50, share_a_pct=25),),
        needs_shares=(25, 50),
    ),
    Claim(
        "biggest_25_50", "the biggest CACC improvement is from 25 to 50 %",
        # steps are T(share) - T(share below) (negative: an improvement); the step to 50 %
        # improves most when it is below the step to 25 % and the step to 75 % above it
        (Evidence("cacc_step_change", "all", "step 25->50 minus step 0->25",
                  share_pct=50, share_a_pct=25),
         Evidence("cacc_step_change", "all", "step 50->75 minus step 25->50", side=ABOVE,
                  share_pct=75, share_a_pct=50)),
        needs_shares=(25, 50, 75),
    ),
    Claim(
        "extra_no_gain", "platooning on the extra links practically does not reduce it",
        (Evidence("extra_vs_base", "all",
                  "CACC extra - base links at {share} % (margin {margin:.0f} s)", side=ABOVE),),
        margin=EQUIVALENCE_MARGIN,
    ),
)  # fmt: skip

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
        ("sd_diff_s", pa.float64()),
        ("threshold_s", pa.float64()),
        ("mdd_s", pa.float64()),
        ("paper_diff_s", pa.float64()),
        ("paper_effect_s", pa.float64()),
        ("tost_bound_s", pa.float64()),
        ("power_at_paper", pa.float64()),
        ("seeds_needed", pa.int64()),
        ("tost_p", pa.float64()),
        ("reason", pa.string()),
    ]
)


def _power(iv: Interval, verdict: str, paper_diff: float | None, margin: float | None) -> dict:
    """The power columns of one verdict (see the module docstring)."""
    threshold = 0.0 if margin is None else -margin
    effect = None if paper_diff is None else paper_diff - threshold
    bound = margin if margin is not None else None if paper_diff is None else abs(paper_diff)
    row: dict[str, Any] = {
        "sd_diff_s": iv.sd, "threshold_s": threshold, "paper_diff_s": paper_diff,
        "paper_effect_s": effect, "tost_bound_s": bound, "mdd_s": None,
        "power_at_paper": None, "seeds_needed": None, "tost_p": None,
    }  # fmt: skip
    if iv.sd is None:
        return {**row, "reason": ONE_SEED}
    row["mdd_s"] = stats.minimum_detectable_difference(iv.sd, iv.n)
    if effect is not None and effect != 0:
        row["power_at_paper"] = stats.paired_t_power(effect, iv.sd, iv.n)
        row["seeds_needed"] = stats.seeds_needed(effect, iv.sd)
    if bound is not None and bound > 0:
        row["tost_p"] = stats.tost_p(iv.mean, iv.sd, iv.n, bound)
    if verdict != CANNOT_TELL:
        reason = RESOLVED
    elif effect is None:
        reason = NO_PAPER
    elif row["tost_p"] is not None and row["tost_p"] < stats.ALPHA:
        reason = SMALLER if margin is None else WITHIN_MARGIN
    elif effect == 0:
        reason = PAPER_ZERO
    elif row["seeds_needed"] is None or row["seeds_needed"] > iv.n:
        reason = UNDERPOWERED
    else:
        reason = NOT_RESOLVED
    return {**row, "reason": reason}


def verdicts(con: duckdb.DuckDBPyConnection) -> pa.Table:
    """One row per (claim, route, evidence): the intervals behind it, the verdict, and its
    power (minimum detectable difference, the paper's effect, seeds needed, equivalence
    test, reason)."""
    groups = _groups(con)
    contexts = {g["context_id"] for g in groups}
    if len(contexts) > 1:
        raise AcclabError(
            f"the selection holds {len(contexts)} study configurations: verdicts need one"
        )
    by_key = {
        (g["comparison"], g["class"], g["route"], g["share_pct"], g["share_a_pct"]): g
        for g in groups
    }
    shares = sorted({g["share_pct"] for g in groups})
    # the paper's claims are about its routes A and B: judged there when the scenario labels
    # them; on any other scenario, every route group it has (its O-D pairs, or 'all' when it
    # has no route grouping)
    present = {g["route"] for g in groups}
    routes = [r for r in ("A", "B") if r in present] or sorted(present)
    out: list[dict[str, Any]] = []
    for route in routes:
        for claim in CLAIMS:
            if not set(claim.needs_shares) <= set(shares):
                continue
            for share in shares:
                for ev in claim.evidence:
                    if ev.share_pct is not None and ev.share_pct != share:
                        continue
                    out.extend(_evidence_rows(claim, ev, route, share, by_key))
    return pa.Table.from_pylist(out, schema=VERDICT_SCHEMA)


def _evidence_rows(
    claim: Claim, ev: Evidence, route: str, share: int, by_key: dict[tuple, dict[str, Any]]
) -> list[dict[str, Any]]:
    """The verdict rows of one piece of evidence at one share (none, or one per share of
    arm a: ``share_a_pct`` given, or the single one the comparison pairs with)."""
    rows = []
    for (comparison, cls, r, s, share_a), g in by_key.items():
        if (comparison, cls, r, s) != (ev.comparison, ev.cls, route, share):
            continue
        if ev.share_a_pct is not None and share_a != ev.share_a_pct:
            continue
        iv = paired_interval(g["diffs_s"])
        margin = None if claim.margin is None else claim.margin * g["mean_a_s"]
        threshold = 0.0 if margin is None else -margin
        verdict = decide(iv, ev.side, threshold)
        paper_diff = paper.CLAIM_DIFFERENCES_S.get((comparison, cls, route, share, share_a))
        rows.append(
            {
                "claim": claim.text, "route": route,
                "evidence": ev.label.format(share=share, margin=margin or 0.0),
                "n_seeds": iv.n, "mean_diff_s": iv.mean, "t_low_s": iv.t_low,
                "t_high_s": iv.t_high, "boot_low_s": iv.boot_low, "boot_high_s": iv.boot_high,
                "verdict": verdict,
                **_power(iv, verdict, None if paper_diff is None else float(paper_diff),
                         margin),
            }
        )  # fmt: skip
    return rows


# the columns of the verdict table a terminal shows (the JSON and CSV outputs hold all)
VERDICT_BRIEF_COLUMNS: tuple[str, ...] = (
    "route", "evidence", "n_seeds", "mean_diff_s", "verdict", "mdd_s", "paper_diff_s",
    "seeds_needed", "tost_p", "reason",
)  # fmt: skip


SUMMARY_SCHEMA = pa.schema(
    [
        ("claim", pa.string()),
        ("route", pa.string()),
        ("supports", pa.int64()),
        ("contradicts", pa.int64()),
        ("cannot_tell", pa.int64()),
        ("n_seeds", pa.int64()),
        ("verdict", pa.string()),
        ("mdd_s", pa.float64()),
        ("seeds_needed", pa.int64()),
        ("reason", pa.string()),
    ]
)


def verdict_summary(table: pa.Table) -> pa.Table:
    """One row per (claim, route): how many pieces of evidence support, contradict or
    cannot tell, the overall word (supports only if every piece supports), the largest
    minimum detectable difference over the pieces, the most seeds an underpowered piece
    needs for the paper's effect, and the reasons of the pieces that cannot tell."""
    rows = table.to_pylist()
    keys = list(dict.fromkeys((r["claim"], r["route"]) for r in rows))
    out = []
    for claim, route in keys:
        members = [r for r in rows if (r["claim"], r["route"]) == (claim, route)]
        words = [r["verdict"] for r in members]
        n = {w: words.count(w) for w in (SUPPORTS, CONTRADICTS, CANNOT_TELL)}
        if n[SUPPORTS] == len(words):
            overall = SUPPORTS
        elif n[CONTRADICTS] and not n[SUPPORTS]:
            overall = CONTRADICTS
        elif n[CONTRADICTS] and n[SUPPORTS]:
            overall = "mixed"
        else:
            overall = CANNOT_TELL if not n[SUPPORTS] else "partly supports"
        mdds = [r["mdd_s"] for r in members if r["mdd_s"] is not None]
        needed = [
            r["seeds_needed"] for r in members
            if r["reason"] == UNDERPOWERED and r["seeds_needed"] is not None
        ]  # fmt: skip
        open_reasons = [r["reason"] for r in members if r["verdict"] == CANNOT_TELL]
        counts = dict.fromkeys(open_reasons, 0)
        for reason in open_reasons:
            counts[reason] += 1
        out.append(
            {
                "claim": claim, "route": route, "supports": n[SUPPORTS],
                "contradicts": n[CONTRADICTS], "cannot_tell": n[CANNOT_TELL],
                "n_seeds": min(r["n_seeds"] for r in members), "verdict": overall,
                "mdd_s": max(mdds) if mdds else None,
                "seeds_needed": max(needed) if needed else None,
                "reason": "; ".join(f"{c} {reason}" for reason, c in counts.items())
                or RESOLVED,
            }
        )  # fmt: skip
    return pa.Table.from_pylist(out, schema=SUMMARY_SCHEMA)
