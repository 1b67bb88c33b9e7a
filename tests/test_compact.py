"""compact_run / ``toolkit compact``: a run folder's evaluation chunks become one episodes.parquet and its training
logs parquet files, every reader gives the same tables from the compacted folder, and a second compaction is a
no-op."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import gymnasium as gym
import pandas as pd
import pytest

from toolkit.cli import main
from toolkit.errors import ToolkitError
from toolkit.evaluation import aggregate, record_episodes
from toolkit.evaluation.compact import EPISODES_PARQUET, compact_run, compacted_chunks
from toolkit.evaluation.curves import read_training_log
from toolkit.evaluation.episode_log import read_episodes
from toolkit.experiments.common import collect_episodes
from toolkit.experiments.highway import steps_to_collision_free
from toolkit.experiments.highway_report import seed_means, style_ordering, training_curves
from toolkit.experiments.parking import collect_parking_episodes
from toolkit.experiments.parking_report import build_parking_report

CHUNK = 3  # episodes per chunk here (100 in real runs)


class HighwayLike:
    """Metrics named as the highway's (values from CartPole): a bool, counts and floats, NaN after an error."""

    columns = ("collided", "avg_speed_mps", "decision_changes", "left_lane_changes", "right_lane_changes")

    def reset(self):
        self.n, self.fell, self.angle = 0, False, 0.0

    def update(self, info, reward):
        self.n += 1
        self.fell = self.fell or bool(info.get("fell"))
        self.angle += info["angle"]

    def finish(self):
        return {"collided": self.fell, "avg_speed_mps": 30.0 + self.angle / self.n, "decision_changes": self.n,
                "left_lane_changes": self.n % 3, "right_lane_changes": self.n % 2}


class ParkingLike(HighwayLike):
    columns = ("success", "collision", "n_npvs", "termination_reason", "collision_object")

    def __init__(self) -> None:
        self.finished = 0

    def finish(self):
        # collision_object is "" without contact, as in the real env: the first chunk has no text at all (a float
        # NaN column on its own), the later ones have some, so the merged column is text with gaps
        self.finished += 1
        return {"success": self.n > 20, "collision": self.fell, "n_npvs": self.n % 21,
                "termination_reason": "success" if self.n > 20 else "collision",
                "collision_object": "wall" if self.finished > CHUNK and self.fell else ""}


class Info(gym.Wrapper):
    """CartPole reporting its pole angle; episode seed 1000002 fails like a simulator error."""

    def step(self, action):
        if self._seed == 1000002:
            raise RuntimeError("simulator died")
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {"angle": float(obs[2]), "fell": terminated}

    def reset(self, *, seed=None, options=None):
        self._seed = seed
        return self.env.reset(seed=seed, options=options)


def record_chunks(eval_dir: Path, metrics, constants: dict, n_chunks: int = 2) -> None:
    """Chunks as the experiments record them: CHUNK seeded episodes each, stamped with a model hash."""
    env = Info(gym.make("CartPole-v1"))
    for j in range(n_chunks):
        chunk = eval_dir / f"chunk{j:03d}"
        chunk.mkdir(parents=True)
        (chunk / "model.sha256").write_text(f"{j:064x}\n")
        list(record_episodes(env, lambda obs: int(obs[2] > 0), metrics, CHUNK, base_seed=1_000_000 + CHUNK * j,
                             run_dir=chunk, constants=constants))
    env.close()


def write_training(seed_dir: Path, n: int, seed: int, flags: tuple[str, ...] = ("collided",)) -> None:
    """A training_episodes.csv as the trainer writes it: float sums in repr, 0/1 flags."""
    lines = [",".join(["timesteps", "episode_length", *flags, "reward_collision", "reward_high_speed"])]
    for i in range(n):
        hit = int(i < 30 and (i * 7 + seed) % 5 == 0)  # collision-free from episode 30 on
        lines.append(",".join(map(str, [96 * (i + 1), 60.0 - 30 * hit, *[hit] * len(flags), -float(hit),
                                        repr(0.1 * i + 1 / 3)])))
    seed_dir.mkdir(parents=True, exist_ok=True)
    (seed_dir / "training_episodes.csv").write_text("\n".join(lines) + "\n")


def write_artifacts(seed_dir: Path) -> None:
    (seed_dir / "model.zip").write_bytes(b"final model")
    (seed_dir / "train.json").write_text("{}\n")
    (seed_dir / "checkpoints").mkdir()
    (seed_dir / "checkpoints" / "ppo_96_steps.zip").write_bytes(b"checkpoint")
    (seed_dir / "tb" / "PPO_1").mkdir(parents=True)
    (seed_dir / "tb" / "PPO_1" / "events.out.tfevents").write_bytes(b"events")


def highway_run(run: Path, style: str, seeds: int = 2) -> Path:
    for seed in range(seeds):
        seed_dir = run / f"seed{seed}"
        record_chunks(seed_dir / "eval", HighwayLike(),
                      {"style": style, "actions": "maneuver", "recipe": "scratch", "training_seed": seed})
        write_training(seed_dir, 60, seed)
        write_artifacts(seed_dir)
    (run / "run.json").write_text(json.dumps({"training_seeds": list(range(seeds))}) + "\n")
    (run / "aggregated.csv").write_text("style\n")
    return run


def parking_run(run: Path) -> Path:
    seed_dir = run / "seed0"
    for layout in ("perpendicular", "skewed"):
        record_chunks(seed_dir / "eval" / layout, ParkingLike(),
                      {"layout_trained": "perpendicular", "layout_eval": layout, "recipe": "curriculum",
                       "training_seed": 0})
    write_training(seed_dir, 150, 0, flags=("success", "collided"))
    write_artifacts(seed_dir)
    (run / "run.json").write_text(json.dumps({"deterministic_evaluation": True}) + "\n")
    (run / "table.md").write_text("| Environment | ours: success [%] |\n|---|---|\n")
    return run


def files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_chunks_become_one_parquet_with_every_row_once(tmp_path: Path) -> None:
    run = highway_run(tmp_path / "standard-maneuver", "standard")
    before = collect_episodes(run)
    logs = {s: read_training_log(run / s) for s in ("seed0", "seed1")}
    result = compact_run(run)
    assert (result.chunks, result.episodes, result.training_logs, result.dropped_dirs) == (4, 4 * CHUNK, 2, 4)
    assert sorted(files(run)) == ["aggregated.csv", EPISODES_PARQUET, "run.json",
                                  "seed0/model.zip", "seed0/train.json", "seed0/training_episodes.parquet",
                                  "seed1/model.zip", "seed1/train.json", "seed1/training_episodes.parquet"]
    after = collect_episodes(run)
    pd.testing.assert_frame_equal(after, before, check_exact=True)
    assert not after.duplicated(["training_seed", "seed"]).any() and len(after) == 2 * 2 * CHUNK
    assert after["collided"].dtype == "boolean" and after["collided"].isna().sum() == 2  # the failed episodes
    for seed_dir, log in logs.items():
        pd.testing.assert_frame_equal(read_training_log(run / seed_dir), log, check_exact=True)
    provenance = compacted_chunks(run)
    assert [c["chunk"] for c in provenance] == [f"seed{s}/eval/chunk00{j}" for s in (0, 1) for j in (0, 1)]
    assert {c["rows"] for c in provenance} == {CHUNK} and provenance[1]["model_sha256"] == f"{1:064x}"


def test_tables_read_from_the_compacted_runs_are_the_same(tmp_path: Path) -> None:
    chunks, compacted = tmp_path / "chunks", tmp_path / "compacted"
    for style in ("standard", "aggressive"):
        highway_run(chunks / f"{style}-maneuver", style, seeds=3)
    shutil.copytree(chunks, compacted)
    for run in compacted.iterdir():
        compact_run(run)
    metrics = ["collided", "avg_speed_mps", "decision_changes"]
    for name in ("standard-maneuver", "aggressive-maneuver"):
        a, b = (aggregate(collect_episodes(root / name), by=["style"], metrics=metrics, seed_column="training_seed")
                for root in (chunks, compacted))
        pd.testing.assert_frame_equal(b, a, check_exact=True)
        pd.testing.assert_frame_equal(seed_means(compacted / name), seed_means(chunks / name), check_exact=True)
    assert style_ordering(compacted) == style_ordering(chunks)
    names = ["standard-maneuver", "aggressive-maneuver"]
    pd.testing.assert_frame_equal(training_curves(compacted, names), training_curves(chunks, names), check_exact=True)
    assert steps_to_collision_free(compacted / "standard-maneuver" / "seed0" / "training_episodes.csv") == \
        steps_to_collision_free(chunks / "standard-maneuver" / "seed0" / "training_episodes.csv") is not None


def test_the_parking_report_is_the_same_from_a_compacted_run(tmp_path: Path) -> None:
    chunks, compacted = tmp_path / "chunks", tmp_path / "compacted"
    parking_run(chunks / "perpendicular-run")
    shutil.copytree(chunks, compacted)
    before = collect_parking_episodes(chunks / "perpendicular-run")
    assert compact_run(compacted / "perpendicular-run").chunks == 4  # two layouts, two chunks each
    pd.testing.assert_frame_equal(collect_parking_episodes(compacted / "perpendicular-run"), before, check_exact=True)
    build_parking_report(chunks, tmp_path / "report-chunks")
    build_parking_report(compacted, tmp_path / "report-compacted")
    made = files(tmp_path / "report-compacted")
    assert "fig_4_14_perpendicular-run_seed0.png" in made and "success_by_parked_cars.md" in made
    assert made == files(tmp_path / "report-chunks")


def test_compacting_twice_changes_nothing(tmp_path: Path) -> None:
    run = parking_run(tmp_path / "run")
    compact_run(run)
    compacted = files(run)
    again = compact_run(run)
    assert not again.changed and again.summary() == f"{run}: already compacted"
    assert files(run) == compacted


def test_a_folder_with_nothing_to_compact_is_refused(tmp_path: Path) -> None:
    (tmp_path / "empty" / "seed0").mkdir(parents=True)
    with pytest.raises(ToolkitError, match="nothing to compact"):
        compact_run(tmp_path / "empty")
    with pytest.raises(ToolkitError, match="does not exist"):
        compact_run(tmp_path / "missing")


def test_chunks_recorded_after_compaction_are_not_mixed_in(tmp_path: Path) -> None:
    run = highway_run(tmp_path / "run", "standard", seeds=1)
    compact_run(run)
    record_chunks(run / "seed0" / "eval", HighwayLike(),
                  {"style": "standard", "actions": "maneuver", "recipe": "scratch", "training_seed": 0}, n_chunks=1)
    with pytest.raises(ToolkitError, match="compacted episodes.parquet and evaluation chunks"):
        collect_episodes(run)
    with pytest.raises(ToolkitError, match="delete one of them"):
        compact_run(run)


def test_cli_compacts_each_run_and_reports_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = [highway_run(tmp_path / "a", "standard", seeds=1), parking_run(tmp_path / "b")]
    assert main(["compact", *map(str, runs)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"{runs[0]}: {2 * CHUNK} episodes from 2 chunks -> episodes.parquet, 1 training logs")
    assert all((run / EPISODES_PARQUET).is_file() for run in runs)
    (tmp_path / "c").mkdir()
    assert main(["compact", str(tmp_path / "c")]) == 2
    assert "nothing to compact" in capsys.readouterr().err


def test_a_planner_run_compacts_to_the_same_episodes(tmp_path: Path) -> None:
    """``toolkit plan`` records eval/<layout>/chunk* without a seed folder; compacted, its rows are the same."""
    out = tmp_path / "plan"
    assert main(["plan", "--layout", "perpendicular", "--episodes", "2", "--out", str(out), "--no-progress"]) == 0
    chunks = sorted(out.glob("eval/*/chunk*"))
    assert chunks
    before = pd.concat([read_episodes(c) for c in chunks], ignore_index=True)
    done = compact_run(out)
    assert done.chunks == len(chunks) and done.episodes == 2 and not list(out.glob("eval/*/chunk*"))
    after = pd.read_parquet(out / EPISODES_PARQUET)
    pd.testing.assert_frame_equal(after[before.columns].reset_index(drop=True), before, check_dtype=False)
