"""The training episode log survives a resume by code that logs one more reward component."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from toolkit.errors import ToolkitError
from toolkit.training.callbacks import EpisodeStatsCallback


def _write(path: Path, rows: list[list[str]]) -> None:
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(rows)


def test_an_older_log_gets_the_new_component_as_zeros_in_its_rows(tmp_path: Path) -> None:
    log = tmp_path / "training_episodes.csv"
    _write(log, [["timesteps", "episode_length", "collided", "reward_goal"], ["100", "4.2", "1", "15.0"]])
    callback = EpisodeStatsCallback(log, ("goal", "assist"))
    callback._upgrade_log()
    rows = list(csv.reader(log.open()))
    assert rows == [["timesteps", "episode_length", "collided", "reward_goal", "reward_assist"],
                    ["100", "4.2", "1", "15.0", "0"]]
    callback._upgrade_log()  # already current: unchanged
    assert list(csv.reader(log.open())) == rows


def test_another_runs_log_is_refused(tmp_path: Path) -> None:
    log = tmp_path / "training_episodes.csv"
    _write(log, [["timesteps", "episode_length", "collided", "reward_right_lane"], ["100", "60", "0", "3.1"]])
    with pytest.raises(ToolkitError, match="reward_right_lane"):
        EpisodeStatsCallback(log, ("goal",))._upgrade_log()
