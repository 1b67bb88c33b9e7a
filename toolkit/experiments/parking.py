"""The thesis's parking experiments (ch. 4.2–4.3): curriculum training on a layout, evaluation on layouts.

Same run-folder layout as the highway experiments (``toolkit.experiments.highway``)::

    <out>/run.json, aggregated.csv, table.md      Table 4.13-style success rates with 95% CIs
    <out>/seed<k>/model.zip, checkpoints/, tb/, training_episodes.csv, curriculum.json
    <out>/seed<k>/eval/<layout>/chunk<j>/episodes.csv   (another evaluation's: seed<k>/eval-<settings>/...)
    <out>/eval-<settings>/run.json, aggregated.csv, table.md   the tables of an evaluation with other settings

Training from scratch runs the curriculum of §4.2.1 (phase switches on a success rate over a window,
saved in ``curriculum.json`` so ``--resume`` continues in the right phase); ``--from-model`` fine-tunes
another layout's agent in the final phase (the ODD-expansion recipe of §4.3.1).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

import parking
from parking.config import ParkingEnvConfig
from parking.curriculum import Curriculum, CurriculumCallback, PhaseSwitch
from parking.env import ASSIST_HOLD_INPUTS, REWARD_COMPONENTS
from parking.metrics import ParkingEpisodeMetrics
from toolkit.errors import ToolkitError
from toolkit.evaluation import aggregate
from toolkit.experiments.common import (
    EVAL_BASE_SEED,
    EVAL_CHUNK,
    actions_note,
    check_models,
    check_run_options,
    check_writable,
    chunk_dir,
    chunk_starts,
    collect_episodes,
    collect_evaluation,
    evaluate_chunk,
    evaluation_name,
    finished_training,
    model_digests,
    record_training,
    seed_path,
    write_run_table,
)
from toolkit.experiments.rundir import claim, locked, resolved
from toolkit.parallel import run_jobs
from toolkit.runinfo import git_commit, write_metadata
from toolkit.training import PPOConfig, train
from toolkit.training.callbacks import EpisodeStatsCallback
from toolkit.training.trainer import checkpoint_timesteps, latest_checkpoint

LAYOUTS = ("perpendicular", "skewed", "parallel")
DEFAULT_TIMESTEPS = 10_000_000  # issue target: >= 97% on perpendicular within 10M steps (thesis: ~60M)
FINETUNE_TIMESTEPS = 10_000_000  # §4.3.2: ~10M steps for skewed (parallel needed ~40M)
EVAL_EPISODES = 1000  # Table 4.13: 1,000 evaluation episodes
# §4.2.1: MLP 2×512. The rest are SB3's PPO defaults (the thesis gives none for parking), with a rollout of
# 8192 steps = 1024 per env for the default 8 in-process envs.
THESIS_PPO = PPOConfig(rollout_steps=8192, batch_size=256, gamma=0.99, ent_coef=0.0, net_arch=(512, 512))
# Table 4.13 (thesis): success rate [%] of the perpendicular baseline on each layout, and of the
# fine-tuned skewed and parallel agents.
THESIS_TABLE_4_13 = {
    "perpendicular": {"baseline": 97.0, "fine-tuned": None},
    "skewed": {"baseline": 63.0, "fine-tuned": 99.0},
    "parallel": {"baseline": 2.0, "fine-tuned": 95.0},
}


@dataclass(frozen=True)
class ParkingRun:
    """What ``toolkit parking`` does; fields are the CLI options of the same name."""

    layout: str = "perpendicular"
    timesteps: int | None = None
    seeds: tuple[int, ...] = (0,)
    n_envs: int = 8
    eval_episodes: int = EVAL_EPISODES
    eval_seed: int = EVAL_BASE_SEED
    eval_layouts: tuple[str, ...] = ()  # () = the training layout only
    model: Path | None = None
    from_model: Path | None = None
    out: Path | None = None
    resume: bool = False
    progress: bool = True
    ray: bool = False
    deterministic: bool = True  # evaluate the policy's most likely action
    sample_when_held: bool = False  # ... but sample the decision after one the brake assist held
    std_scale: float = 1.0  # sampled actions: the policy's standard deviation times this
    curriculum: bool = True
    observation_mode: str = "thesis"
    env_overrides: dict[str, Any] = field(default_factory=dict)  # dotted ParkingEnvConfig keys
    ppo: PPOConfig = field(default_factory=lambda: THESIS_PPO)
    force: bool = False  # discard what the run folder holds when its settings differ (--force)
    keep_checkpoints: int = 2  # the last K checkpoints kept (and the best)

    def __post_init__(self) -> None:
        for layout in (self.layout, *self.eval_layouts):
            if layout not in LAYOUTS:
                raise ToolkitError(f"unknown layout {layout!r}; choose one of {', '.join(LAYOUTS)}")
        config = self.env_config()  # refuses an unknown observation mode, config key or value
        if self.sample_when_held and not self.deterministic:
            raise ToolkitError("--stochastic-when-held samples only after a held decision; "
                               "--stochastic samples every decision: choose one")
        if self.sample_when_held and not config.assist.enabled:
            raise ToolkitError("--stochastic-when-held reacts to the brake assist: it needs assist.enabled "
                               "in the --config")
        check_run_options(self.timesteps, self.n_envs, self.eval_episodes, self.seeds, self.model, self.from_model,
                          self.eval_seed, self.keep_checkpoints)
        if not self.std_scale > 0:
            raise ToolkitError(f"--std-scale must be positive, got {self.std_scale}")
        if self.std_scale != 1.0 and self.deterministic and not self.sample_when_held:
            raise ToolkitError("--std-scale scales sampled actions: it needs --stochastic or --stochastic-when-held")

    def env_config(self) -> ParkingEnvConfig:
        """The training layout's env config with this run's overrides (validated)."""
        return ParkingEnvConfig(layout=self.layout).with_overrides(
            {**self.env_overrides, "obs.mode": self.observation_mode})

    @property
    def appended_inputs(self) -> int:
        """Observation values a ``from_model`` agent may not have had: the brake assist's hold."""
        return ASSIST_HOLD_INPUTS if self.env_config().obs.assist_hold else 0

    @property
    def recipe(self) -> str:
        return "loaded" if self.model else "fine-tuned" if self.from_model else "curriculum"

    @property
    def total_timesteps(self) -> int:
        return self.timesteps or (FINETUNE_TIMESTEPS if self.from_model else DEFAULT_TIMESTEPS)

    @property
    def env_id(self) -> str:
        return f"parking/{self.layout.capitalize()}-v0"

    @property
    def out_dir(self) -> Path:
        if self.out is not None:
            return self.out
        suffix = {"curriculum": "", "fine-tuned": "-finetuned", "loaded": "-loaded"}[self.recipe]
        return Path("runs") / "parking" / f"{self.layout}{suffix}"

    @property
    def eval_name(self) -> str:
        sample_after = "assist_brake" if self.sample_when_held else None
        return evaluation_name(self.eval_seed, self.deterministic, sample_after, self.std_scale)

    @property
    def tables_dir(self) -> Path:
        """Where this evaluation's tables go: the run folder for the standard one, else its own subfolder."""
        return self.out_dir if self.eval_name == "eval" else self.out_dir / self.eval_name

    def settings(self) -> dict[str, Any]:
        """What the run folder is (``toolkit.experiments.rundir``): all that changes the trained agents."""
        settings = {
            "experiment": "parking", "layout": self.layout, "recipe": self.recipe,
            "observation": self.observation_mode, "env_overrides": self.env_overrides,
            "env": resolved(self.env_config()),
        }
        if self.model is not None:
            return {**settings, "model_sha256": model_digests(self.model, self.seeds)}
        settings.update(timesteps_per_seed=self.total_timesteps, n_envs=self.n_envs, ppo=self.ppo.to_dict(),
                        curriculum=self.curriculum and self.from_model is None)
        if self.from_model is not None:
            settings["from_model_sha256"] = model_digests(self.from_model, self.seeds)
        return settings


def run_parking(run: ParkingRun) -> pd.DataFrame:
    """Train (or load) one agent per seed, evaluate it on the evaluation layouts, write the tables."""
    commit = git_commit()  # the code that runs, even if the tree changes before the run ends
    if run.ray:
        run = replace(run, out=run.out_dir.absolute())
    env_kwargs = {"observation_mode": run.observation_mode, "overrides": run.env_overrides}
    check_models(run.seeds, run.model, run.from_model, run.env_id, env_kwargs, run.appended_inputs)
    out = run.out_dir
    check_writable(out)
    with locked(out):
        settings = claim(out, run.settings(), resume=run.resume, force=run.force)
        return _run(run, out, commit, settings)


def _run(run: ParkingRun, out: Path, commit: str, settings: dict[str, Any]) -> pd.DataFrame:
    t0 = time.perf_counter()
    results = run_jobs(_train_seed, [(run, seed, commit) for seed in run.seeds], workers=1, use_ray=run.ray,
                       cpus_per_job=2)
    trainings = dict(zip(run.seeds, results, strict=True))
    run_info = {"git_commit": commit, "experiment": "parking", "settings": settings, "training": trainings}
    layouts = run.eval_layouts or (run.layout,)
    jobs = [
        (run, seed, Path(info["model"]), layout, start)
        for seed, info in trainings.items()
        for layout in layouts
        for start in chunk_starts(run.eval_episodes)
    ]
    t_eval = time.perf_counter()
    run_jobs(_evaluate_chunk, jobs, workers=2, use_ray=run.ray, progress="evaluating" if run.progress else None)
    eval_wall = time.perf_counter() - t_eval
    if run.eval_episodes == 0:  # training only
        write_metadata(out / "run.json", **run_info)
        return pd.DataFrame()
    episodes = collect_evaluation([out / f"seed{s}" / run.eval_name / layout for s in run.seeds for layout in layouts],
                                  run.eval_seed, run.eval_episodes)
    metrics = [c for c in ("success", "collision", "timeout", "episode_length_s", "final_alignment_error_deg",
                           "gear_changes", "path_length_m", "min_lidar_distance_m", "return") if c in episodes]
    table = aggregate(episodes, by=["layout_eval"], metrics=metrics, seed_column="training_seed")
    tables = run.tables_dir
    tables.mkdir(parents=True, exist_ok=True)
    table.to_csv(tables / "aggregated.csv", index=False)
    write_run_table(tables / "table.md", render_table_4_13(table, run),
                    actions_note(run.deterministic, run.sample_when_held, run.std_scale))
    if tables != out:
        write_metadata(out / "run.json", **run_info)
    write_metadata(
        tables / "run.json", **run_info, layout=run.layout, recipe=run.recipe,
        observation=run.observation_mode, env_overrides=run.env_overrides, training_seeds=list(run.seeds),
        deterministic_evaluation=run.deterministic, sampled_when_held=run.sample_when_held, std_scale=run.std_scale,
        eval_seeds=[run.eval_seed, run.eval_seed + run.eval_episodes - 1],
        timesteps_per_seed=None if run.model else run.total_timesteps, n_envs=run.n_envs, ppo=run.ppo.to_dict(),
        eval_layouts=list(layouts), eval_episodes_per_seed_and_layout=run.eval_episodes,
        eval_wall_time_s=round(eval_wall, 1), total_wall_time_s=round(time.perf_counter() - t0, 1),
    )
    return table


def _train_seed(run: ParkingRun, seed: int, commit: str) -> dict[str, Any]:
    if run.model is not None:
        return {"model": str(seed_path(run.model, seed))}
    seed_dir = run.out_dir / f"seed{seed}"
    seed_dir.mkdir(parents=True, exist_ok=True)
    done = finished_training(seed_dir, run.total_timesteps)  # also under --resume: nothing left to train
    if done is not None:
        return done
    use_curriculum = run.curriculum and run.from_model is None
    state_file = seed_dir / "curriculum.json"
    curriculum = Curriculum(phase=1 if use_curriculum else 3)
    if use_curriculum and run.resume and state_file.is_file():
        resume_curriculum(curriculum, state_file, seed_dir)
    start_phase = curriculum.phase
    callbacks = [CurriculumLog(curriculum, state_file)] if use_curriculum else []
    env_kwargs = {"phase": start_phase, "observation_mode": run.observation_mode, "overrides": run.env_overrides}
    result = train(
        run.env_id, env_kwargs, seed_dir, run.total_timesteps, seed=seed, n_envs=run.n_envs, ppo=run.ppo,
        from_model=seed_path(run.from_model, seed), resume=run.resume, progress_bar=run.progress,
        extra_callbacks=callbacks, in_process=True, appended_inputs=run.appended_inputs,
        keep_checkpoints=run.keep_checkpoints,
        episode_log=EpisodeStatsCallback(
            seed_dir / "training_episodes.csv", REWARD_COMPONENTS, time_key="episode_length_s",
            flags={"success": "is_success", "collided": "collision"},
        ),
    )
    info = {
        "model": str(result.model_path), "requested_timesteps": run.total_timesteps,
        "timesteps": result.timesteps, "wall_time_s": round(result.wall_time_s, 1),
        "rollout_time_s": round(result.rollout_time_s, 1), "update_time_s": round(result.update_time_s, 1),
        "resumed_from": result.resumed_from,
        # from the saved state, so a resumed run keeps the switches made before it
        "phase_switches": json.loads(state_file.read_text())["switches"] if state_file.is_file() else [],
        "final_phase": curriculum.phase,
    }
    return record_training(seed_dir, info, commit)


def resume_curriculum(curriculum: Curriculum, state_file: Path, seed_dir: Path) -> None:
    """Put ``curriculum`` back where the checkpoint a ``--resume`` continues from left it: the switches up to
    its step (the ones after it were made in the discarded segment, which is trained again)."""
    checkpoint = latest_checkpoint(seed_dir)
    steps = checkpoint_timesteps(checkpoint) if checkpoint is not None else 0
    switches = [PhaseSwitch(**s) for s in json.loads(state_file.read_text())["switches"]]
    kept = [s for s in switches if s.timesteps is not None and s.timesteps <= steps]
    curriculum.history.extend(kept)
    curriculum.phase = kept[-1].to_phase if kept else curriculum.phase


class CurriculumLog(CurriculumCallback):
    """The parking curriculum callback, also saving its phase and switches (for ``--resume``, Fig. 4.14)."""

    def __init__(self, curriculum: Curriculum, state_file: Path) -> None:
        super().__init__(curriculum, verbose=0)
        self.state_file = state_file

    def _on_step(self) -> bool:
        switches = len(self.curriculum.history)
        keep_going = super()._on_step()
        if len(self.curriculum.history) != switches:
            switch = self.curriculum.history[-1]
            print(f"toolkit: {self.state_file.parent.name}: curriculum phase {switch.from_phase} -> {switch.to_phase} "
                  f"at step {self.num_timesteps} (success {100 * switch.success_rate:.1f}% over its window, "
                  f"{switch.episodes_in_phase} episodes in the phase)", file=sys.stderr, flush=True)
        if len(self.curriculum.history) != switches or not self.state_file.exists():
            state = {"phase": self.curriculum.phase, "switches": [vars(s) for s in self.curriculum.history]}
            self.state_file.write_text(json.dumps(state, indent=2) + "\n")
        return keep_going


def _evaluate_chunk(run: ParkingRun, seed: int, model_path: Path, layout: str, start: int) -> int:
    """Record episodes ``start .. start+99`` of one model on one layout, in the final phase (the thesis's test)."""
    env_kwargs = {"observation_mode": run.observation_mode, "overrides": run.env_overrides}
    return evaluate_chunk(
        parking.ENV_IDS[layout], env_kwargs, model_path, ParkingEpisodeMetrics(),
        min(EVAL_CHUNK, run.eval_episodes - start), run.eval_seed + start,
        chunk_dir(run.out_dir / f"seed{seed}" / run.eval_name / layout, start),
        {"layout_trained": run.layout, "layout_eval": layout, "recipe": run.recipe, "training_seed": seed},
        deterministic=run.deterministic, sample_after="assist_brake" if run.sample_when_held else None,
        std_scale=run.std_scale, first_episode=start,
    )


def collect_parking_episodes(out: Path) -> pd.DataFrame:
    return collect_episodes(out, "seed*/eval/*/chunk*")


def render_table_4_13(table: pd.DataFrame, run: ParkingRun) -> str:
    """Our success rate per evaluation layout next to Table 4.13's baseline and fine-tuned columns."""
    level = "seeds" if len(run.seeds) > 1 else "episodes"
    rows = table[(table["metric"] == "success_pct") & (table["level"] == level)]
    lines = [
        f"Table 4.13 (thesis) beside ours: agent trained on {run.layout} ({run.recipe}), "
        f"{run.eval_episodes} evaluation episodes per layout and seed; 95% CI over {level}.",
        "",
        "| Environment | ours: success [%] | thesis baseline [%] | thesis fine-tuned [%] |",
        "|---|---|---|---|",
    ]
    for _, r in rows.iterrows():
        thesis = THESIS_TABLE_4_13[r["layout_eval"]]
        tuned = "—" if thesis["fine-tuned"] is None else f"{thesis['fine-tuned']:.0f}"
        lines.append(f"| {r['layout_eval']} | {r['mean']:.1f} [{r['ci_low']:.1f}, {r['ci_high']:.1f}] | "
                     f"{thesis['baseline']:.0f} | {tuned} |")
    return "\n".join(lines)
