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


@pytest.mark.parametrize("layout,level,table", [("garage", None, "Table 4.4"), ("obstacles", 6, "Table 4.6"),
                                                 ("obstacles", 3, "final level")])
def test_plan_on_a_scene_plays_the_learned_agents_test_episodes(tmp_path, layout, level, table) -> None:
    import gymnasium as gym

    import parking

    out = tmp_path / "run"
    extra = ["--level", str(level)] if level is not None else []
    assert main(["plan", "--layout", layout, *extra, "--episodes", "2", "--out", str(out), "--no-progress"]) == 0
    rows = pd.read_csv(out / "eval" / layout / "chunk000" / "episodes.csv")
    assert list(rows["seed"]) == [1_000_000, 1_000_001]
    assert {"success", "collision", "gear_changes", "path_length_m", "reward_distance", *PLAN_COLUMNS} <= set(rows)
    # the episodes the learned agent is tested on: its env (the test stage, the level), reset with the same seed
    env = gym.make(parking.env_id_of(layout), **({"level": level} if level is not None else {}))
    for seed, start_distance in zip(rows["seed"], rows["start_distance_m"], strict=True):
        assert env.reset(seed=int(seed))[1]["start_distance_m"] == pytest.approx(start_distance)
    if level is not None:
        assert (rows["level"] == level).all()
    run = json.loads((out / "run.json").read_text())
    assert run["level"] == level and run["settings"]["env"]["scene"] == layout
    assert table in (out / "table.md").read_text()


@pytest.mark.parametrize("args,message", [
    (["--layout", "roundabout"], "unknown layout 'roundabout'"),
    (["--layout", "obstacles", "--level", "2"], "unknown obstacle level 2"),
    (["--layout", "obstacles", "--level", "7"], "choose one of 0, 1, 3, 4, 5, 6"),
    (["--layout", "garage", "--level", "3"], "--level picks the obstacles scene's difficulty"),
    (["--layout", "perpendicular", "--level", "6"], "it needs --layout obstacles"),
    (["--cruise", "0"], "--cruise must be a speed"),
    (["--cell", "0"], "--cell must be a positive"),
    (["--cell", "-0.5"], "--cell must be a positive"),
    (["--episodes", "0"], "--episodes must be at least 1"),
    (["--episodes", "2", "--figures", "3"], "--figures must be in [0, --episodes] (2), got 3"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message) -> None:
    assert main(["plan", *args, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("toolkit: error: ") and message in err and "\n" not in err


def test_the_default_episodes_are_the_learned_agents() -> None:
    from toolkit.experiments import common, plan

    assert plan.EVAL_BASE_SEED == common.EVAL_BASE_SEED


def test_figures_draw_the_recorded_episodes_plan_beside_the_driven_path(tmp_path) -> None:
    from PIL import Image

    out = tmp_path / "drawn"
    assert main(["plan", "--layout", "perpendicular", "--episodes", "1", "--figures", "1", "--out", str(out),
                 "--no-progress"]) == 0
    png, gif = out / "figures" / "episode1000000.png", out / "figures" / "episode1000000.gif"
    with Image.open(png) as image:
        assert image.size[0] > 400 and len(set(image.convert("L").getdata())) > 10  # a drawn figure, not blank
    with Image.open(gif) as video:
        assert video.n_frames > 10  # one frame per decision of the episode
