"""The parking report's breakdowns: success by the number of parked cars, collisions by what was hit, and
the heading that marks a run evaluated with sampled actions."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from toolkit.evaluation.stats import wilson_interval
from toolkit.experiments.parking_report import (
    collisions_by_object,
    outcomes_with_the_brake_assist,
    run_heading,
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
    assert lines[2] == "| perpendicular | 4 | 50.0 | 25.0 | 0.0 | 0.0 | 25.0 | 51.0 | 200.0 |"
    unassisted = episodes.assign(assist_brakes=0)
    assert outcomes_with_the_brake_assist(unassisted) == ""


def test_a_run_evaluated_with_sampled_actions_is_marked_as_such(tmp_path: Path) -> None:
    for name, deterministic in (("greedy", True), ("sampled", False)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "run.json").write_text(json.dumps({"deterministic_evaluation": deterministic}))
    assert run_heading(tmp_path / "greedy") == "## greedy\n\n"
    assert run_heading(tmp_path / "sampled") == (
        "## sampled\n\nEvaluated with actions sampled from the policy (--stochastic).\n\n")
