"""``toolkit plan``: rows and tables in a run folder on the learned agent's evaluation seeds; bad input exits 2."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from toolkit.cli import main
from toolkit.experiments.plan import PLAN_COLUMNS


def test_plan_writes_rows_and_tables_on_the_evaluation_seeds(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["plan", "--layout", "skewed", "--episodes", "2", "--out", str(out), "--no-progress"]) == 0
    rows = pd.read_csv(out / "eval" / "skewed" / "chunk000" / "episodes.csv")
    assert list(rows["seed"]) == [1_000_000, 1_000_001]  # toolkit.experiments.common.EVAL_BASE_SEED + i
    assert {"success", "collision", "timeout", "gear_changes", "path_length_m", *PLAN_COLUMNS} <= set(rows)
    assert rows["plan_found"].all() and (rows["first_plan_time_s"] > 0).all()
    run = json.loads((out / "run.json").read_text())
    assert run["settings"]["experiment"] == "plan" and run["settings"]["planner"]["xy_resolution_m"] == 0.5
    assert run["summary"]["episodes"] == 2
    assert "success_pct" in set(pd.read_csv(out / "aggregated.csv")["metric"])
    assert "Table 4.4" in (out / "table.md").read_text()
    # same command again: every episode is recorded, nothing is planned twice
    assert main(["plan", "--layout", "skewed", "--episodes", "2", "--out", str(out), "--no-progress"]) == 0
    assert len(pd.read_csv(out / "eval" / "skewed" / "chunk000" / "episodes.csv")) == 2
    # another cell into the same folder: another experiment, refused
    assert main(["plan", "--layout", "skewed", "--cell", "1.0", "--episodes", "2", "--out", str(out)]) == 2


@pytest.mark.parametrize("args,message", [
    (["--layout", "roundabout"], "unknown layout 'roundabout'"),
    (["--cell", "0"], "--cell must be a positive"),
    (["--cell", "-0.5"], "--cell must be a positive"),
    (["--episodes", "0"], "--episodes must be at least 1"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message) -> None:
    assert main(["plan", *args, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("toolkit: error: ") and message in err and "\n" not in err


def test_the_default_episodes_are_the_learned_agents() -> None:
    from toolkit.experiments import common, plan

    assert plan.EVAL_BASE_SEED == common.EVAL_BASE_SEED
