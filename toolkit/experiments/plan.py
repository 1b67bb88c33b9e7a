"""``toolkit plan``: the Hybrid A* baseline (thesis §4.1, Table 4.4) on the learned agent's evaluation episodes.

Each episode is reset with the seed the learned agent's evaluation uses for it (``EVAL_BASE_SEED + i`` by
default, as ``toolkit parking``), planned at its first decision, followed, and re-planned from where the car
stopped up to ``max_replans`` times (``parking.planning.PlannerPolicy``); the env's own rules judge it. Run
folder, as the other experiments::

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

# Table 4.4 (thesis): its Unity Hybrid A* found a plan in 100% of the episodes and parked in 85% when followed.
THESIS_TABLE_4_4 = {"plan_found_pct": 100.0, "success_pct": 85.0}
PLAN_COLUMNS = ("plan_found", "plans", "planning_time_s", "first_plan_time_s", "planned_length_m",
                "planned_gear_changes", "expansions", "no_plan_reason")


def layouts() -> tuple[str, ...]:
    """The layouts the parking package knows now (``parking.layouts.LAYOUTS``: new ones join by themselves)."""
    from parking.layouts import LAYOUT_NAMES

    return LAYOUT_NAMES


@dataclass(frozen=True)
class PlanRun:
    """What ``toolkit plan`` does; fields are the CLI options of the same name."""

    layout: str = "perpendicular"
    cell: float = 0.5  # closed-set / heuristic cell [m] (HybridAStarConfig.xy_resolution_m)
    episodes: int = EVAL_EPISODES
    eval_seed: int = EVAL_BASE_SEED
    max_replans: int = 2
    out: Path | None = None
    force: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        if self.layout not in layouts():
            raise ToolkitError(f"unknown layout {self.layout!r}; choose one of {', '.join(layouts())}")
        if not (isinstance(self.cell, (int, float)) and math.isfinite(self.cell) and self.cell > 0):
            raise ToolkitError(f"--cell must be a positive number of metres, got {self.cell}")
        if self.episodes < 1:
            raise ToolkitError(f"--episodes must be at least 1, got {self.episodes}")
        if self.eval_seed < 0:
            raise ToolkitError(f"--eval-seed must be >= 0, got {self.eval_seed}")
        if self.max_replans < 0:
            raise ToolkitError(f"--max-replans must be >= 0, got {self.max_replans}")

    def planner_config(self) -> HybridAStarConfig:
        from parking.planning import HybridAStarConfig

        return replace(HybridAStarConfig(), xy_resolution_m=float(self.cell))

    @property
    def out_dir(self) -> Path:
        return self.out if self.out is not None else Path("runs") / "plan" / f"{self.layout}-cell{self.cell:g}"

    @property
    def eval_name(self) -> str:
        from toolkit.experiments.common import evaluation_name

        return evaluation_name(self.eval_seed, True)

    def settings(self) -> dict[str, Any]:
        """What the run folder is: the planner, its re-plan budget and the env it is judged in."""
        from parking.config import ParkingEnvConfig
        from toolkit.experiments.rundir import resolved

        return {"experiment": "plan", "layout": self.layout, "planner": resolved(self.planner_config()),
                "max_replans": self.max_replans, "env": resolved(ParkingEnvConfig(layout=self.layout))}


def plan_metrics(policy: PlannerPolicy) -> Any:
    """The parking episode row plus the planner's statistics (``PlannerPolicy.stats``), for the recorder."""
    from parking.metrics import ParkingEpisodeMetrics

    class PlanEpisodeMetrics(ParkingEpisodeMetrics):
        @property
        def columns(self) -> tuple[str, ...]:
            return (*super().columns, *PLAN_COLUMNS)

        def finish(self) -> dict[str, Any]:
            return {**super().finish(), **{c: policy.stats[c] for c in PLAN_COLUMNS}}

    return PlanEpisodeMetrics()


def _make_env(layout: str) -> Any:
    import parking

    return parking.make_env(layout)  # every lot of the registry has its env id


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
        planner = HybridAStarPlanner(run.planner_config())
        t_table = time.perf_counter()
        planner.rs_table()
        table_s = time.perf_counter() - t_table
        env = _make_env(run.layout)
        policy = PlannerPolicy(env, planner, run.max_replans)
        eval_dir = out / run.eval_name / run.layout
        try:
            for start in chunk_starts(run.episodes):
                n = min(EVAL_CHUNK, run.episodes - start)
                rows = record_episodes(env, policy, plan_metrics(policy), n, base_seed=run.eval_seed + start,
                                       run_dir=chunk_dir(eval_dir, start), first_episode=start,
                                       constants={"layout_eval": run.layout, "planner": "hybrid_astar",
                                                  "cell_m": float(run.cell)})
                for row in rows:
                    if run.progress and (row["episode"] + 1) % 50 == 0:
                        print(f"toolkit: plan {run.layout}: {row['episode'] + 1}/{run.episodes} episodes", flush=True)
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
                       layout=run.layout, cell_m=run.cell, max_replans=run.max_replans,
                       eval_seeds=[run.eval_seed, run.eval_seed + run.episodes - 1], eval_episodes=run.episodes,
                       rs_table_build_s=round(table_s, 2), summary=summary,
                       total_wall_time_s=round(time.perf_counter() - t0, 1))
    return table


def summarize(episodes: pd.DataFrame) -> dict[str, float]:
    """Rates [%] and first-plan time percentiles [s] of one layout's episodes (the issue's targets)."""
    import numpy as np

    t = episodes["first_plan_time_s"].to_numpy(dtype=float)
    t = t[np.isfinite(t)]

    def pct(col: str) -> float:
        return round(100.0 * float(episodes[col].astype(bool).mean()), 2)

    def q(p: float) -> float:
        return round(float(np.percentile(t, p)), 4) if t.size else math.nan

    return {"episodes": int(len(episodes)), "success_pct": pct("success"), "collision_pct": pct("collision"),
            "timeout_pct": pct("timeout"), "plan_found_pct": pct("plan_found"),
            "plan_time_median_s": q(50), "plan_time_p90_s": q(90), "plan_time_p99_s": q(99),
            "plan_time_max_s": round(float(t.max()), 4) if t.size else math.nan,
            "mean_gear_changes": round(float(episodes["gear_changes"].mean()), 3),
            "mean_replans": round(float(episodes["plans"].mean()) - 1.0, 3)}


def render_table(summary: Mapping[str, float], run: PlanRun) -> str:
    """Our plan-and-follow numbers beside Table 4.4's."""
    return "\n".join([
        f"Hybrid A* plan-and-follow on {run.layout} ({summary['episodes']} evaluation episodes from seed "
        f"{run.eval_seed}, {run.cell:g} m cells, <= {run.max_replans} re-plans) beside Table 4.4 (thesis).",
        "",
        "| | plan found [%] | success [%] | collision [%] | timeout [%] | first plan: median / p99 / max [s] |",
        "|---|---|---|---|---|---|",
        f"| ours | {summary['plan_found_pct']:.1f} | {summary['success_pct']:.1f} | {summary['collision_pct']:.1f} | "
        f"{summary['timeout_pct']:.1f} | {summary['plan_time_median_s']:.3f} / {summary['plan_time_p99_s']:.3f} / "
        f"{summary['plan_time_max_s']:.3f} |",
        f"| thesis (Unity) | {THESIS_TABLE_4_4['plan_found_pct']:.0f} | {THESIS_TABLE_4_4['success_pct']:.0f} | — | — "
        "| > 0.8 |",
    ])


def add_plan_parser(sub: Any, formatter: type) -> None:
    """The ``toolkit plan`` subcommand (registered by ``toolkit.cli``)."""
    p = sub.add_parser(
        "plan", formatter_class=formatter, help="Hybrid A* plan-and-follow baseline on a parking layout (thesis §4.1)",
        description="Plan with Hybrid A* and follow the plan on the learned agent's seeded evaluation episodes; "
        "per-episode rows and the tables go to the run folder.",
    )
    p.add_argument("--layout", default="perpendicular",
                   help="parking layout: perpendicular, skewed, parallel or any other in parking.layouts.LAYOUTS "
                   "(default perpendicular)")
    p.add_argument("--cell", type=float, default=0.5, metavar="M",
                   help="closed-set and heuristic grid cell [m] (the thesis's Unity planner: 0.25)")
    p.add_argument("--episodes", type=int, default=EVAL_EPISODES, metavar="N", help="evaluation episodes")
    p.add_argument("--eval-seed", type=int, default=EVAL_BASE_SEED, metavar="N",
                   help="seed of the first episode; episode i uses N+i (the learned agent's evaluation episodes)")
    p.add_argument("--max-replans", type=int, default=2, metavar="K",
                   help="re-plans from where the car stopped when it is not parked (0: plan once, follow once)")
    p.add_argument("--out", type=Path, metavar="DIR", help="run folder (default: runs/plan/<layout>-cell<M>)")
    p.add_argument("--force", action="store_true", help="discard what --out holds when its settings differ")
    p.add_argument("--no-progress", action="store_true", help="no progress lines")


def main_plan(args: Any) -> int:
    """Run ``toolkit plan`` from parsed arguments; prints the run folder and its table."""
    run = PlanRun(layout=args.layout, cell=args.cell, episodes=args.episodes, eval_seed=args.eval_seed,
                  max_replans=args.max_replans, out=args.out, force=args.force, progress=not args.no_progress)
    run_plan(run)
    print(f"run folder: {run.out_dir}")
    print((run.out_dir / "table.md").read_text())
    return 0
