"""The claims of Tables 4.4 and 4.6 about Hybrid A*'s cell size (§4.1.1's text: coarser cells plan faster but
reach the target less often), tested on the committed ``toolkit plan`` runs: one run per cell size, so each side is
that run's episodes. The claims about the DRL agent need its training, not run yet."""

from __future__ import annotations

from pathlib import Path

from toolkit.errors import ToolkitError
from toolkit.evaluation.aggregate import claim_values
from toolkit.evaluation.stats import claim_row, claims_markdown
from toolkit.evaluation.thesis import TABLE_4_4, TABLE_4_6
from toolkit.experiments.common import collect_episodes
from toolkit.report.inputs import results_folder
from toolkit.report.sources import PLANNER_CLAIM_RUNS

EPISODES = "eval*/*/chunk*"  # a plan run's evaluation chunks (toolkit.experiments.plan)
# Per table: the claim, the cell sizes compared (the thesis's, 1.2 m), and per episode column what the claim says
# (the thesis's cell size higher) with the thesis's numbers, the 1.2 m ones from §4.1.1's text.
PLANNER_CLAIMS = {
    TABLE_4_4.number: ("With 1.2 m cells Hybrid A* plans in almost 0.2 s but reaches the target in 21% (§4.1.1's "
                       "text).", ("25 cm", "1.2 m"), {"first_plan_time_s": "0.857 vs almost 0.2 s",
                                                      "success": "85 vs 21%"}),
    TABLE_4_6.number: ("Cutting Hybrid A*'s time from 0.56 to 0.17 s with 1.2 m cells drops its success to 69% "
                       "(§4.1.1's text).", ("0.5 m", "1.2 m"), {"first_plan_time_s": "0.56 vs 0.17 s",
                                                               "success": "99 vs 69%"}),
}
WHAT = {"first_plan_time_s": "time for the first plan", "success": "success"}
PLAN_TIME_DECIMALS = 3  # [s] as Tables 4.4 and 4.6 print planning times


def build_plan_report(results: Path, out: Path) -> list[Path]:
    """``table_<n>_claims.md`` for each of Tables 4.4 and 4.6 whose two planner runs are under ``results``."""
    folder = results_folder(results)
    tables = {number: table for number in PLANNER_CLAIMS if (table := cell_size_claims(folder, number))}
    if not tables:
        runs = ", ".join(name for pair in PLANNER_CLAIM_RUNS.values() for name in pair)
        raise ToolkitError(f"no planner runs under {results}: none of the pairs {runs} with an aggregated.csv")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for number, table in tables.items():
        written.append(out / f"table_{number.replace('.', '_')}_claims.md")
        written[-1].write_text(table)
    return written


def cell_size_claims(results: Path, number: str) -> str | None:
    """Table ``number``'s cell-size claim, the thesis's cells against 1.2 m ones, over each run's episodes; None
    without both runs."""
    runs = [results / name for name in PLANNER_CLAIM_RUNS[number]]
    if not all((run / "aggregated.csv").is_file() for run in runs):
        return None
    episodes = [collect_episodes(run, EPISODES) for run in runs]
    claim, (fine, coarse), thesis = PLANNER_CLAIMS[number]
    rows = [claim_row(claim, f"{fine} > {coarse} cells, {WHAT[column]}", f"{column}_pct" if column == "success"
                      else column, *(claim_values(e, column) for e in episodes), thesis[column],
                      decimals=PLAN_TIME_DECIMALS if column == "first_plan_time_s" else 2)
            for column in thesis]
    return claims_markdown(f"Table {number}'s claim on Hybrid A*'s cell size, tested over each run's episodes.",
                           "Each side's value is its run's mean over its episodes (success as a rate in %)",
                           "values", rows) + "\n"
