"""The thesis's parking experiments (ch. 4.2–4.3): curriculum training on a layout, evaluation on layouts.

Same run-folder layout as the highway experiments (``toolkit.experiments.highway``)::

    <out>/run.json, aggregated.csv, table.md      Table 4.13-style success rates with 95% CIs
    <out>/seed<k>/model.zip, checkpoints/, tb/, training_episodes.csv, curriculum.json
    <out>/seed<k>/eval/<layout>/chunk<j>/episodes.csv   (another evaluation's: seed<k>/eval-<settings>/...)
    <out>/eval-<settings>/run.json, aggregated.csv, table.md   the tables of an evaluation with other settings

Training from scratch runs the curriculum of §4.2.1 (phase switches on a success rate over a window,
saved in ``curriculum.json`` so ``--resume`` continues in the right phase); ``--from-model`` fine-tunes
another layout's agent in the final phase (the ODD-expansion recipe of §4.3.1).

§4.1's Unity scenes (``parking.scenes``) run the same way: ``--layout garage`` (the two-stage curriculum of
subexperiment 3, or ``one_lot``: subexperiment 1's single training lot) and ``--layout obstacles --level N``
(Table 4.5's levels up to N obstacles, switching at 99.5% success, or N from the start without the curriculum);
both are tested in their final stage, beside Tables 4.3 and 4.7-4.10.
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
from parking.obstacles import FINAL_LEVEL, OBSTACLE_LEVELS
from parking.scenes import (
    CAMERA,
    SCENE_NAMES,
    SCENE_REWARD_COMPONENTS,
    SCENE_SUCCESS_THRESHOLD,
    SCENE_WINDOW,
    SceneEnvConfig,
    scene_config,
)
from toolkit.errors import ToolkitError
from toolkit.evaluation import aggregate
from toolkit.evaluation.thesis import OBSTACLE_TABLES, TABLE_4_3, table_4_13_column
from toolkit.experiments.common import (
    actions_note,
    check_models,
    check_writable,
    chunk_dir,
    chunk_starts,
    collect_episodes,
    collect_evaluation,
    evaluate_chunk,
    evaluation_name,
    file_sha256,
    finished_training,
    model_digests,
    record_training,
    seed_path,
    write_run_table,
)
from toolkit.experiments.options import EVAL_CHUNK, AgentOptions
from toolkit.experiments.rundir import claim, locked, resolved
from toolkit.parallel import run_jobs
from toolkit.runinfo import git_commit, write_metadata
from toolkit.training import PPOConfig, train
from toolkit.training.callbacks import EpisodeStatsCallback
from toolkit.training.imitation import DemoCloning
from toolkit.training.trainer import checkpoint_timesteps, latest_checkpoint

LAYOUTS: tuple[str, ...] = parking.LAYOUT_NAMES  # the CARLA lots, from the registry (parking.layouts.LAYOUTS)
DEFAULT_TIMESTEPS = 10_000_000  # issue target: >= 97% on perpendicular within 10M steps (thesis: ~60M)
FINETUNE_TIMESTEPS = 10_000_000  # §4.3.2: ~10M steps for skewed (parallel needed ~40M)
# §4.2.1: MLP 2×512. The rest are SB3's PPO defaults (the thesis gives none for parking), with a rollout of
# 8192 steps = 1024 per env for the default 8 in-process envs.
THESIS_PPO = PPOConfig(rollout_steps=8192, batch_size=256, gamma=0.99, ent_coef=0.0, net_arch=(512, 512))
# §4.1.1's garage agents (recipe, sensor) -> their Table 4.3 row; the others have none (the no-curriculum control:
# 0% in training, §4.1.1's text; the camera trained on one lot only).
GARAGE_ROWS = {("one_lot", "lidar"): "1: lidar, 1 lot", ("one_lot", CAMERA): "2: camera, 1 lot",
               ("curriculum", "lidar"): "3: lidar, 10 lots"}


def thesis_scene_success(recipe: str, obstacles: int | None, camera: bool = False) -> tuple[float | None, str]:
    """The thesis's test success rate [%] for a §4.1 scene agent and where it is printed; None: not reported.

    The garage's from Table 4.3; an obstacle agent trained and tested with N obstacles from Tables 4.7-4.10's
    diagonal (the thesis reports no test for fewer than 3, nor any camera agent there).
    """
    if obstacles is None:
        row = GARAGE_ROWS.get((recipe, CAMERA if camera else "lidar"))
        source = f"Table 4.3 ({recipe.replace('_', ' ')}{', camera' if camera else ''})"
        return (None if row is None else TABLE_4_3.rows[row]["success_pct"]), source
    table = None if camera else OBSTACLE_TABLES.get(obstacles)
    source = f"Tables 4.7-4.10 (trained and tested with {obstacles} obstacles)"
    return (None if table is None else table.rows[f"{obstacles} obstacles"]["success_pct"]), source


@dataclass(frozen=True, kw_only=True)
class ParkingRun(AgentOptions):
    """What ``toolkit parking`` does; fields (these and ``AgentOptions``') are the CLI options of the same name.

    ``env_overrides`` are dotted ``ParkingEnvConfig`` keys.
    """

    layout: str = "perpendicular"
    n_envs: int = 8
    eval_layouts: tuple[str, ...] = ()  # () = the training layout only
    sample_when_held: bool = False  # most likely actions, but sampled after a decision the brake assist held
    std_scale: float = 1.0  # sampled actions: the policy's standard deviation times this
    curriculum: bool = True
    observation_mode: str = "thesis"
    ppo: PPOConfig = field(default_factory=lambda: THESIS_PPO)
    level: int | None = None  # obstacles: Table 4.5's level by its number of obstacles (None: the final, 6)
    one_lot: bool = False  # garage: train on the one training lot only (§4.1.1 subexperiment 1)
    from_demos: Path | None = None  # behaviour-clone the new policy on these demonstrations before PPO
    bc_epochs: int | None = None  # with from_demos (None: toolkit.experiments.demos.DEFAULT_BC_EPOCHS)

    def __post_init__(self) -> None:
        for layout in (self.layout, *self.eval_layouts):
            if layout not in LAYOUTS + SCENE_NAMES:
                raise ToolkitError(f"unknown layout {layout!r}; choose one of {', '.join(LAYOUTS + SCENE_NAMES)}")
        if self.level is not None and self.layout != "obstacles":
            raise ToolkitError("--level picks the obstacles scene's difficulty (Table 4.5): it needs "
                               "--layout obstacles")
        if self.level is not None and self.level not in OBSTACLE_LEVELS:
            raise ToolkitError(f"unknown obstacle level {self.level} (its number of obstacles, Table 4.5); "
                               f"choose one of {', '.join(str(k) for k in OBSTACLE_LEVELS)}")
        if self.one_lot and self.layout != "garage":
            raise ToolkitError("--one-lot trains the garage on one lot (§4.1.1): it needs --layout garage")
        if self.one_lot and not self.curriculum:
            raise ToolkitError("--one-lot trains in the garage's first stage only; --no-curriculum in its last: "
                               "choose one")
        if self.is_scene and (self.eval_layouts not in ((), (self.layout,)) or self.from_model is not None):
            raise ToolkitError(f"the {self.layout} scene is evaluated on itself only and not fine-tuned from "
                               "another layout (its observation and actions differ)")
        if not self.is_scene and any(layout in SCENE_NAMES for layout in self.eval_layouts):
            raise ToolkitError("the §4.1 scenes take their own agents (other observation and actions): evaluate "
                               "a garage or obstacles agent with --layout garage/obstacles")
        config = self.env_config()  # refuses an unknown observation mode, config key or value
        if self.sample_when_held and not self.deterministic:
            raise ToolkitError("--stochastic-when-held samples only after a held decision; "
                               "--stochastic samples every decision: choose one")
        if self.sample_when_held and not getattr(getattr(config, "assist", None), "enabled", False):
            raise ToolkitError("--stochastic-when-held reacts to the brake assist: it needs assist.enabled "
                               "in the --config")
        super().__post_init__()  # the shared options (RunOptions), after the layout's and env's, as ever
        if not self.std_scale > 0:
            raise ToolkitError(f"--std-scale must be positive, got {self.std_scale}")
        self._check_demos_options()
        if self.std_scale != 1.0 and self.deterministic and not self.sample_when_held:
            raise ToolkitError("--std-scale scales sampled actions: it needs --stochastic or --stochastic-when-held")

    def _check_demos_options(self) -> None:
        if self.from_demos is None and self.bc_epochs is not None:
            raise ToolkitError("--bc-epochs sets the behaviour cloning of --from-demos: it needs --from-demos")
        if self.from_demos is not None and (self.model is not None or self.from_model is not None):
            raise ToolkitError("--from-demos clones the planner into a new policy before PPO; --model and "
                               "--from-model start from a trained one: choose one")
        if self.bc_epochs is not None and self.bc_epochs < 1:
            raise ToolkitError(f"--bc-epochs must be at least 1, got {self.bc_epochs}")

    @property
    def clone_epochs(self) -> int:
        """Behaviour cloning's epochs over the demonstrations (``--bc-epochs``, else the default)."""
        from toolkit.experiments.demos import DEFAULT_BC_EPOCHS

        return DEFAULT_BC_EPOCHS if self.bc_epochs is None else self.bc_epochs

    @property
    def is_scene(self) -> bool:
        """Whether the layout is one of §4.1's Unity scenes (``parking.scenes``) rather than a CARLA lot."""
        return self.layout in SCENE_NAMES

    def env_config(self) -> ParkingEnvConfig | SceneEnvConfig:
        """The training layout's env config with this run's overrides (validated)."""
        if self.observation_mode == CAMERA:
            if not self.is_scene:
                raise ToolkitError("--observation camera is §4.1.1's subexperiment 2: it needs --layout garage or "
                                   "obstacles")
            overrides = {"camera": True, **self.env_overrides}
        else:
            overrides = {**self.env_overrides, "obs.mode": self.observation_mode}
        if self.is_scene:
            return scene_config(self.layout, self.level).with_overrides(overrides)
        return ParkingEnvConfig(layout=self.layout).with_overrides(overrides)

    def env_kwargs(self, **more: Any) -> dict[str, Any]:
        """Keyword arguments of every env this run makes (a scene's level too)."""
        kwargs = {"observation_mode": self.observation_mode, "overrides": self.env_overrides, **more}
        return {**kwargs, "level": self.level} if self.level is not None else kwargs

    @property
    def reward_components(self) -> tuple[str, ...]:
        """The env's reward terms (Table 4.11's, or Eq. (4.4)'s in the scenes)."""
        return SCENE_REWARD_COMPONENTS if self.is_scene else REWARD_COMPONENTS

    @property
    def appended_inputs(self) -> int:
        """Observation values a ``from_model`` agent may not have had: the brake assist's hold."""
        return ASSIST_HOLD_INPUTS if self.env_config().obs.assist_hold else 0

    @property
    def recipe(self) -> str:
        return "loaded" if self.model else "fine-tuned" if self.from_model else "curriculum"

    @property
    def scene_recipe(self) -> str:
        """How a scene's agent trains: the curriculum, the garage's one lot, or the final stage from the start."""
        return "one_lot" if self.one_lot else "curriculum" if self.curriculum else "no_curriculum"

    @property
    def total_timesteps(self) -> int:
        return self.timesteps or (FINETUNE_TIMESTEPS if self.from_model else DEFAULT_TIMESTEPS)

    @property
    def env_id(self) -> str:
        return parking.env_id_of(self.layout)

    @property
    def out_dir(self) -> Path:
        if self.out is not None:
            return self.out
        suffix = {"curriculum": "", "fine-tuned": "-finetuned", "loaded": "-loaded"}[self.recipe]
        if self.is_scene and self.recipe == "curriculum" and self.scene_recipe != "curriculum":
            suffix = f"-{self.scene_recipe.replace('_', '-')}"
        level = f"{FINAL_LEVEL if self.level is None else self.level}" if self.layout == "obstacles" else ""
        return Path("runs") / "parking" / f"{self.layout}{level}{suffix}"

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
        if self.is_scene:
            settings["scene_recipe"] = self.scene_recipe
        if self.model is not None:
            return {**settings, "model_sha256": model_digests(self.model, self.seeds)}
        settings.update(timesteps_per_seed=self.total_timesteps, n_envs=self.n_envs, ppo=self.ppo.to_dict(),
                        curriculum=self.curriculum and self.from_model is None)
        if self.from_model is not None:
            settings["from_model_sha256"] = model_digests(self.from_model, self.seeds)
        if self.from_demos is not None:
            settings.update(from_demos_sha256=file_sha256(self.from_demos), bc_epochs=self.clone_epochs)
        return settings


def run_parking(run: ParkingRun) -> pd.DataFrame:
    """Train (or load) one agent per seed, evaluate it on the evaluation layouts, write the tables."""
    commit = git_commit()  # the code that runs, even if the tree changes before the run ends
    if run.ray:
        run = replace(run, out=run.out_dir.absolute(),
                      from_demos=None if run.from_demos is None else run.from_demos.absolute())
    check_models(run.seeds, run.model, run.from_model, run.env_id, run.env_kwargs(), run.appended_inputs)
    if run.from_demos is not None:
        from toolkit.experiments.demos import check_demos_fit

        check_demos_fit(run.from_demos, run)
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
                           "gear_changes", "path_length_m", "min_lidar_distance_m", "return") if c in episodes
               and not (c == "final_alignment_error_deg" and run.layout == "obstacles")]  # a point target: no axis
    table = aggregate(episodes, by=["layout_eval"], metrics=metrics, seed_column="training_seed")
    tables = run.tables_dir
    tables.mkdir(parents=True, exist_ok=True)
    table.to_csv(tables / "aggregated.csv", index=False)
    render = render_scene_table if run.is_scene else render_table_4_13
    write_run_table(tables / "table.md", render(table, run),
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
    if run.is_scene:  # §4.1.1: stages switch at 99.5% success; the one-lot recipe stays in stage 1
        phases = run.env_config().phases
        curriculum = Curriculum(phases=phases[:1] if run.one_lot else phases, success_threshold=SCENE_SUCCESS_THRESHOLD,
                                window=SCENE_WINDOW, phase=1 if use_curriculum else len(phases))
    else:
        curriculum = Curriculum(phase=1 if use_curriculum else 3)
    if use_curriculum and run.resume and state_file.is_file():
        resume_curriculum(curriculum, state_file, seed_dir)
    start_phase = curriculum.phase
    callbacks = [CurriculumLog(curriculum, state_file)] if use_curriculum else []
    env_kwargs = run.env_kwargs(phase=start_phase)
    cloned = seed_dir / "imitation.json"
    warm_start = None if run.from_demos is None else DemoCloning(
        run.from_demos, run.clone_epochs, run.ppo.gamma, run.ppo.batch_size, seed, cloned)
    result = train(
        run.env_id, env_kwargs, seed_dir, run.total_timesteps, seed=seed, n_envs=run.n_envs, ppo=run.ppo,
        from_model=seed_path(run.from_model, seed), resume=run.resume, progress_bar=run.progress,
        extra_callbacks=callbacks, in_process=True, appended_inputs=run.appended_inputs,
        keep_checkpoints=run.keep_checkpoints, warm_start=warm_start, checkpoint_every=run.checkpoint_every,
        warn_rounding=run.timesteps is not None,  # the defaults are rounded silently
        episode_log=EpisodeStatsCallback(
            seed_dir / "training_episodes.csv", run.reward_components, time_key="episode_length_s",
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
    if warm_start is not None:  # written when this seed's training began (also before a --resume)
        info["imitation"] = json.loads(cloned.read_text())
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
    return evaluate_chunk(
        parking.env_id_of(layout), run.env_kwargs(), model_path, ParkingEpisodeMetrics(run.reward_components),
        min(EVAL_CHUNK, run.eval_episodes - start), run.eval_seed + start,
        chunk_dir(run.out_dir / f"seed{seed}" / run.eval_name / layout, start),
        {"layout_trained": run.layout, "layout_eval": layout, "recipe": run.recipe, "training_seed": seed},
        deterministic=run.deterministic, sample_after="assist_brake" if run.sample_when_held else None,
        std_scale=run.std_scale, first_episode=start,
    )


def render_scene_table(table: pd.DataFrame, run: ParkingRun) -> str:
    """Our test success rate in a §4.1 scene beside the thesis's (Table 4.3 garage, Tables 4.7-4.10 obstacles)."""
    level = "seeds" if len(run.seeds) > 1 else "episodes"
    rows = table[(table["metric"] == "success_pct") & (table["level"] == level)]
    if run.layout == "garage":
        thesis, source = thesis_scene_success(run.scene_recipe, None, run.observation_mode == CAMERA)
        where = "final stage: any of the 10 lots, collisions terminal"
    else:
        n = FINAL_LEVEL if run.level is None else run.level
        thesis, source = thesis_scene_success(run.scene_recipe, n, run.observation_mode == CAMERA)
        where = f"{n} obstacles (Table 4.5 level {OBSTACLE_LEVELS[n].table_level}), collisions terminal"
    lines = [
        f"§4.1.1 (thesis) beside ours: {run.layout} agent ({run.scene_recipe.replace('_', ' ')}), "
        f"{run.eval_episodes} test episodes per seed in the {where}; 95% CI over {level}.",
        "",
        f"| Environment | ours: success [%] | thesis [%], {source} |",
        "|---|---|---|",
    ]
    for _, r in rows.iterrows():
        shown = "—" if thesis is None else f"{thesis:.1f}"
        lines.append(f"| {r['layout_eval']} | {r['mean']:.1f} [{r['ci_low']:.1f}, {r['ci_high']:.1f}] | {shown} |")
    return "\n".join(lines)


def collect_parking_episodes(out: Path) -> pd.DataFrame:
    return collect_episodes(out, "seed*/eval/*/chunk*")


def render_table_4_13(table: pd.DataFrame, run: ParkingRun) -> str:
    """Our success rate per evaluation layout next to the Table 4.13 number that describes the agent."""
    return table_4_13_markdown(table, run.layout, run.recipe, len(run.seeds), run.eval_episodes)


def table_4_13_markdown(table: pd.DataFrame, layout: str, recipe: str, seeds: int, episodes: int) -> str:
    """A run's Table 4.13 rows (its ``aggregated.csv``): per evaluation layout our success rate, the thesis's number
    for such an agent and which column that is (``thesis.table_4_13_column``: none for one trained from scratch
    on skewed or parallel lots)."""
    level = "seeds" if seeds > 1 else "episodes"
    rows = table[(table["metric"] == "success_pct") & (table["level"] == level)]
    lines = [
        f"Table 4.13 (thesis) beside ours: agent trained on {layout} ({recipe}), "
        f"{episodes} evaluation episodes per layout and seed; 95% CI over {level}.",
        "",
        "| Environment | ours: success [%] | thesis [%] | compared with |",
        "|---|---|---|---|",
    ]
    for _, r in rows.iterrows():
        thesis, column = table_4_13_column(layout, recipe, r["layout_eval"])
        shown = "—" if thesis is None else f"{thesis:.0f}"
        lines.append(f"| {r['layout_eval']} | {r['mean']:.1f} [{r['ci_low']:.1f}, {r['ci_high']:.1f}] | {shown} | "
                     f"{column} |")
    return "\n".join(lines)
