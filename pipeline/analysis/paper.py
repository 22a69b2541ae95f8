"""The paper's numbers: the one home in the code of every constant Askari et al. print.

Every value cites the table or section it comes from (the paper's own numbering of its
tables, in the order they appear: Table 1 ``tab-micro-notation`` ... Table 7
``tab-travel-times2``). Studies (``pipeline.studies``), tables
(``pipeline.analysis.tables``), figures and the report import them from here; nothing
else spells them out. What belongs to a simulator (which model names a config accepts,
its defaults) lives in the simulator's config and is reached through
``pipeline.run.engines``; this module holds only what the paper states, which the
configs' defaults are checked against in the report (the ``TABLE*`` parameter rows).
"""

from __future__ import annotations

# ---------------------------------------------------------------- section 2 (micro)

# The three car-following models the paper compares, in its column order (Table 3).
MODELS: tuple[str, ...] = ("gipps", "iidm", "helly")
# The two experiments of section 2: a free road, or a red light, ahead of the queue.
EXPERIMENTS: tuple[str, ...] = ("free_road", "red_light")
# The maximal accelerations of Table 3 (m/s^2); 1.5 is Table 1's default.
A_MAX_VALUES: tuple[float, ...] = (0.8, 1.5, 2.5)
DEFAULT_A_MAX_MPS2 = 1.5

# Table 3: vehicles through the first signal in 60 s, (a_max, experiment) -> per MODELS.
TABLE3_ROWS: dict[tuple[float, str], tuple[int, ...]] = {
    (0.8, "free_road"): (23, 20, 20),
    (0.8, "red_light"): (20, 19, 20),
    (1.5, "free_road"): (26, 23, 22),
    (1.5, "red_light"): (22, 21, 21),
    (2.5, "free_road"): (27, 24, 23),
    (2.5, "red_light"): (22, 22, 22),
}
# The same cells by (a_max, experiment, model).
TABLE3: dict[tuple[float, str, str], int] = {
    (a_max, experiment, model): vehicles
    for (a_max, experiment), row in TABLE3_ROWS.items()
    for model, vehicles in zip(MODELS, row, strict=True)
}

# Parameter tables: (label, paper value, JSON path in a run's config).
# Table 1 (tab-micro-notation): car-following defaults.
TABLE1 = (
    ("vehicle length l (m)", 5.0, "$.length_m"),
    ("time step Δt (s)", 0.05, "$.dt_s"),
    ("maximal speed v_max (m/s)", 20.0, "$.v_max_mps"),
    ("maximal acceleration a_max (m/s²)", DEFAULT_A_MAX_MPS2, "$.a_max_mps2"),
    ("desired deceleration b (m/s²)", 2.0, "$.b_mps2"),
    ("minimal gap g_min (m)", 4.0, "$.ordinary.g_min_m"),
    ("reaction time τ (s)", 2.05, "$.ordinary.tau_s"),
)
# Table 2 (tab-model-defaults): IIDM and Helly parameters.
TABLE2 = (
    ("δ1", 8.0, "$.delta1"),
    ("δ2", 4.0, "$.delta2"),
    ("α1 (1/s)", 0.5, "$.alpha1_per_s"),
    ("α2 (1/s²)", 0.25, "$.alpha2_per_s2"),
)

# ---------------------------------------------------------------- section 3 (macro)

# Table 4 (tab-macro-notation): macro-model defaults.
TABLE4 = (
    ("link length Δx (m)", 5.0, "$.dx_m"),
    ("time step Δt (s)", 0.05, "$.dt_s"),
    ("maximal speed v_max (m/s)", 20.0, "$.v_max_mps"),
    ("links N", 240, "$.n_links"),
    ("first signal at link", 50, "$.signal_link"),
)

# ---------------------------------------------------------------- section 4 (ACC/CACC)

# Table 5 (tab-params-per-vehicle-type): τ and g_min per vehicle type.
TABLE5 = (
    ("ordinary τ (s)", 2.05, "$.ordinary.tau_s"),
    ("ordinary g_min (m)", 4.0, "$.ordinary.g_min_m"),
    ("ACC τ (s)", 1.1, "$.acc.tau_s"),
    ("ACC g_min (m)", 3.0, "$.acc.g_min_m"),
    ("CACC τ (s)", 0.8, "$.cacc.tau_s"),
    ("CACC g_min (m)", 3.0, "$.cacc.g_min_m"),
)
# The equipped kinds of section 4.
EQUIPPED_KINDS: tuple[str, ...] = ("acc", "cacc")
# Section 4's penetration rates below 100 % (100 orderings each); with 100 % (one run)
# they make the 72 cases (3 models x 2 experiments x 2 kinds x 6 rates).
PENETRATION_SHARES: tuple[float, ...] = (0.1, 0.25, 0.5, 0.75, 0.9)
ORDERINGS_PER_CASE = 100
# Section 4's ordering argument: 25 % equipped at the head vs 50 % at the tail.
ORDERING_SHARES: tuple[float, ...] = (0.25, 0.5)

# ---------------------------------------------------------------- section 6 (SUMO)

# The penetration rates of the North Bethesda study besides 0 % (Tables 6 and 7).
ARTERIAL_SHARES: tuple[float, ...] = (0.25, 0.5, 0.75)
# The demand period of a run (one hour, s).
ARTERIAL_DURATION_S = 3600.0

# Table 6 (tab-travel-times): mean travel time (s), (share %, class) ->
# (route A ACC, route A CACC, route B ACC, route B CACC).
TABLE6: dict[tuple[int, str], tuple[int, int, int, int]] = {
    (0, "ordinary"): (711, 711, 622, 622),
    (25, "ordinary"): (696, 696, 608, 607),
    (25, "[C]ACC"): (691, 688, 604, 598),
    (25, "all"): (695, 694, 607, 605),
    (50, "ordinary"): (671, 670, 553, 547),
    (50, "[C]ACC"): (665, 646, 539, 523),
    (50, "all"): (671, 658, 546, 535),
    (75, "ordinary"): (661, 646, 526, 516),
    (75, "[C]ACC"): (660, 642, 526, 509),
    (75, "all"): (660, 643, 526, 511),
}

# Table 7 (tab-travel-times2), CACC: mean travel time (s), (share %, class) ->
# (route A original links, A additional links, B original, B additional).
TABLE7: dict[tuple[int, str], tuple[int, int, int, int]] = {
    (25, "ordinary"): (696, 695, 607, 607),
    (25, "[C]ACC"): (688, 686, 598, 599),
    (25, "all"): (694, 693, 605, 605),
    (50, "ordinary"): (670, 672, 547, 548),
    (50, "[C]ACC"): (646, 644, 523, 520),
    (50, "all"): (658, 658, 535, 534),
    (75, "ordinary"): (646, 646, 516, 515),
    (75, "[C]ACC"): (642, 641, 509, 506),
    (75, "all"): (643, 642, 511, 508),
}

# ---------------------------------------------------------------- section 6's claims


def table6_s(route: str, kind: str, share_pct: int, cls: str) -> int:
    """One cell of Table 6 (s): route "A"/"B", kind "acc"/"cacc" (the column), share %,
    class "ordinary", "[C]ACC" or "all"; at 0 % every class is the row (0, ordinary)."""
    row = TABLE6[(0, "ordinary") if share_pct == 0 else (share_pct, cls)]
    return row[{"A": 0, "B": 2}[route] + {"acc": 0, "cacc": 1}[kind]]


def table7_s(route: str, links: str, share_pct: int, cls: str) -> int:
    """One cell of Table 7 (s): route "A"/"B", links "original"/"additional", share %,
    class "ordinary", "[C]ACC" or "all"."""
    row = TABLE7[(share_pct, cls)]
    return row[{"A": 0, "B": 2}[route] + {"original": 0, "additional": 1}[links]]


def _claim_differences() -> dict[tuple[str, str, str, int, int], int]:
    """The paper's own difference (b - a, s) behind each piece of evidence of section 6's
    claims, from the cells of Tables 6 and 7, keyed as the paired differences are
    (``queries/final/paired_travel_times.sql``, ``paired_summary.sql``): (comparison,
    class, route, share % of arm b, share % of arm a). Table 6's CACC column is CACC with
    platoons on the original (base) links: its cells equal Table 7's "original" column."""
    out: dict[tuple[str, str, str, int, int], int] = {}
    shares = [round(s * 100) for s in ARTERIAL_SHARES]
    for route in ("A", "B"):
        gap = {}  # CACC - ACC by share
        step_to = {}  # CACC all at a share minus at the share below
        for lower, s in zip([0, *shares], shares, strict=False):
            # ACC alone: Table 6, (s, all) ACC minus (0 %, ordinary) ACC
            out["acc_vs_0", "all", route, s, 0] = table6_s(route, "acc", s, "all") - table6_s(
                route, "acc", 0, "ordinary"
            )
            # ordinary vehicles: Table 6, (s, ordinary) CACC minus (0 %, ordinary) CACC
            out["cacc_vs_0", "ordinary", route, s, 0] = table6_s(
                route, "cacc", s, "ordinary"
            ) - table6_s(route, "cacc", 0, "ordinary")
            # equipped minus ordinary of one run: Table 6, (s, [C]ACC) minus (s, ordinary)
            for arm, kind in (("acc", "acc"), ("cacc_base", "cacc")):
                out["equipped_vs_ordinary", arm, route, s, s] = table6_s(
                    route, kind, s, "[C]ACC"
                ) - table6_s(route, kind, s, "ordinary")
            # CACC minus ACC: Table 6, (s, all) CACC minus (s, all) ACC
            gap[s] = table6_s(route, "cacc", s, "all") - table6_s(route, "acc", s, "all")
            out["cacc_vs_acc", "all", route, s, s] = gap[s]
            # extra minus base links: Table 7, (s, all) additional minus original
            out["extra_vs_base", "all", route, s, s] = table7_s(
                route, "additional", s, "all"
            ) - table7_s(route, "original", s, "all")
            # the step to s: Table 6, (s, all) CACC minus (the share below, all) CACC
            step_to[s] = table6_s(route, "cacc", s, "all") - table6_s(route, "cacc", lower, "all")
            out["cacc_step", "all", route, s, lower] = step_to[s]
            if lower > 0:  # the changes from the share below (second-order differences)
                out["cacc_vs_acc_change", "all", route, s, lower] = gap[s] - gap[lower]
                out["cacc_step_change", "all", route, s, lower] = step_to[s] - step_to[lower]
    return out


# The paper's differences per piece of evidence (s): e.g. CACC - ACC at 50 %, all vehicles,
# is 658 - 671 = -13 s on route A and 535 - 546 = -11 s on route B (Table 6).
CLAIM_DIFFERENCES_S: dict[tuple[str, str, str, int, int], int] = _claim_differences()
