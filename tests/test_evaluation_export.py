"""export_run: both formats round-trip the recorded table; bad inputs are ToolkitErrors."""

import gymnasium as gym
import pandas as pd
import pytest

from toolkit.errors import ToolkitError
from toolkit.evaluation import EpisodeLog, export_run, read_episodes, read_table, record_episodes


class Metrics:
    """A tiny metrics class for CartPole: length, a bool and a float that may be NaN."""

    columns = ("length", "fell", "mean_angle")

    def reset(self):
        self.n, self.fell, self.angle = 0, False, 0.0

    def update(self, info, reward):
        self.n += 1
        self.fell = self.fell or bool(info.get("fell"))
        self.angle += info["angle"]

    def finish(self):
        return {"length": self.n, "fell": self.fell, "mean_angle": self.angle / self.n}


class Info(gym.Wrapper):
    def step(self, action):
        if self._seed == 2:
            raise RuntimeError('simulator died, lane "1"')
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {"angle": float(obs[2]), "fell": terminated}

    def reset(self, *, seed=None, options=None):
        self._seed = seed
        return self.env.reset(seed=seed, options=options)


@pytest.fixture
def run_dir(tmp_path):
    env = Info(gym.make("CartPole-v1"))
    rows = list(
        record_episodes(
            env, lambda obs: int(obs[2] > 0), Metrics(), 5, run_dir=tmp_path / "run", constants={"style": "x"}
        )
    )
    assert sum(bool(r["error"]) for r in rows) == 1
    return tmp_path / "run"


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_round_trips(run_dir, fmt):
    path = export_run(run_dir, fmt)
    assert path == run_dir / "export" / f"episodes.{fmt}" and path.is_file()
    original = read_episodes(run_dir)
    back = read_table(path)
    pd.testing.assert_frame_equal(back, original)
    assert back["fell"].dtype == "boolean" and back["fell"].isna().sum() == 1
    assert back.loc[back["seed"] == 2, "error"].item() == 'RuntimeError: simulator died, lane "1"'
    assert (back["error"] == "").sum() == 4
    assert back["style"].tolist() == ["x"] * 5
    assert not list(path.parent.glob("*.tmp"))


def test_parquet_readable_without_toolkit(run_dir):
    table = pd.read_parquet(export_run(run_dir, "parquet"))
    assert len(table) == 5 and table["seed"].tolist() == [0, 1, 2, 3, 4]
    assert str(table["fell"].dtype) == "boolean"


def test_export_to_chosen_path_and_format_case(run_dir, tmp_path):
    path = export_run(run_dir, " CSV ", out=tmp_path / "out" / "table.csv")
    assert path == tmp_path / "out" / "table.csv" and len(pd.read_csv(path)) == 5


def test_export_bad_inputs(run_dir, tmp_path):
    with pytest.raises(ToolkitError, match="unknown export format 'xlsx'; choose one of csv, parquet"):
        export_run(run_dir, "xlsx")
    with pytest.raises(ToolkitError, match="run folder .*nope does not exist"):
        export_run(tmp_path / "nope", "csv")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ToolkitError, match="no episodes recorded in"):
        export_run(tmp_path / "empty", "parquet")
    with pytest.raises(ToolkitError, match="no such table"):
        read_table(tmp_path / "missing.parquet")


def test_export_of_a_log_with_only_a_header(tmp_path):
    with EpisodeLog(tmp_path, ["seed", "error"]):
        pass
    table = read_table(export_run(tmp_path, "parquet"))
    assert list(table.columns) == ["seed", "error"] and table.empty
