"""``toolkit plan``: the Hybrid A* baseline (thesis §4.1, Tables 4.4 and 4.6) on the learned agent's evaluation
episodes, on every layout: the CARLA lots, the garage and the obstacle levels (``--layout obstacles --level N``).

Each episode is reset with the seed the learned agent's evaluation uses for it (``EVAL_BASE_SEED + i`` by
default, as ``toolkit parking``), in the env the learned agent is tested in (a scene's final stage, the same
level), planned at its first decision, followed, and re-planned from where the car stopped up to
``max_replans`` times (``parking.planning.PlannerPolicy``); the env's own rules judge it. Run folder, as the
other experiments::

    <out>/run.json, aggregated.csv, table.md
    <out>/<eval name>/<layout>/chunk<j>/episodes.csv     one row per episode, resumable
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from toolkit.errors import ToolkitError
from toolkit.experiments.options import EVAL_BASE_SEED, EVAL_EPISODES  # as the learned agent's evaluation

if TYPE_CHECKING:  # the CLI imports this module to build its parser: numpy, pandas and the env load on use
    import pandas as pd

    from parking.planning import HybridAStarConfig, PlannerPolicy

# What §4.1.1's text adds to the Hybrid A* rows of Tables 4.4 and 4.6 (the rows themselves come from the thesis data
# file, toolkit.evaluation.thesis): the garage's planner (25 cm cells) found a plan in 100% of the episodes; at the
# final obstacle level, 1.2 m cells (not in the table) parked in 69% at 0.17 s per plan. The lots have no planner
# row of their own in the thesis: they are shown beside Table 4.4's.
GARAGE_CELL_M = 0.25
GARAGE_PLAN_FOUND_PCT = 100.0
OBSTACLES_COARSE = {1.2: {"success_pct": 69.0, "plan_time_s": 0.17}}
PLAN_COLUMNS = ("plan_found", "plans", "planning_time_s", "first_plan_time_s", "planned_length_m",
                "planned_gear_changes", "expansions", "no_plan_reason")


def layouts() -> tuple[str, ...]:
    """The layouts the parking package knows now: the lots of ``parking.layouts.LAYOUTS`` (new ones join by
    themselves) and §4.1's scenes (``parking.scenes.SCENE_NAMES``)."""
    from parking.layouts import LAYOUT_NAMES
    from parking.scenes import SCENE_NAMES

    return LAYOUT_NAMES + SCENE_NAMES


@dataclass(frozen=True)
class PlanRun:
    """What ``toolkit plan`` does; fields are the CLI options of the same name."""

    layout: str = "perpendicular"
    level: int | None = None  # obstacles: Table 4.5's level by its number of obstacles (None: the final, 6)
    cell: float = 0.5  # closed-set / heuristic cell [m] (HybridAStarConfig.xy_resolution_m)
    episodes: int = EVAL_EPISODES
    eval_seed: int = EVAL_BASE_SEED
    max_replans: int = 2
    cruise: float = 1.5  # the follower's cruise speed [m/s] (PlannerPolicy.cruise_mps)
    preview: bool = True  # the follower's curvature preview (PathFollower)
    fit_time: bool = True  # faster than ``cruise`` where a plan would not fit half the time left (PlannerPolicy)
    figures: int = 0  # the first N episodes replayed and drawn: planned against driven path (PNG) and a GIF
    out: Path | None = None
    force: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        from parking.config import VehicleConfig
        from parking.obstacles import OBSTACLE_LEVELS

        if self.layout not in layouts():
            raise ToolkitError(f"unknown layout {self.layout!r}; choose one of {', '.join(layouts())}")
        if self.level is not None and self.layout != "obstacles":  # the words of toolkit parking's checks
            raise ToolkitError("--level picks the obstacles scene's difficulty (Table 4.5): it needs "
                               "--layout obstacles")
        if self.level is not None and self.level not in OBSTACLE_LEVELS:
            raise ToolkitError(f"unknown obstacle level {self.level} (its number of obstacles, Table 4.5); "
                               f"choose one of {', '.join(str(k) for k in OBSTACLE_LEVELS)}")
        top = VehicleConfig().max_speed_mps
        if not (isinstance(self.cruise, (int, float)) and math.isfinite(self.cruise) and 0 < self.cruise <= top):
            raise ToolkitError(f"--cruise must be a speed in (0, {top:g}] m/s (the car's top speed), got {self.cruise}")
        if not (isinstance(self.cell, (int, float)) and math.isfinite(self.cell) and self.cell > 0):
            raise ToolkitError(f"--cell must be a positive number of metres, got {self.cell}")
        if self.episodes < 1:
            raise ToolkitError(f"--episodes must be at least 1, got {self.episodes}")
        if self.eval_seed < 0:
            raise ToolkitError(f"--eval-seed must be >= 0, got {self.eval_seed}")
        if self.max_replans < 0:
            raise ToolkitError(f"--max-replans must be >= 0, got {self.max_replans}")
        if not 0 <= self.figures <= self.episodes:
            raise ToolkitError(f"--figures must be in [0, --episodes] ({self.episodes}), got {self.figures}")

    def planner_config(self) -> HybridAStarConfig:
        from parking.planning import HybridAStarConfig

        return replace(HybridAStarConfig(), xy_resolution_m=float(self.cell))

    @property
    def effective_level(self) -> int | None:
        """The obstacle level the episodes are played at (the final one unless ``level`` says), else None."""
        from parking.obstacles import FINAL_LEVEL

        return (FINAL_LEVEL if self.level is None else self.level) if self.layout == "obstacles" else None

    @property
    def name(self) -> str:
        """The layout, with its level for the obstacles (``obstacles6``), as ``toolkit parking`` names its runs."""
        return f"{self.layout}{'' if self.effective_level is None else self.effective_level}"

    @property
    def out_dir(self) -> Path:
        return self.out if self.out is not None else Path("runs") / "plan" / f"{self.name}-cell{self.cell:g}"

    def env_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the env (a scene's level, as the learned agent's evaluation makes it)."""
        return {} if self.effective_level is None else {"level": self.effective_level}

    def env_config(self) -> Any:
        """The env's config: a lot's ``ParkingEnvConfig`` or a scene's ``SceneEnvConfig`` (its test stage)."""
        from parking.config import ParkingEnvConfig
        from parking.scenes import SCENE_NAMES, scene_config

        if self.layout in SCENE_NAMES:
            return scene_config(self.layout, self.effective_level)
        return ParkingEnvConfig(layout=self.layout)

    def follower(self) -> dict[str, Any]:
        """``PlannerPolicy``'s follower settings."""
        return {"cruise_mps": float(self.cruise), "preview": self.preview, "time_share": 0.5 if self.fit_time else None}

    @property
    def eval_name(self) -> str:
        from toolkit.experiments.common import evaluation_name

        return evaluation_name(self.eval_seed, True)

    def settings(self) -> dict[str, Any]:
        """What the run folder is: the planner, its re-plan budget and the env it is judged in."""
        from toolkit.experiments.rundir import resolved

        return {"experiment": "plan", "layout": self.layout, "planner": resolved(self.planner_config()),
                "max_replans": self.max_replans, "follower": self.follower(), "env": resolved(self.env_config())}


def plan_metrics(policy: PlannerPolicy, reward_components: tuple[str, ...] | None = None) -> Any:
    """The parking episode row (with the env's reward terms: a scene's are Eq. (4.4)'s) plus the planner's
    statistics (``PlannerPolicy.stats``), for the recorder."""
    from parking.metrics import ParkingEpisodeMetrics

    class PlanEpisodeMetrics(ParkingEpisodeMetrics):
        @property
        def columns(self) -> tuple[str, ...]:
            return (*super().columns, *PLAN_COLUMNS)

        def finish(self) -> dict[str, Any]:
            return {**super().finish(), **{c: policy.stats[c] for c in PLAN_COLUMNS}}

    return PlanEpisodeMetrics() if reward_components is None else PlanEpisodeMetrics(reward_components)


def _make_env(run: PlanRun, render_mode: str | None = None) -> Any:
    import gymnasium as gym

    import parking

    # every lot and scene has its env id
    return gym.make(parking.env_id_of(run.layout), render_mode=render_mode, **run.env_kwargs())


def _reward_components(layout: str) -> tuple[str, ...]:
    from parking.env import REWARD_COMPONENTS
    from parking.scenes import SCENE_NAMES, SCENE_REWARD_COMPONENTS

    return SCENE_REWARD_COMPONENTS if layout in SCENE_NAMES else REWARD_COMPONENTS


def run_plan(run: PlanRun) -> pd.DataFrame:
    """Plan and follow ``run.episodes`` evaluation episodes, write the rows and tables; returns the table."""
    from parking.planning import HybridAStarPlanner, PlannerPolicy
    from toolkit.evaluation import aggregate, record_episodes
    from toolkit.experiments.common import EVAL_CHUNK, check_writable, chunk_dir, chunk_starts, collect_evaluation
    from toolkit.experiments.rundir import claim, locked
    from toolkit.runinfo import git_commit, write_metadata

    commit = git_commit()
    out = run.out_dir
    check_writable(out)
    with locked(out):
        settings = claim(out, run.settings(), force=run.force)
        t0 = time.perf_counter()
        env = _make_env(run)
        planner = HybridAStarPlanner(run.planner_config(), vehicle=env.unwrapped.config.vehicle)  # the env's car
        t_table = time.perf_counter()
        planner.rs_table()
        table_s = time.perf_counter() - t_table
        policy = PlannerPolicy(env, planner, run.max_replans, **run.follower())
        eval_dir = out / run.eval_name / run.layout
        constants: dict[str, Any] = {"layout_eval": run.layout, "planner": "hybrid_astar", "cell_m": float(run.cell)}
        if run.effective_level is not None:
            constants["level"] = run.effective_level
        try:
            for start in chunk_starts(run.episodes):
                n = min(EVAL_CHUNK, run.episodes - start)
                rows = record_episodes(env, policy, plan_metrics(policy, _reward_components(run.layout)), n,
                                       base_seed=run.eval_seed + start, run_dir=chunk_dir(eval_dir, start),
                                       first_episode=start, constants=constants)
                for row in rows:
                    if run.progress and (row["episode"] + 1) % 50 == 0:
                        print(f"toolkit: plan {run.name}: {row['episode'] + 1}/{run.episodes} episodes", flush=True)
        finally:
            env.close()
        episodes = collect_evaluation([eval_dir], run.eval_seed, run.episodes)
        metrics = ["success", "collision", "timeout", "plan_found", "gear_changes", "planning_time_s",
                   "first_plan_time_s", "planned_length_m", "path_length_m", "plans"]
        table = aggregate(episodes, by=["layout_eval"], metrics=[m for m in metrics if m in episodes])
        table.to_csv(out / "aggregated.csv", index=False)
        summary = summarize(episodes)
        (out / "table.md").write_text(render_table(summary, run) + "\n")
        write_metadata(out / "run.json", git_commit=commit, experiment="plan", settings=settings,
                       layout=run.layout, level=run.effective_level, cell_m=run.cell, max_replans=run.max_replans,
                       eval_seeds=[run.eval_seed, run.eval_seed + run.episodes - 1], eval_episodes=run.episodes,
                       rs_table_build_s=round(table_s, 2), summary=summary,
                       total_wall_time_s=round(time.perf_counter() - t0, 1))
        if run.figures:
            draw_episodes(run, episodes)
    return table


def draw_episodes(run: PlanRun, episodes: pd.DataFrame) -> list[Path]:
    """The first ``run.figures`` episodes replayed (the planner and follower are deterministic, so each is the
    recorded one: checked against its row) and drawn into ``<out>/figures/``: ``episode<seed>.png``, every plan
    beside the driven path and the car's footprints, and ``episode<seed>.gif``."""
    from parking.planning import HybridAStarPlanner, PlannerPolicy
    from parking.render import plot_trajectory, run_episode, save_video

    env = _make_env(run, render_mode="rgb_array")
    planner = HybridAStarPlanner(run.planner_config(), vehicle=env.unwrapped.config.vehicle)
    policy = PlannerPolicy(env, planner, run.max_replans, **run.follower())
    figures = run.out_dir / "figures"
    written: list[Path] = []
    try:
        for i in range(run.figures):
            seed = run.eval_seed + i
            policy.reset(seed)
            info, frames = run_episode(env, policy, seed=seed, frames=True)
            recorded = episodes[episodes["seed"] == seed].iloc[0]
            if info.get("termination_reason") != recorded["termination_reason"]:
                raise ToolkitError(f"episode {seed} replayed as {info.get('termination_reason')!r}, recorded as "
                                   f"{recorded['termination_reason']!r}: the figures would not show it")
            title = (f"{run.name}, {run.cell:g} m cells, seed {seed}: {info['termination_reason']}, "
                     f"{len(policy.plans)} plan(s)")
            written.append(save_video(frames, figures / f"episode{seed}.gif"))
            plot_trajectory(env, figures / f"episode{seed}.png", title=title, planned=[p.poses for p in policy.plans])
            written.append(figures / f"episode{seed}.png")
    finally:
        env.close()
    return written


def summarize(episodes: pd.DataFrame) -> dict[str, Any]:
    """Rates [%], first-plan time percentiles [s] and means of one layout's episodes (the issue's targets), and
    how often each no-path reason ended the first plan."""
    import numpy as np

    t = episodes["first_plan_time_s"].to_numpy(dtype=float)
    t = t[np.isfinite(t)]

    def pct(col: str) -> float:
        return round(100.0 * float(episodes[col].astype(bool).mean()), 2)

    def q(p: float) -> float:
        return round(float(np.percentile(t, p)), 4) if t.size else math.nan

    reasons = episodes["no_plan_reason"].astype("string").fillna("")  # read back from csv: NaN where none
    return {"episodes": int(len(episodes)), "success_pct": pct("success"), "collision_pct": pct("collision"),
            "timeout_pct": pct("timeout"), "plan_found_pct": pct("plan_found"),
            "plan_time_median_s": q(50), "plan_time_p90_s": q(90), "plan_time_p99_s": q(99),
            "plan_time_max_s": round(float(t.max()), 4) if t.size else math.nan,
            "mean_gear_changes": round(float(episodes["gear_changes"].mean()), 3),
            "mean_planned_length_m": round(float(episodes["planned_length_m"].mean()), 2),
            "mean_replans": round(float(episodes["plans"].mean()) - 1.0, 3),
            "no_plan_reasons": {str(k): int(v) for k, v in reasons[reasons != ""].value_counts().items()}}


def thesis_row(run: PlanRun) -> tuple[str, dict[str, float]]:
    """The thesis's Hybrid A* numbers to show beside a run: Table 4.6's for the obstacles at the final level
    (the row of the run's cell size where the thesis has one), Table 4.4's (the garage) for the rest; the
    source's name with it."""
    from parking.obstacles import FINAL_LEVEL
    from toolkit.evaluation.thesis import TABLE_4_4, TABLE_4_6

    def planner_row(table: Any) -> dict[str, float]:
        row = table.rows["Hybrid A*"]
        return {"success_pct": row["success_pct"], "plan_time_s": row["first_plan_time_s"],
                **({"mean_gear_changes": row["gear_changes"]} if "gear_changes" in row else {})}

    if run.layout == "obstacles":
        if run.effective_level != FINAL_LEVEL:
            return f"Table 4.6 reports the final level ({FINAL_LEVEL} obstacles) only", {}
        by_cell = {0.5: planner_row(TABLE_4_6), **OBSTACLES_COARSE}  # Table 4.6's planner used 0.5 m cells
        cell = min(by_cell, key=lambda c: abs(c - run.cell))
        return f"Table 4.6, {cell:g} m cells", by_cell[cell]
    return (f"Table 4.4, garage, {GARAGE_CELL_M:g} m cells",
            {"plan_found_pct": GARAGE_PLAN_FOUND_PCT, **planner_row(TABLE_4_4)})


def render_table(summary: Mapping[str, Any], run: PlanRun) -> str:
    """Our plan-and-follow numbers beside the thesis's (:func:`thesis_row`)."""
    source, thesis = thesis_row(run)

    def shown(key: str, fmt: str) -> str:
        return format(thesis[key], fmt) if key in thesis else "—"

    lines = [
        f"Hybrid A* plan-and-follow on {run.name} ({summary['episodes']} evaluation episodes from seed "
        f"{run.eval_seed}, {run.cell:g} m cells, <= {run.max_replans} re-plans)"
        + (f" beside the thesis ({source})." if thesis else f"; {source}."),
        "",
        "| | plan found [%] | success [%] | collision [%] | timeout [%] | gear inversions | "
        "first plan: median / p99 / max [s] |",
        "|---|---|---|---|---|---|---|",
        f"| ours | {summary['plan_found_pct']:.1f} | {summary['success_pct']:.1f} | {summary['collision_pct']:.1f} | "
        f"{summary['timeout_pct']:.1f} | {summary['mean_gear_changes']:.2f} | {summary['plan_time_median_s']:.3f} / "
        f"{summary['plan_time_p99_s']:.3f} / {summary['plan_time_max_s']:.3f} |",
    ]
    if thesis:
        lines.append(f"| thesis (Unity) | {shown('plan_found_pct', '.0f')} | {shown('success_pct', '.0f')} | — | — | "
                     f"{shown('mean_gear_changes', '.2f')} | {shown('plan_time_s', '.3f')} per plan |")
    return "\n".join(lines)


def add_plan_parser(sub: Any, formatter: type) -> None:
    """The ``toolkit plan`` subcommand (registered by ``toolkit.cli``)."""
    p = sub.add_parser(
        "plan", formatter_class=formatter, help="Hybrid A* plan-and-follow baseline on a parking layout (thesis §4.1)",
        description="Plan with Hybrid A* and follow the plan on the learned agent's seeded evaluation episodes "
        "(a scene's test stage, as toolkit parking tests it); per-episode rows and the tables go to the run folder.",
    )
    p.add_argument("--layout", default="perpendicular",
                   help="parking layout: perpendicular, skewed, parallel (or any other in parking.layouts.LAYOUTS), "
                   "or a §4.1 scene: garage, obstacles (default perpendicular)")
    p.add_argument("--level", type=int, metavar="N",
                   help="obstacles: Table 4.5's level by its number of obstacles, 0, 1, 3, 4, 5 or 6 (default 6)")
    p.add_argument("--cell", type=float, default=0.5, metavar="M",
                   help="closed-set and heuristic grid cell [m] (the thesis's Unity planner: 0.25)")
    p.add_argument("--episodes", type=int, default=EVAL_EPISODES, metavar="N", help="evaluation episodes")
    p.add_argument("--eval-seed", type=int, default=EVAL_BASE_SEED, metavar="N",
                   help="seed of the first episode; episode i uses N+i (the learned agent's evaluation episodes)")
    p.add_argument("--max-replans", type=int, default=2, metavar="K",
                   help="re-plans from where the car stopped when it is not parked (0: plan once, follow once)")
    p.add_argument("--cruise", type=float, default=1.5, metavar="M/S", help="the path follower's cruise speed")
    p.add_argument("--fixed-speed", action="store_true",
                   help="follow at --cruise throughout (default: faster where a plan would take more than half the "
                   "episode's time left)")
    p.add_argument("--no-preview", action="store_true",
                   help="steer by the path's curvature where the car is, not over the coming decision's stretch")
    p.add_argument("--figures", type=int, default=0, metavar="N",
                   help="also draw the first N episodes into <out>/figures/: planned against driven path (PNG), "
                   "and a GIF of each")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="run folder (default: runs/plan/<layout>-cell<M>, obstacles: runs/plan/obstacles<N>-cell<M>)")
    p.add_argument("--force", action="store_true", help="discard what --out holds when its settings differ")
    p.add_argument("--no-progress", action="store_true", help="no progress lines")


def main_plan(args: Any) -> int:
    """Run ``toolkit plan`` from parsed arguments; prints the run folder and its table."""
    run = PlanRun(layout=args.layout, level=args.level, cell=args.cell, episodes=args.episodes,
                  eval_seed=args.eval_seed, max_replans=args.max_replans, cruise=args.cruise,
                  preview=not args.no_preview, fit_time=not args.fixed_speed, figures=args.figures, out=args.out,
                  force=args.force, progress=not args.no_progress)
    run_plan(run)
    print(f"run folder: {run.out_dir}")
    print((run.out_dir / "table.md").read_text())
    return 0
