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
