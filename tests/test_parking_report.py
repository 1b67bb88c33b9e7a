"""The parking report's breakdowns: success by the number of parked cars, collisions by what was hit, the
heading that marks a run evaluated with sampled actions, and the lots several runs fail together."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from toolkit.cli import main
from toolkit.errors import ToolkitError
from toolkit.evaluation.stats import wilson_interval
from toolkit.experiments.parking_report import (
    collisions_by_object,
    outcomes_with_the_brake_assist,
    run_heading,
    shared_failures,
    success_by_parked_cars,
)


def test_success_is_broken_down_by_parked_cars() -> None:
    episodes = pd.DataFrame({
        "layout_eval": ["perpendicular"] * 10,
        "n_npvs": [2, 2, 2, 2, 18, 18, 18, 18, 18, 18],
        "success": [True, True, True, False, True, True, False, False, False, False],
        "collision": [False, False, False, True, False, False, True, True, True, False],
    })
    lines = success_by_parked_cars(episodes).splitlines()
    assert len(lines) == 4  # header, rule, and only the two bins that hold episodes
    dense = wilson_interval(2, 6)
    assert lines[2] == "| perpendicular | 0–5 | 4 | 75.0 [30.1, 95.4] | 25.0 |"
    assert lines[3] == (f"| perpendicular | 16–20 | 6 | 33.3 [{100 * dense.low:.1f}, {100 * dense.high:.1f}] "
                        "| 50.0 |")


def test_episodes_recorded_without_parked_car_counts_give_no_table() -> None:
    episodes = pd.DataFrame({"layout_eval": ["skewed"], "success": [True], "collision": [False]})
    assert success_by_parked_cars(episodes) == ""


def test_collisions_are_broken_down_by_what_was_hit() -> None:
    episodes = pd.DataFrame({
        "layout_eval": ["perpendicular"] * 8 + ["skewed"] * 2,
        "collision_object": ["", "", "", "", "wall", "parked_car", "parked_car", "adjacent_car", "", float("nan")],
    })
    lines = collisions_by_object(episodes).splitlines()
    assert lines[0] == "| Environment | episodes | collision [%] | wall [%] | adjacent car [%] | parked car [%] |"
    assert lines[2] == "| perpendicular | 8 | 50.0 | 12.5 | 12.5 | 25.0 |"
    assert lines[3] == "| skewed | 2 | 0.0 | 0.0 | 0.0 | 0.0 |"  # an empty CSV cell reads back as NaN
    assert collisions_by_object(episodes.drop(columns="collision_object")) == ""


def test_outcomes_with_the_assist_count_timeouts_and_braked_decisions() -> None:
    episodes = pd.DataFrame({
        "layout_eval": ["perpendicular"] * 4,
        "termination_reason": ["success", "success", "timeout", "collision"],
        "assist_brakes": [1, 0, 200, 3],
    })
    lines = outcomes_with_the_brake_assist(episodes).splitlines()
    assert lines[0].startswith("| Environment | episodes | success [%] | collision [%] |")
    assert lines[2] == "| perpendicular | 4 | 50.0 | 25.0 | 0.0 | 0.0 | 25.0 | 51.0 | 200.0 | — |"
    steering = outcomes_with_the_brake_assist(episodes.assign(assist_steers=[2, 0, 10, 0])).splitlines()
    assert steering[0].endswith("| steered decisions per episode |")
    assert steering[2] == "| perpendicular | 4 | 50.0 | 25.0 | 0.0 | 0.0 | 25.0 | 51.0 | 200.0 | 3.0 |"
    unassisted = episodes.assign(assist_brakes=0)
    assert outcomes_with_the_brake_assist(unassisted) == ""


def test_a_run_evaluated_with_sampled_actions_is_marked_as_such(tmp_path: Path) -> None:
    for name, deterministic in (("greedy", True), ("sampled", False)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "run.json").write_text(json.dumps({"deterministic_evaluation": deterministic}))
    assert run_heading(tmp_path / "greedy") == "## greedy\n\n"
    assert run_heading(tmp_path / "sampled") == (
        "## sampled\n\nEvaluated with actions sampled from the policy (--stochastic).\n\n")


def _evaluated_run(root: Path, name: str, failed_seeds: set[int], seeds: range = range(10)) -> Path:
    chunk = root / name / "seed0" / "eval" / "perpendicular" / "chunk000"
    chunk.mkdir(parents=True)
    pd.DataFrame({"layout_eval": "perpendicular", "seed": list(seeds),
                  "success": [s not in failed_seeds for s in seeds]}).to_csv(chunk / "episodes.csv", index=False)
    return root / name


def test_shared_failures_count_the_lots_runs_fail_together(tmp_path: Path) -> None:
    runs = [_evaluated_run(tmp_path, name, failed) for name, failed in (("a", {3, 5}), ("b", {3}), ("c", {3}))]
    lines = shared_failures(runs).splitlines()
    assert lines[0] == "3 runs, 10 perpendicular lots, 13.3% failed on average."
    # Independent failures at 20% / 10% / 10% would leave 10 * 0.8 * 0.9 * 0.9 = 6.5 lots failed by none.
    assert lines[4:8] == ["| 0 | 8 | 6.5 |", "| 1 | 1 | 3.1 |", "| 2 | 0 | 0.4 |", "| 3 | 1 | 0.0 |"]
    assert lines[-1] == "Lots failed by at least half the runs: 1, holding 75% of all the failures: 3 (3)."


def test_shared_failures_refuse_runs_on_other_lots_and_a_single_run(tmp_path: Path) -> None:
    a, b = _evaluated_run(tmp_path, "a", {1}), _evaluated_run(tmp_path, "b", {1}, seeds=range(5, 15))
    with pytest.raises(ToolkitError, match="not evaluated on the same lots"):
        shared_failures([a, b])
    with pytest.raises(ToolkitError, match="at least two runs"):
        shared_failures([a])
    assert main(["failures", str(a)]) == 2
    with pytest.raises(ToolkitError, match="unknown layout 'garage'"):
        shared_failures([a, a], layout="garage")


def _tabled_run(root: Path, name: str, layout: str, recipe: str, success: dict[str, list[bool]]) -> Path:
    """A tiny finished run record: run.json, aggregated.csv (a success rate per evaluation layout), table.md (as the
    run wrote it) and its evaluation episodes."""
    from toolkit.evaluation import aggregate

    run = root / name
    rows = []
    for evaluated, outcomes in success.items():
        chunk = run / "seed0" / "eval" / evaluated / "chunk000"
        chunk.mkdir(parents=True)
        frame = pd.DataFrame({"layout_eval": evaluated, "training_seed": 0, "seed": range(len(outcomes)),
                              "success": outcomes})
        frame.to_csv(chunk / "episodes.csv", index=False)
        rows.append(frame)
    aggregate(pd.concat(rows), by=["layout_eval"], metrics=["success"], seed_column="training_seed").to_csv(
        run / "aggregated.csv", index=False)
    (run / "run.json").write_text(json.dumps({
        "layout": layout, "recipe": recipe, "training_seeds": [0], "deterministic_evaluation": True,
        "eval_episodes_per_seed_and_layout": 10}))
    (run / "table.md").write_text("| Environment | thesis baseline [%] | thesis fine-tuned [%] |\n")
    return run


def _report_rows(table: str, run: str) -> dict[str, list[str]]:
    block = table[table.index(f"## {run}\n"):].split("\n## ")[0]
    return {cells[0]: cells[1:] for cells in ([c.strip() for c in line.strip("|").split("|")]
                                              for line in block.splitlines() if line.startswith("| ")
                                              and not line.startswith("| Environment"))}


def test_each_agent_is_tabled_against_the_thesis_column_that_describes_it(tmp_path: Path) -> None:
    outcomes = [True] * 9 + [False]
    _tabled_run(tmp_path, "parallel-scratch", "parallel", "curriculum", {"parallel": outcomes})
    _tabled_run(tmp_path, "parallel-finetuned", "parallel", "fine-tuned", {"parallel": outcomes, "skewed": outcomes})
    _tabled_run(tmp_path, "perpendicular-eval", "perpendicular", "loaded",
                {layout: outcomes for layout in ("parallel", "perpendicular", "skewed")})
    main(["report", "parking", "--results", str(tmp_path), "--out", str(tmp_path / "report")])
    table = (tmp_path / "report" / "table_4_13.md").read_text()
    assert "| Environment | ours: success [%] | thesis [%] | compared with |" in table
    scratch = _report_rows(table, "parallel-scratch")
    assert scratch["parallel"][1:] == ["—", "trained from scratch on parallel: no thesis number"]
    tuned = _report_rows(table, "parallel-finetuned")
    assert tuned["parallel"][1:] == ["95", "fine-tuned (the thesis: from its perpendicular agent)"]
    assert tuned["skewed"][1:] == ["—", "fine-tuned on parallel, evaluated on skewed: no thesis number"]
    baseline = _report_rows(table, "perpendicular-eval")
    assert baseline["parallel"][1:] == ["2", "baseline (the perpendicular agent, not retrained)"]
    assert baseline["perpendicular"][0] == "90.0 [59.6, 98.2]" and baseline["perpendicular"][1] == "97"


def test_table_4_13s_claims_are_tested_over_the_agents_seeds(tmp_path: Path) -> None:
    from toolkit.experiments.parking_report import table_4_13_claims
    from toolkit.report.sources import FINETUNED_RUN, HEADLINE_RUN, PARKING_SEEDS

    for k, seed in enumerate(PARKING_SEEDS):
        perpendicular = [True] * (97 + k) + [False] * (3 - k)
        _tabled_run(tmp_path, f"{HEADLINE_RUN.format(seed=seed)}-stochastic-eval", "perpendicular", "loaded",
                    {"perpendicular": [True] * 99 + [False]})
        _tabled_run(tmp_path, f"{HEADLINE_RUN.format(seed=seed)}-eval", "perpendicular", "loaded",
                    {"perpendicular": perpendicular, "skewed": [True] * (60 + 5 * k) + [False] * (40 - 5 * k),
                     "parallel": [True] * (2 + k) + [False] * (98 - k)})
    for layout in ("skewed", "parallel"):
        _tabled_run(tmp_path, FINETUNED_RUN.format(layout=layout), layout, "fine-tuned", {layout: [True] * 100})
    rows = {cells[1]: cells for cells in (line.split(" | ") for line in table_4_13_claims(tmp_path).splitlines())
            if len(cells) > 7 and " > " in cells[1]}
    assert rows["sampled actions > the thesis's 97%"][3:5] == ["99.00 (3)", "97.00 (given)"]
    assert rows["sampled actions > the thesis's 97%"][7] == "holds"
    assert rows["greedy > the thesis's 97%"][7] == "same direction, not significant"  # 97, 98, 99%
    assert rows["perpendicular > skewed, greedy"][7] == "holds"
    assert rows["perpendicular > parallel, greedy"][7] == "holds"
    tuned = rows["skewed fine-tuned > skewed, seed 2's greedy baseline"]
    assert tuned[3:5] == ["100.00 (100)", "65.00 (100)"] and tuned[7] == "holds"  # one run a side: its episodes
    assert table_4_13_claims(tmp_path / "nothing") is None
