"""``toolkit demos``: Hybrid A* plan-and-follow (``parking.planning.PlannerPolicy``) recorded as demonstrations
for behaviour cloning (``toolkit parking --from-demos``, ``toolkit.training.imitation``).

The env is the one ``toolkit parking`` trains and tests in for the same ``--layout``, ``--observation``,
``--config``/``--set`` and ``--level`` (``ParkingRun.env_id`` and ``env_kwargs``), so the observations are those
the agent will see; by default in the final curriculum phase (the test conditions), ``--phase`` for another.
Episode ``i`` is reset with seed ``--seed + i``. With ``--noise SIGMA`` each decision steps the planner's action
plus Gaussian noise of std SIGMA (clipped to the action space, drawn from a generator seeded with the episode's
seed) while the row keeps the clean action as the label: DART (Laskey et al. 2017, "DART: Noise injection for
robust imitation learning"), so the demonstrations show the expert recovering from the states its learner will
drift into. The rows, and the recording's settings as the file's metadata: ``toolkit.training.demos``.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from toolkit.errors import ToolkitError

if TYPE_CHECKING:  # the CLI imports this module to build its parser: the env and SB3 load on use
    import gymnasium as gym
    import numpy as np

    from toolkit.experiments.parking import ParkingRun

# Neither the standard evaluation episodes (1,000,000 + i, toolkit.experiments.options.EVAL_BASE_SEED) nor the
# range settings were chosen on (2,000,000 + i, docs/findings.md): demonstrations never show a test lot.
DEMO_BASE_SEED = 3_000_000
BATCH_EPISODES = 20  # episodes per parquet row group: a few thousand rows, and little lost to a kill -9
PROGRESS_EVERY = 50  # episodes between progress lines, as toolkit plan's
# --from-demos's epochs: the measured cloning run's (142k noisy planner pairs, the 64x64 actor, 88 epochs: 36%
# phase-1 and 21% test-phase success with no RL; the lead engineer's notes on parking learning, "Planner
# demonstrations").
DEFAULT_BC_EPOCHS = 88
MISSING = "(none)"  # a setting one side of a comparison lacks (recorded by older or newer code)


@dataclass(frozen=True)
class DemoRun:
    """What ``toolkit demos`` does; fields are the CLI options of the same name (``env_overrides``: the resolved
    ``--config`` and ``--set``, as ``ParkingRun``'s)."""

    layout: str = "perpendicular"
    episodes: int = 100
    noise: float = 0.0  # DART: std of the Gaussian noise added to the executed action (module docstring)
    observation_mode: str = "thesis"
    env_overrides: dict[str, Any] = field(default_factory=dict)
    level: int | None = None
    phase: int | None = None  # None: the env's final phase (the test conditions), as toolkit parking tests in
    seed: int = DEMO_BASE_SEED
    out: Path | None = None
    force: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ToolkitError(f"--episodes must be at least 1, got {self.episodes}")
        if not (isinstance(self.noise, (int, float)) and math.isfinite(self.noise) and self.noise >= 0):
            raise ToolkitError(f"--noise must be a finite number >= 0, got {self.noise}")
        if self.seed < 0:
            raise ToolkitError(f"--seed must be >= 0, got {self.seed}")
        if self.observation_mode == "camera":
            raise ToolkitError("toolkit demos records vector observations (a fixed-length float32 column); "
                               "--observation camera gives an image and state: choose thesis or ego_frame")
        phases = len(self.parking.env_config().phases)  # the layout's, level's and config's checks first
        if self.phase is not None and not 1 <= self.phase <= phases:
            raise ToolkitError(f"--phase must be one of {', '.join(str(p) for p in range(1, phases + 1))} (the "
                               f"{self.layout} curriculum's phases), got {self.phase}")

    @functools.cached_property
    def parking(self) -> ParkingRun:
        """The ``toolkit parking`` run whose env these demonstrations are recorded in (its checks included)."""
        from toolkit.experiments.parking import ParkingRun

        return ParkingRun(layout=self.layout, observation_mode=self.observation_mode,
                          env_overrides=self.env_overrides, level=self.level)

    @property
    def out_path(self) -> Path:
        if self.out is not None:
            return self.out
        level = "" if self.level is None else str(self.level)
        name = f"{self.layout}{level}-{self.observation_mode}-seed{self.seed}-{self.episodes}ep-noise{self.noise:g}"
        return Path("runs") / "demos" / f"{name}.parquet"

    def make_env(self) -> gym.Env:
        """The env, made as ``toolkit parking`` makes its training and evaluation envs."""
        import gymnasium as gym

        from toolkit.training.trainer import import_env_package

        run = self.parking
        import_env_package(run.env_id)
        return gym.make(run.env_id, **run.env_kwargs(**({} if self.phase is None else {"phase": self.phase})))


def recorded_for(run: ParkingRun) -> dict[str, Any]:
    """The env ``run``'s agent trains in, as demonstrations for it must have been recorded in: its fully resolved
    config (layout or scene and level, observation, every setting; the phase aside, since demonstrations may
    come from another curriculum phase than training starts in)."""
    from toolkit.experiments.rundir import resolved

    return {key: value for key, value in resolved(run.env_config()).items() if key != "phase"}


def check_demos_fit(path: Path, run: ParkingRun) -> dict[str, Any]:
    """The settings of the demonstrations in ``path``; refuses, naming the first settings that differ,
    demonstrations recorded for another env than ``run``'s."""
    from toolkit.training.demos import demo_settings

    settings = demo_settings(path)
    there, here = _flat(settings.get("recorded_for", {})), _flat(recorded_for(run))
    differ = [key for key in {**here, **there} if there.get(key, MISSING) != here.get(key, MISSING)]
    if differ:
        shown = "; ".join(f"{key} {there.get(key, MISSING)!r} there, {here.get(key, MISSING)!r} here"
                          for key in differ[:3])
        more = f" (and {len(differ) - 3} more)" if len(differ) > 3 else ""
        raise ToolkitError(f"demonstrations {path} were recorded for another env: {shown}{more}; record them "
                           "with this run's --layout, --observation, --config, --set and --level")
    return settings


def _flat(value: Any, prefix: str = "") -> dict[str, Any]:
    """A resolved config as {dotted key: value}, in the config's order; a list of sections (the phases) numbered
    from 1, as the ``phases.<n>.<field>`` overrides are."""
    if isinstance(value, dict) and value:
        items: Any = value.items()
    elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        items = enumerate(value, 1)
    else:
        return {prefix: value}
    flat: dict[str, Any] = {}
    for key, item in items:
        flat.update(_flat(item, f"{prefix}.{key}" if prefix else str(key)))
    return flat


def play_episode(env: gym.Env, policy: Any, seed: int, noise: float) -> dict[str, Any]:
    """One planner episode from ``reset(seed=seed)``: its rows' columns (``toolkit.training.demos.COLUMNS``,
    without the episode index). The label is the planner's action; the executed one adds the seeded noise."""
    import numpy as np

    space = env.action_space
    rng = np.random.default_rng(seed)
    policy.reset(seed)
    obs, _ = env.reset(seed=seed)
    rows: dict[str, list[Any]] = {c: [] for c in ("obs", "action", "executed", "reward", "terminated", "truncated")}
    while True:
        label = np.asarray(policy(obs), dtype=np.float32)
        executed = _noisy(label, noise, rng, space.low, space.high)
        rows["obs"].append(obs)
        rows["action"].append(label)
        rows["executed"].append(executed)
        obs, reward, terminated, truncated, info = env.step(executed)
        rows["reward"].append(float(reward))
        rows["terminated"].append(bool(terminated))
        rows["truncated"].append(bool(truncated))
        if terminated or truncated:
            break
    steps = len(rows["reward"])
    return {**{k: np.asarray(v) for k, v in rows.items()}, "seed": np.full(steps, seed), "step": np.arange(steps),
            "is_success": np.full(steps, bool(info.get("is_success", False))),
            "termination_reason": np.full(steps, str(info.get("termination_reason", "")), dtype=object)}


def _noisy(label: np.ndarray, noise: float, rng: np.random.Generator, low: np.ndarray, high: np.ndarray
           ) -> np.ndarray:
    """``label`` plus N(0, noise²) per element, clipped to [low, high], as float32 (the action space's dtype)."""
    import numpy as np

    return np.clip(label.astype(np.float64) + rng.normal(0.0, noise, label.shape), low, high).astype(np.float32)


def record_demos(run: DemoRun) -> dict[str, Any]:
    """Record ``run.episodes`` planner episodes into ``run.out_path``; returns the recording's summary."""
    from parking.planning import HybridAStarPlanner, PlannerPolicy
    from toolkit.experiments.plan import PlanRun
    from toolkit.experiments.rundir import resolved
    from toolkit.runinfo import command_line, git_commit, utc_now
    from toolkit.training.demos import DemoWriter

    path = run.out_path
    if path.exists() and not run.force:
        raise ToolkitError(f"{path} exists: --force replaces it, or choose another --out")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ToolkitError(f"cannot write {path}: {exc.strerror or exc}") from None
    plan = PlanRun(layout=run.layout, level=run.parking.level)  # toolkit plan's planner and follower defaults
    env = run.make_env()
    try:
        planner = HybridAStarPlanner(plan.planner_config(), vehicle=env.unwrapped.config.vehicle)  # the env's car
        policy = PlannerPolicy(env, planner, plan.max_replans, **plan.follower())
        settings = {
            "recorded_for": recorded_for(run.parking), "env_overrides": run.env_overrides,
            "phase": env.unwrapped.get_phase(), "noise": float(run.noise),
            "first_seed": run.seed, "episodes_requested": run.episodes, "expert": "hybrid_astar",
            "planner": resolved(plan.planner_config()), "max_replans": plan.max_replans,
            "follower": plan.follower(), "command": command_line(), "git_commit": git_commit(),
            "started_utc": utc_now(),
        }
        obs_dim, action_dim = env.observation_space.shape[0], env.action_space.shape[0]
        summary = {"path": str(path), "episodes": 0, "pairs": 0, "successes": 0}
        t0 = time.perf_counter()
        try:
            with DemoWriter(path, obs_dim, action_dim, settings, BATCH_EPISODES) as writer:
                for i in range(run.episodes):
                    episode = play_episode(env, policy, run.seed + i, run.noise)
                    writer.add({**episode, "episode": [i] * len(episode["step"])})
                    summary["episodes"] += 1
                    summary["pairs"] += len(episode["step"])
                    summary["successes"] += int(episode["is_success"][0])
                    if run.progress and (i + 1) % PROGRESS_EVERY == 0:
                        print(f"toolkit: demos {run.layout}: {i + 1}/{run.episodes} episodes, "
                              f"{summary['pairs']} pairs", flush=True)
        except KeyboardInterrupt:
            print(f"toolkit: {path} holds the {summary['episodes']} episodes recorded before the interrupt",
                  file=sys.stderr)
            raise
    finally:
        env.close()
    wall = time.perf_counter() - t0
    return {**summary, "success_pct": round(100.0 * summary["successes"] / summary["episodes"], 2),
            "wall_time_s": round(wall, 2), "pairs_per_s": round(summary["pairs"] / wall, 1)}


def add_demos_parser(sub: Any, formatter: type, add_set: Any) -> None:
    """The ``toolkit demos`` subcommand (registered by ``toolkit.cli``, which gives its ``--set``)."""
    p = sub.add_parser(
        "demos", formatter_class=formatter,
        help="record Hybrid A* parking episodes as demonstrations for behaviour cloning (--from-demos)",
        description="Drive seeded parking episodes with the Hybrid A* planner and its path follower in the env "
        "toolkit parking trains and tests in (same --layout, --observation, --config, --set, --level) and write "
        "one parquet row per decision: the observation, the planner's action (the label), the executed action "
        "(with --noise: the label plus Gaussian noise, DART), reward and the episode's outcome.",
    )
    p.add_argument("--layout", default="perpendicular",
                   help="perpendicular, skewed, parallel, or a §4.1 scene: garage, obstacles (default perpendicular)")
    p.add_argument("--episodes", type=int, default=100, metavar="N", help="episodes to record")
    p.add_argument("--noise", type=float, default=0.0, metavar="SIGMA",
                   help="std of the Gaussian noise added to each executed action (clipped to the action space, "
                   "seeded by the episode's seed); the rows keep the clean action as the label")
    p.add_argument("--observation", default="thesis", choices=["thesis", "ego_frame", "camera"],
                   help="the observation of the agent to be trained, as toolkit parking's (vectors only: not camera)")
    p.add_argument("--config", nargs="+", metavar="SOURCE",
                   help="env config overrides, as toolkit parking's (presets, recipes, JSON files or inline JSON)")
    add_set(p)
    p.add_argument("--level", type=int, metavar="N", help="obstacles: Table 4.5's level (default 6)")
    p.add_argument("--phase", type=int, metavar="N",
                   help="the curriculum phase to record in (default: the final one, the test conditions)")
    p.add_argument("--seed", type=int, default=DEMO_BASE_SEED, metavar="S",
                   help="seed of the first episode; episode i uses S+i (the default range holds no evaluation lot)")
    p.add_argument("--out", type=Path, metavar="FILE",
                   help="the parquet file (default: runs/demos/<layout>-<observation>-seed<S>-<N>ep-noise<SIGMA>"
                   ".parquet)")
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    p.add_argument("--no-progress", action="store_true", help="no progress lines")


def main_demos(args: Any, env_overrides: dict[str, Any]) -> int:
    """Run ``toolkit demos`` from parsed arguments and the resolved ``--config``/``--set``; prints a summary."""
    run = DemoRun(layout=args.layout, episodes=args.episodes, noise=args.noise, observation_mode=args.observation,
                  env_overrides=env_overrides, level=args.level, phase=args.phase, seed=args.seed, out=args.out,
                  force=args.force, progress=not args.no_progress)
    s = record_demos(run)
    print(f"demonstrations: {s['path']}")
    print(f"{s['episodes']} episodes, {s['pairs']} (observation, action) pairs, {s['success_pct']:.1f}% parked, "
          f"{s['wall_time_s']:.1f} s ({s['pairs_per_s']:.0f} pairs/s)")
    return 0
