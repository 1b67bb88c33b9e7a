"""The thesis's highway experiments (ch. 3): train or load a style's agent, evaluate it, tabulate.

A run folder holds one experiment (a style, an action space, a recipe) over one or more training seeds::

    <out>/run.json                   command, commit, seeds, steps, wall times, machine
    (default <out>: runs/highway/<style>-<actions>[-curriculum]; the committed reproductions live in results/)
    <out>/aggregated.csv, table.md   Table 3.4-style means with 95% CIs, beside the thesis's numbers
    <out>/seed<k>/model.zip          the trained policy (plus checkpoints/, tb/, training_episodes.csv)
    <out>/seed<k>/eval/chunk<j>/episodes.csv   per-episode rows, 100 seeds per chunk, appended live
    <out>/seed<k>/eval-<settings>/chunk<j>/    another evaluation's (e.g. eval-stochastic, eval-seed2000000),
    <out>/eval-<settings>/                     with its own run.json and tables

``run.json`` records the folder's settings; a command that differs is refused (``toolkit.experiments.rundir``).

Evaluation chunks are fixed seed ranges, so an interrupted evaluation resumes where it stopped whatever
the number of worker processes, and chunks run in parallel processes (one libsumo each).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

from toolkit.evaluation import (
    HIGHWAY_REWARD_COMPONENTS,
    TABLE_3_4,
    TABLE_3_5,
    HighwayEpisodeMetrics,
    aggregate,
    render_comparison,
)
from toolkit.evaluation.curves import read_training_log, training_log_file
from toolkit.evaluation.metrics import episode_bounds
from toolkit.experiments.common import (
    actions_note,
    check_models,
    check_writable,
    chunk_dir,
    chunk_starts,
    collect_evaluation,
    evaluate_chunk,
    evaluation_name,
    finished_training,
    model_digests,
    record_training,
    seed_path,
    write_run_table,
)
from toolkit.experiments.options import EVAL_CHUNK, AgentOptions
from toolkit.experiments.rundir import claim, locked, resolved
from toolkit.highway import ENV_ID, HighwayConfig
from toolkit.parallel import run_jobs
from toolkit.runinfo import git_commit, write_metadata
from toolkit.training import PPOConfig, train

logger = logging.getLogger(__name__)

SCRATCH_TIMESTEPS = 200_000  # §3.2: "about 200k training updates"
FINETUNE_TIMESTEPS = 100_000  # §3.2.2: curriculum for half the steps
TABLE_COLUMNS = (
    "episode_length_s", "collided_pct", "km_travelled", "avg_speed_mps", "avg_decel_mps2", "avg_accel_mps2",
    "decision_changes", "left_lane_changes", "right_lane_changes",
)


@dataclass(frozen=True, kw_only=True)
class HighwayRun(AgentOptions):
    """What ``toolkit highway`` does; every field (these and ``AgentOptions``') is a CLI option of the same name.

    ``timesteps`` None: 200k from scratch, 100k when fine-tuning (``from_model``); ``deterministic``: the
    policy's most likely action ("exploitation", §3.2.1).
    """

    style: str = "standard"
    actions: str = "maneuver"
    n_envs: int = 4
    ppo: PPOConfig = field(default_factory=PPOConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        HighwayConfig.from_dict(self.env_kwargs)  # refuses a bad style, action space or config before any work

    @property
    def recipe(self) -> str:
        return "loaded" if self.model else "curriculum" if self.from_model else "scratch"

    @property
    def total_timesteps(self) -> int:
        return self.timesteps or (FINETUNE_TIMESTEPS if self.from_model else SCRATCH_TIMESTEPS)

    @property
    def env_kwargs(self) -> dict[str, Any]:
        return {**self.env_overrides, "style": self.style, "actions": self.actions}

    @property
    def out_dir(self) -> Path:
        if self.out is not None:
            return self.out
        suffix = {"scratch": "", "curriculum": "-curriculum", "loaded": "-loaded"}[self.recipe]
        return Path("runs") / "highway" / f"{self.style}-{self.actions}{suffix}"

    @property
    def eval_name(self) -> str:
        return evaluation_name(self.eval_seed, self.deterministic)

    @property
    def tables_dir(self) -> Path:
        """Where this evaluation's tables go: the run folder for the standard one, else its own subfolder."""
        return self.out_dir if self.eval_name == "eval" else self.out_dir / self.eval_name

    def settings(self) -> dict[str, Any]:
        """What the run folder is (``toolkit.experiments.rundir``): all that changes the trained agents."""
        settings = {
            "experiment": "highway", "style": self.style, "actions": self.actions, "recipe": self.recipe,
            "env_overrides": self.env_overrides, "env": resolved(HighwayConfig.from_dict(self.env_kwargs)),
        }
        if self.model is not None:
            return {**settings, "model_sha256": model_digests(self.model, self.seeds)}
        settings.update(timesteps_per_seed=self.total_timesteps, n_envs=self.n_envs, ppo=self.ppo.to_dict())
        if self.from_model is not None:
            settings["from_model_sha256"] = model_digests(self.from_model, self.seeds)
        return settings


def run_highway(run: HighwayRun) -> pd.DataFrame:
    """Train (or load) one agent per seed, evaluate each, and write the aggregated table."""
    commit = git_commit()  # the code that runs, even if the tree changes before the run ends
    if run.ray:  # Ray workers need not share the driver's working directory
        run = replace(run, out=run.out_dir.absolute())
    out = run.out_dir
    check_models(run.seeds, run.model, run.from_model, ENV_ID, run.env_kwargs)
    check_writable(out)
    with locked(out):
        settings = claim(out, run.settings(), resume=run.resume, force=run.force)
        return _run(run, out, commit, settings)


def _run(run: HighwayRun, out: Path, commit: str, settings: dict[str, Any]) -> pd.DataFrame:
    t0 = time.perf_counter()
    results = run_jobs(
        _train_seed, [(run, seed, out / f"seed{seed}", commit) for seed in run.seeds],
        workers=1, use_ray=run.ray, cpus_per_job=run.n_envs,  # locally one seed at a time: it uses n_envs cores
    )
    trainings = dict(zip(run.seeds, results, strict=True))
    run_info = {"git_commit": commit, "experiment": "highway", "settings": settings, "training": trainings}
    t_eval = time.perf_counter()
    _evaluate(run, {seed: Path(t["model"]) for seed, t in trainings.items()}, out)
    eval_wall = time.perf_counter() - t_eval
    if run.eval_episodes == 0:  # training only
        write_metadata(out / "run.json", **run_info)
        return pd.DataFrame()
    episodes = collect_evaluation([out / f"seed{s}" / run.eval_name for s in run.seeds], run.eval_seed,
                                  run.eval_episodes)
    table = aggregate(episodes, by=["style"], metrics=_table_metrics(episodes), seed_column="training_seed",
                      bounds=episode_bounds(HighwayConfig.from_dict(run.env_kwargs).episode_duration))
    tables = run.tables_dir
    tables.mkdir(parents=True, exist_ok=True)
    table.to_csv(tables / "aggregated.csv", index=False)
    thesis_table = TABLE_3_5 if run.recipe == "curriculum" else TABLE_3_4
    level = "seeds" if len(run.seeds) > 1 else "episodes"  # one seed: the CI over its episodes
    write_run_table(tables / "table.md", render_comparison(table, thesis_table, level=level,
                                                           episodes=(run.eval_episodes, len(run.seeds))),
                    actions_note(run.deterministic))
    if tables != out:
        write_metadata(out / "run.json", **run_info)
    write_metadata(
        tables / "run.json",
        **run_info,
        style=run.style,
        actions=run.actions,
        executor=vars(HighwayConfig.from_dict(run.env_kwargs).executor),
        recipe=run.recipe,
        from_model=str(run.from_model) if run.from_model else None,
        model=str(run.model) if run.model else None,
        deterministic_evaluation=run.deterministic,
        training_seeds=list(run.seeds),
        timesteps_per_seed=None if run.model else run.total_timesteps,
        n_envs=run.n_envs,
        ppo=run.ppo.to_dict(),
        env_overrides=run.env_overrides,
        eval_episodes_per_seed=run.eval_episodes,
        eval_seeds=[run.eval_seed, run.eval_seed + run.eval_episodes - 1],
        eval_wall_time_s=round(eval_wall, 1),
        total_wall_time_s=round(time.perf_counter() - t0, 1),
    )
    return table


def _train_seed(run: HighwayRun, seed: int, seed_dir: Path, commit: str) -> dict[str, Any]:
    if run.model is not None:
        return {"model": str(seed_path(run.model, seed)), "timesteps": None, "wall_time_s": 0.0}
    done = finished_training(seed_dir, run.total_timesteps)  # also under --resume: nothing left to train
    if done is not None:
        logger.info("seed %d already trained for %d steps: reusing %s", seed, run.total_timesteps, done["model"])
        return done
    result = train(
        ENV_ID, run.env_kwargs, seed_dir, run.total_timesteps, seed=seed, n_envs=run.n_envs, ppo=run.ppo,
        from_model=seed_path(run.from_model, seed), resume=run.resume, progress_bar=run.progress,
        reward_components=HIGHWAY_REWARD_COMPONENTS, keep_checkpoints=run.keep_checkpoints,
        checkpoint_every=run.checkpoint_every, warn_rounding=run.timesteps is not None,  # defaults rounded silently
    )
    info = {
        "model": str(result.model_path),
        "requested_timesteps": run.total_timesteps,
        "timesteps": result.timesteps,  # PPO trains whole rollouts, so this can exceed the request
        "wall_time_s": round(result.wall_time_s, 1),
        "rollout_time_s": round(result.rollout_time_s, 1),
        "update_time_s": round(result.update_time_s, 1),
        "resumed_from": result.resumed_from,
        "from_model": str(seed_path(run.from_model, seed)) if run.from_model else None,
        "steps_to_collision_free": steps_to_collision_free(seed_dir / "training_episodes.csv"),
    }
    return record_training(seed_dir, info, commit)


def _evaluate(run: HighwayRun, models: dict[int, Path], out: Path) -> None:
    jobs = [(run, seed, model, start) for seed, model in models.items() for start in chunk_starts(run.eval_episodes)]
    run_jobs(_evaluate_chunk, jobs, workers=run.n_envs, use_ray=run.ray,
             progress="evaluating" if run.progress else None)


def _evaluate_chunk(run: HighwayRun, seed: int, model_path: Path, start: int) -> int:
    """Record episodes ``start .. start+99`` of one model."""
    return evaluate_chunk(
        ENV_ID, run.env_kwargs, model_path, HighwayEpisodeMetrics(), min(EVAL_CHUNK, run.eval_episodes - start),
        run.eval_seed + start, chunk_dir(run.out_dir / f"seed{seed}" / run.eval_name, start),
        {"style": run.style, "actions": run.actions, "recipe": run.recipe, "training_seed": seed},
        deterministic=run.deterministic, first_episode=start,
    )


def steps_to_collision_free(training_csv: Path, window: int = 20) -> int | None:
    """First timestep at which the last ``window`` training episodes all ended without a collision.

    Table 3.1 compares how many steps each action space needs to reach collision-free episodes; the thesis
    reads it off the episode-length curve (60 s = no collision). None if it never happens.
    """
    if training_log_file(training_csv) is None:
        return None
    log = read_training_log(training_csv)
    if len(log) < window:
        return None
    clean = log["collided"].rolling(window).sum() == 0
    hits = log.loc[clean, "timesteps"]
    return int(hits.iloc[0]) if len(hits) else None


def _table_metrics(episodes: pd.DataFrame) -> list[str]:
    extra = ("rightmost_lane_share", "return", *(f"reward_{c}" for c in HIGHWAY_REWARD_COMPONENTS))
    return [c for c in ("collided", *TABLE_COLUMNS, *extra) if c in episodes.columns and c != "collided_pct"]


