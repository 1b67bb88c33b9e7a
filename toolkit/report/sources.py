"""Which committed files fill each thesis table of ``results/REPORT.md`` (the only place that names them).

Every path is relative to the results folder (``results/``). When run folders move, change them here and nothing
else: the report reads each run's ``aggregated.csv`` (and ``run.json`` for its metadata), a committed test's
verdicts and the figures named below, and computes no number of its own. A source whose file is absent is shown
as "not reproduced yet".
"""

from __future__ import annotations

from dataclasses import dataclass

from toolkit.evaluation.thesis import (
    OBSTACLE_TABLES,
    TABLE_3_1,
    TABLE_3_4,
    TABLE_3_5,
    TABLE_4_3,
    TABLE_4_4,
    TABLE_4_6,
    TABLE_4_13,
    TABLE_4_13_ROWS,
    TABLE_5_1,
    TABLE_5_2,
    TABLE_5_3,
    TABLE_5_4,
    TABLE_5_5,
    V0_ROWS,
    ThesisTable,
)


@dataclass(frozen=True)
class Ours:
    """One row of ours from a run's ``aggregated.csv``: the rows where ``where`` holds, beside ``thesis_row``.

    ``metrics`` maps the thesis table's metrics this row fills to our metric names (None: every thesis column,
    same name). ``thesis_row`` None is a row the thesis does not have (ours only). ``level`` is the preferred
    CI level; a level without an interval (one training seed) falls back to the episodes. ``estimates`` is the
    aggregated.csv to read where it is not the run's own (one ``toolkit report EXPERIMENT`` aggregated again from
    the run's episodes, e.g. with intervals the run's table predates).
    """

    thesis_row: str | None
    run: str
    where: dict[str, str]
    label: str = ""
    metrics: dict[str, str] | None = None
    level: str = "seeds"
    estimates: str = ""


@dataclass(frozen=True)
class OursMarkdown:
    """One row of ours from a committed markdown table (Table 3.1's totals are in no aggregated.csv)."""

    thesis_row: str
    file: str
    row: str  # the row's first cell in ``file``
    metrics: dict[str, str]  # thesis metric -> the file's column header
    run: str  # the run folder behind the row (its metadata)
    label: str = ""
    ci_note: str = "none in the file"


@dataclass(frozen=True)
class Figure:
    """A committed figure of the table and what it shows."""

    path: str
    caption: str


@dataclass(frozen=True)
class Untestable:
    """A claim of the thesis the committed data cannot test, and why (its verdict: inconclusive)."""

    claim: str
    reason: str


@dataclass(frozen=True)
class Section:
    """One thesis table as one of our settings reproduces it."""

    table: ThesisTable
    setting: str
    ours: tuple[Ours | OursMarkdown, ...]
    tests: tuple[str, ...] = ()  # committed verdict tables (claim | tested | ... | verdict) testing its claims
    claims: tuple[Untestable, ...] = ()  # the thesis's claims the committed data cannot test
    figures: tuple[Figure, ...] = ()
    note: str = ""


REPORT_MD, REPORT_HTML = "REPORT.md", "report.html"  # written into the results folder
STYLES = ("Comfort", "Standard", "Aggressive")


# `toolkit report highway` aggregates every highway run folder again into <report>/aggregated.csv (a row per run
# folder, style, metric and level), with the intervals that respect each quantity's range.
HIGHWAY_REPORT = "highway/report"


def _highway(row: str, run: str, label: str = "", folder: str = "", report: str = HIGHWAY_REPORT) -> Ours:
    """A highway run folder's row (``highway/<folder><run>``), from the highway report's estimates."""
    return Ours(row, f"highway/{folder}{run}", {"run": run}, label, estimates=f"{report}/aggregated.csv")


def _styles(folder: str = "", report: str = HIGHWAY_REPORT) -> tuple[Ours, ...]:
    return tuple(_highway(s, f"{s.lower()}-maneuver", folder=folder, report=report) for s in STYLES)


# Table 4.13's agents: the steering-assist recipe on training seeds 1-3 (docs/findings.md, "The recipe behind the
# headline numbers"); seed 2's skewed and parallel fine-tunes fill the fine-tuned column.
TABLE_4_13_RUNS = "parking/table_4_13"
HEADLINE_RUN, FINETUNED_RUN = "headline-seed{seed}", "{layout}-seed2"  # run folders in TABLE_4_13_RUNS
FINETUNED_FROM_SEED = 2  # the headline agent the skewed and parallel fine-tunes start from
_PARKING = f"{TABLE_4_13_RUNS}/{HEADLINE_RUN}"
_FINETUNED = f"{TABLE_4_13_RUNS}/{FINETUNED_RUN}"
PARKING_SEEDS = (1, 2, 3)
_BASELINE = {"baseline_success_pct": "success_pct"}

TABLE_4_13_OURS: tuple[Ours, ...] = (
    *(Ours(TABLE_4_13_ROWS["perpendicular"], _PARKING.format(seed=s) + "-stochastic-eval",
           {"layout_eval": "perpendicular"}, f"seed {s}, sampled actions (headline)", _BASELINE)
      for s in PARKING_SEEDS),
    *(Ours(TABLE_4_13_ROWS[layout], _PARKING.format(seed=s) + "-eval", {"layout_eval": layout},
           f"seed {s}, greedy", _BASELINE)
      for layout in TABLE_4_13_ROWS for s in PARKING_SEEDS),
    *(Ours(TABLE_4_13_ROWS[layout], _FINETUNED.format(layout=layout), {"layout_eval": layout},
           f"seed {FINETUNED_FROM_SEED} fine-tuned 1M steps, greedy", {"finetuned_success_pct": "success_pct"})
      for layout in ("skewed", "parallel")),
)

# §4.1.1's planner tables: Hybrid A* (`toolkit plan`) on the learned agent's test episodes of the garage and the final
# obstacle level, 1000 episodes each; the DRL rows need §4.1's trainings (not run at the thesis's budgets).
HYBRID_ASTAR = "parking/hybrid_astar"
_NO_DRL = "the DRL agent is not trained (no committed run)"
_NO_GARAGE_DRL = "the garage's DRL agents are not trained (no committed run)"
# The planner runs (in HYBRID_ASTAR) whose cell sizes the claims of Tables 4.4 and 4.6 compare: the thesis's, 1.2 m.
PLANNER_CLAIM_RUNS = {TABLE_4_4.number: ("garage-cell0.25", "garage-cell1.2"),
                      TABLE_4_6.number: ("obstacles6-cell0.5", "obstacles6-cell1.2")}


def _planner(row: str | None, run: str, layout: str, label: str) -> Ours:
    return Ours(row, f"{HYBRID_ASTAR}/{run}", {"layout_eval": layout}, label, level="episodes")


# RAFT for parking (§5.2): the run folders of every adversary reward (and ω, and seed) under adversarial/raft/ are
# pooled by `toolkit report raft` into adversarial/raft/report/aggregated.csv (a row per table, assist mode and
# table row, named as the thesis's rows; CIs over all the seeds' episodes); V as the thesis's, without its assist.
RAFT = "adversarial/raft"
RAFT_1M = "adversarial/raft-1m"  # the pre-registered 5x budget: -R_V and RAFT, 1M adversary steps, seed 0
_RAFT_1M_ADVERSARIES = ("Baseline (-R_V)", "Proposed (-R_V + R_rs)")  # Table 5.4's rows the 1M variant trained
_RAFT_SETTING = "RAFT for parking, V without its brake assist"
_RAFT_1M_SETTING = "RAFT for parking, adversaries trained 1M steps (the pre-registered variant, seed 0), V without " \
                   "its brake assist"
_V0 = "(one V0: the same episodes in every seed, so no spread)"
# Beyond the thesis: V re-trained a fixed 200k steps against the committed 1M-step -R_V adversary (seed 0), without
# and with the forgetting guard, on phase-2 seeds 0-2; each guarded run re-attacks the hardened V (docs/findings.md,
# "The guard that keeps the random streams"). The unguarded twins: raft-guard/unguarded (seed 0, its V alone over
# 10,000 episodes in raft-guard/static-10k/unguarded) and raft-retrain/baseline-seed<k>.
RAFT_GUARD = "adversarial/raft-guard"
_GUARD_SEEDS = (0, 1, 2)
_RAFT_GUARD_SETTING = ("RAFT for parking, V re-trained 200k steps against the 1M-step −R_V adversary (seed 0), "
                       "without and with the forgetting guard, phase-2 seeds 0-2, V {assist} its brake assist")


def _guarded(row: str | None, run: str, column: str, label: str, assist: str = "off") -> Ours:
    return Ours(row, f"{RAFT_GUARD}/{run}", {"column": column, "assist": assist}, label, level="episodes")


def _guard_seeds_5_2(assist: str) -> Section:
    """Table 5.2 for V0 and the victims re-trained without and with the guard, per phase-2 seed, each alone."""
    def row(run: str, column: str, label: str, guarded: bool) -> Ours:  # unguarded: the thesis's procedure
        return Ours(None if guarded else "Baseline", run, {"column": column, "assist": assist}, label,
                    level="episodes")

    rows = []
    for seed in _GUARD_SEEDS:
        rows += [row(f"{RAFT_GUARD}/static-10k/unguarded" if seed == 0 else f"{RAFT_RETRAIN}/baseline-seed{seed}",
                     "Pre-trained" if seed == 0 else "Re-trained", f"seed {seed}, without the guard", False),
                 row(f"{RAFT_GUARD}/guarded-seed{seed}", "Re-trained", f"seed {seed}, with the guard", True)]
    return Section(
        TABLE_5_2, _RAFT_GUARD_SETTING.format(assist="with" if assist == "on" else "without"),
        (_guarded(V0_ROWS[TABLE_5_2.number], "static-10k/v0", "Pre-trained", "V0", assist), *rows),
        note="Each victim alone over 10,000 episodes, as the thesis; the same command but for the guard in each pair; "
             "the fine-tunes ran their full budget (the 70% stop rule off: V0 is above it against this adversary)."
             + (" V is trained and guarded with its assist on." if assist == "on" else ""),
    )


# The file of each table's tested claims in a `toolkit report raft` folder.
RAFT_CLAIMS_FILES = {TABLE_5_2.number: "claims.md", **{t.number: f"table_{t.number.replace('.', '_')}_claims.md"
                                                       for t in (TABLE_5_3, TABLE_5_4, TABLE_5_5)}}


def _raft(table: ThesisTable, row: str, label: str = "", folder: str = RAFT, assist: str = "off") -> Ours:
    """A row of ``toolkit report raft``'s pooled estimates, V without its assist (or ``assist`` "on")."""
    return Ours(row, f"{folder}/report", {"table": table.number, "row": row, "assist": assist}, label,
                level="episodes")


# Beyond the committed grid: V re-trained a fixed 200k steps against each 1M-step adversary of raft-1m, one folder
# per phase-2 seed, alone over 10,000 episodes (docs/findings.md, "Table 5.2's comparison"); pooled by
# `toolkit report raft` into raft-retrain/report/.
RAFT_RETRAIN = "adversarial/raft-retrain"
_RAFT_RETRAIN_SETTING = ("RAFT for parking, V re-trained 200k steps against each 1M-step adversary, phase-2 seeds "
                         "0-2, V {assist} its brake assist")


def _retrained(table: ThesisTable, assist: str) -> Section:
    """Table 5.2 (V alone) or 5.3 (V against the adversary it was re-trained against) from raft-retrain."""
    first = V0_ROWS[table.number]
    rows = (_raft(table, first, f"V0 {_V0}", RAFT_RETRAIN, assist),
            *(_raft(table, r, "", RAFT_RETRAIN, assist) for r in table.rows if r != first))
    again = tuple(_raft(table, f"Re-trained vs its {a} A (ours only)", "", RAFT_RETRAIN, assist)
                  for a in _RAFT_1M_ADVERSARIES) if table is TABLE_5_3 else ()
    return Section(
        table, _RAFT_RETRAIN_SETTING.format(assist="with" if assist == "on" else "without"), (*rows, *again),
        tests=(f"{RAFT_RETRAIN}/report/{RAFT_CLAIMS_FILES[table.number]}",),
        note="Static ODD: 10,000 episodes per victim and seed, as the thesis; the fine-tunes ran their full budget "
             "(the 70% stop rule off)."
        if table is TABLE_5_2 else "1,000 episodes per seed against the seed-0 1M-step adversary.",
    )


_TABLE_3_1 = {"collided_total": "collisions", "km_travelled_total": "km travelled"}  # highway_report's headers
# Table 5.1's run (its seeds' cycles and evaluations); `toolkit report adversarial` aggregates its episodes again
# into report/aggregated.csv, with the intervals that respect each quantity's range, and tests its claims.
TABLE_5_1_RUN = "adversarial/table_5_1"


def _table_5_1(row: str | None, victim: str, label: str = "") -> Ours:
    return Ours(row, TABLE_5_1_RUN, {"victim": victim}, label, estimates=f"{TABLE_5_1_RUN}/report/aggregated.csv")


SECTIONS: tuple[Section, ...] = (
    Section(
        TABLE_3_1, "standard style, maneuver-level vs low-level actions, default executor",
        (OursMarkdown("High-level DM agent", "highway/report/table_3_1.md", "High-level DM agent", _TABLE_3_1,
                      "highway/standard-maneuver", ci_note="none in the file (mean over seeds of per-seed totals)"),
         OursMarkdown("Low-level agent [16]", "highway/report/table_3_1.md", "Low-level agent", _TABLE_3_1,
                      "highway/standard-low-level", ci_note="none (one training seed)")),
        tests=(f"{HIGHWAY_REPORT}/table_3_1_claims.md",),
        note="Ours are totals over 1000 episodes per seed (the thesis does not say over how many episodes), so "
             "km travelled is not comparable in size.",
    ),
    Section(
        TABLE_3_4, "default executor (overtake checked by the ACC)", _styles(),
        tests=(f"{HIGHWAY_REPORT}/style_ordering.md",),
        figures=(Figure("highway/report/table_3_4_bars.png",
                        "Table 3.4: our mean and 95% CI over training seeds per style, the thesis's as diamonds"),
                 Figure("highway/report/fig_3_5_training_curves.png", "Fig. 3.5: training curves per style")),
    ),
    Section(
        TABLE_3_4, "overtake unchecked, as the thesis's behavior executor",
        _styles("rightmost_assist/", f"{HIGHWAY_REPORT}/rightmost_assist"),
        tests=(f"{HIGHWAY_REPORT}/rightmost_assist/style_ordering.md",),
        figures=(Figure("highway/report/rightmost_assist/table_3_4_bars.png",
                        "Table 3.4, overtake unchecked: our mean and 95% CI over training seeds per style"),),
    ),
    Section(
        TABLE_3_5, "default executor; comfort and aggressive fine-tuned from standard",
        (_highway("Comfort", "comfort-maneuver-curriculum"),
         _highway("Standard", "standard-maneuver", "the from-scratch standard agent"),
         _highway("Aggressive", "aggressive-maneuver-curriculum")),
        tests=(f"{HIGHWAY_REPORT}/table_3_5_claims.md",),
    ),
    Section(
        TABLE_4_3, "the garage's DRL agents (toolkit parking --layout garage), not trained at the thesis's budgets",
        (),
        claims=(Untestable("Ten training lots through the two-stage curriculum park better than one lot (94 vs 50%).",
                           _NO_GARAGE_DRL),
                Untestable("Without the curriculum the ten-lot agent does not learn (0% after 80M steps, §4.1.1's "
                           "text).", _NO_GARAGE_DRL)),
        note="The garage env, its curriculum and the test table run (docs/findings.md, \"Garage and obstacle "
             "layouts\"); only 0.1M-step pilots were trained. The camera agent (--observation camera) is built, "
             "not trained.",
    ),
    Section(
        TABLE_4_4, "Hybrid A* in the garage (toolkit plan, 1000 test episodes); the DRL agent not trained yet",
        (_planner("Hybrid A*", PLANNER_CLAIM_RUNS[TABLE_4_4.number][0], "garage", "25 cm cells, as the thesis"),
         _planner(None, "garage-cell0.5", "garage", "0.5 m cells"),
         _planner(None, PLANNER_CLAIM_RUNS[TABLE_4_4.number][1], "garage", "1.2 m cells")),
        tests=(f"{HYBRID_ASTAR}/report/table_4_4_claims.md",),
        claims=(Untestable("The DRL agent reaches the target more often than Hybrid A* (94 vs 85%) with 25% fewer "
                           "gear inversions.", _NO_DRL),),
        figures=(Figure(f"{HYBRID_ASTAR}/figures/garage/figures/episode1000000.png",
                        "Hybrid A* in the garage (25 cm cells), the first test episode: the plan dotted, the driven "
                        "path solid (reverse dashed), the car's footprints"),),
        note="1000 episodes (the thesis: 100); planning times on this 2-core machine, the thesis's on a Xeon W2223. "
             "Our garage is a reconstruction of the Unity scene (docs/parking.md).",
    ),
    Section(
        TABLE_4_6, "Hybrid A* at the final obstacle level, 6 obstacles (toolkit plan, 1000 test episodes); the DRL "
        "agent not trained yet",
        (_planner("Hybrid A*", PLANNER_CLAIM_RUNS[TABLE_4_6.number][0], "obstacles", "0.5 m cells, as the thesis"),
         _planner(None, PLANNER_CLAIM_RUNS[TABLE_4_6.number][1], "obstacles", "1.2 m cells")),
        tests=(f"{HYBRID_ASTAR}/report/table_4_6_claims.md",),
        claims=(Untestable("Hybrid A* slightly outperforms the DRL agent (99 vs 98%).", _NO_DRL),),
        figures=(Figure(f"{HYBRID_ASTAR}/figures/obstacles/figures/episode1000000.png",
                        "Hybrid A* at obstacle level 6 (0.5 m cells), the first test episode"),),
        note="1000 episodes (the thesis: 100); our obstacle field is a reconstruction (docs/parking.md).",
    ),
    *(Section(table, f"the agent trained up to {n} obstacles (toolkit parking --layout obstacles), not trained yet", (),
              note="The levels, their curriculum and the test table run; only level-0 pilots of 1M steps were "
                   "trained (docs/findings.md, \"Eq. (4.4)'s crash incentive\").")
      for n, table in OBSTACLE_TABLES.items()),
    Section(
        TABLE_4_13, "this toolkit's parking recipe (10 km/h, 10 m lidar, route input, steering brake assist)",
        TABLE_4_13_OURS,
        tests=(f"{TABLE_4_13_RUNS}/report/claims.md",),
        figures=tuple(Figure(f"{TABLE_4_13_RUNS}/report/fig_4_14_headline-seed{s}_seed{s}.png",
                             f"Fig. 4.14: success and collision rate over the seed-{s} agent's dense-lot "
                             "fine-tune (its last 4M of 10M steps)") for s in PARKING_SEEDS),
        note="One training seed per run folder, so the CI is over its 1000 episodes (Wilson), not over seeds. "
             "See docs/findings.md for the recipe, none of which is in the thesis.",
    ),
    Section(
        TABLE_5_1, "victim: the overtake-unchecked standard agent, one per training seed",
        (*(_table_5_1(r, r) for r in TABLE_5_1.rows),
         _table_5_1(None, "Re-trained vs re-attack", "Re-trained vs re-attack")),
        tests=(f"{TABLE_5_1_RUN}/report/claims.md",),
        figures=(Figure("adversarial/table_5_1/report/figures/space_time_seed1000000.png",
                        "An adversarial episode: the cars' lanes and positions over time"),),
    ),
    Section(
        TABLE_5_2, _RAFT_SETTING,
        (_raft(TABLE_5_2, V0_ROWS[TABLE_5_2.number], f"V before re-training {_V0}"),
         *(_raft(TABLE_5_2, row) for row in TABLE_5_2.rows if row != V0_ROWS[TABLE_5_2.number])),
        tests=(f"{RAFT}/report/{RAFT_CLAIMS_FILES[TABLE_5_2.number]}",),
        note="The re-trained victims' fine-tunes stopped at their first window (V0 is above the 70% rule), so they "
             "are nearly V0: the claim's test here cannot show a difference; see the raft-retrain section.",
    ),
    Section(
        TABLE_5_3, _RAFT_SETTING,
        (_raft(TABLE_5_3, V0_ROWS[TABLE_5_3.number], f"V alone {_V0}"),
         *(_raft(TABLE_5_3, row) for row in TABLE_5_3.rows if row != V0_ROWS[TABLE_5_3.number])),
        tests=(f"{RAFT}/report/{RAFT_CLAIMS_FILES[TABLE_5_3.number]}",),
    ),
    Section(
        TABLE_5_4, _RAFT_SETTING, tuple(_raft(TABLE_5_4, row) for row in TABLE_5_4.rows),
        tests=(f"{RAFT}/report/{RAFT_CLAIMS_FILES[TABLE_5_4.number]}",),
    ),
    Section(
        TABLE_5_3, _RAFT_1M_SETTING,
        tuple(_raft(TABLE_5_3, row, folder=RAFT_1M) for row in TABLE_5_3.rows if row != V0_ROWS[TABLE_5_3.number]),
        note="V before any fine-tune alone is the 200k-step setting's Base ODD row (the same V0 and lots).",
    ),
    Section(
        TABLE_5_4, _RAFT_1M_SETTING,
        tuple(_raft(TABLE_5_4, row, folder=RAFT_1M) for row in _RAFT_1M_ADVERSARIES),
        tests=(f"{RAFT_1M}/report/{RAFT_CLAIMS_FILES[TABLE_5_4.number]}",),
    ),
    Section(
        TABLE_5_5, _RAFT_SETTING, tuple(_raft(TABLE_5_5, w) for w in TABLE_5_5.rows),
        tests=(f"{RAFT}/report/{RAFT_CLAIMS_FILES[TABLE_5_5.number]}",),
    ),
    _guard_seeds_5_2("off"),
    _guard_seeds_5_2("on"),
    Section(
        TABLE_5_3, _RAFT_GUARD_SETTING.format(assist="without"),
        (_guarded("Baseline Adversarial", "unguarded", "Pre-trained vs A", "V0 vs the 1M-step −R_V adversary"),
         _guarded(None, "unguarded", "Re-trained vs A", "seed 0, re-trained without the guard, vs the same adversary"),
         *(_guarded(None, f"guarded-seed{seed}", column, f"seed {seed}, re-trained with the guard, {what}")
           for seed in _GUARD_SEEDS for column, what in (
               ("Re-trained vs A", "vs the same adversary"),
               ("Re-trained vs re-attack", "vs a fresh −R_V adversary (200k steps)")))),
    ),
    *(_retrained(table, assist) for table in (TABLE_5_2, TABLE_5_3) for assist in ("on", "off")),
)
