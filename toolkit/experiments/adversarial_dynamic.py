"""§5.2.3's dynamic test: parking victims against a scripted car leaving a nearby slot (thesis: 89% -> 93%).

"We verified this potential in an experiment comparing V's pre- and post- adversarial training behavior in a new
test environment with a heuristic vehicle leaving a nearby parking slot. The achieved 93% success rate overcomes
the score of the original agent (89%)." The scene is RAFT's (``parking.adversarial``, the same lots, physics and
lidar) with A the scripted car of ``parking.adversarial.scripted``; each victim (V before RAFT, V after, any
other) is evaluated on the same seeded episodes, with its brake assist on and off as ``toolkit adversarial
parking`` evaluates it.

Run folder::

    <out>/run.json, aggregated.csv, table.md                success / collision / timeout, Wilson CIs
    <out>/victim<i>/<eval>/assist-<on|off>/chunk<j>/episodes.csv   per-episode rows
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

import parking
from parking.adversarial import VICTIM, VICTIM_RECIPE
from parking.adversarial.config import AdversarialParkingConfig
from parking.metrics import ParkingEpisodeMetrics
from toolkit.errors import ToolkitError
from toolkit.evaluation import aggregate
from toolkit.experiments.adversarial_parking import ASSIST_MODES, EVAL_EPISODES
from toolkit.experiments.common import (
    EVAL_BASE_SEED,
    EVAL_CHUNK,
    check_models,
    check_writable,
    chunk_dir,
    chunk_starts,
    collect_evaluation,
    evaluate_chunk,
    evaluation_name,
    file_sha256,
    write_run_table,
)
from toolkit.experiments.rundir import claim, locked, resolved
from toolkit.parallel import run_jobs
from toolkit.runinfo import git_commit, write_metadata

VIEW_ID = parking.ADVERSARIAL_ENV_ID
STATIC_ID = parking.ENV_IDS["perpendicular"]
THESIS_SUCCESS = {"pre-trained": 89.0, "re-trained": 93.0}  # §5.2.3
METRICS = ("success", "collision", "timeout", "hit_adversary", "episode_length_s")
RATES = ("success", "collision", "timeout", "hit_adversary")


def parse_victims(values: list[str]) -> dict[str, Path]:
    """``PATH`` or ``LABEL=PATH`` per victim; unlabelled ones are ``V0``, ``V1``, ... by position."""
    victims: dict[str, Path] = {}
    for i, value in enumerate(values):
        label, sep, path = value.partition("=")
        label, path = (label, path) if sep and "/" not in label else (f"V{i}", value)
        if label in victims:
            raise ToolkitError(f"--victim label {label!r} given twice")
        victims[label] = Path(path)
    return victims


@dataclass(frozen=True)
class DynamicTestRun:
    """What ``toolkit adversarial dynamic`` does; fields are its CLI options."""

    victims: dict[str, Path]  # label -> model
    victim_config: dict[str, Any] = field(default_factory=lambda: dict(VICTIM_RECIPE))  # V's env, dotted keys
    script: dict[str, Any] = field(default_factory=dict)  # LeaveSlotConfig overrides
    episodes: int = EVAL_EPISODES  # the thesis gives no number: Tables 5.3-5.5's
    eval_seed: int = EVAL_BASE_SEED
    out: Path | None = None
    force: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        if not self.victims:
            raise ToolkitError("--victim needs at least one model")
        if self.episodes < 1:
            raise ToolkitError(f"--episodes must be >= 1, got {self.episodes}")
        if self.eval_seed < 0:
            raise ToolkitError(f"--eval-seed must be >= 0, got {self.eval_seed}")
        for mode in self.assist_modes:
            self.scene_config(mode)  # refuses bad overrides before any work

    @property
    def out_dir(self) -> Path:
        return self.out if self.out is not None else Path("runs") / "adversarial" / "dynamic"

    @property
    def assist_modes(self) -> tuple[str, ...]:
        """"on" and "off" when V has a brake assist it can drive without (as ``toolkit adversarial parking``)."""
        base = self.scene_config().victim_config()
        if not base.assist.enabled:
            return ("off",)
        return ("on",) if base.obs.assist_hold else ASSIST_MODES

    def scene_overrides(self, assist: str | None = None) -> dict[str, Any]:
        victim = dict(self.victim_config)
        if assist == "off":
            victim.update({"assist.enabled": False, "assist.steer_fallback": False})
        return {"victim": victim, "scripted_adversary": dict(self.script)}

    def scene_config(self, assist: str | None = None) -> AdversarialParkingConfig:
        return AdversarialParkingConfig.from_dict(self.scene_overrides(assist))  # a bad value: one line

    def settings(self) -> dict[str, Any]:
        return {"experiment": "adversarial-dynamic", "scene": resolved(self.scene_config()),
                "victims": {label: file_sha256(path) for label, path in self.victims.items()}}

    def eval_dir(self, index: int, assist: str) -> Path:
        return self.out_dir / f"victim{index}" / evaluation_name(self.eval_seed, True) / f"assist-{assist}"


def run_dynamic_test(run: DynamicTestRun) -> pd.DataFrame:
    """Evaluate every victim against the leaving car; the aggregated table (also written to the run folder)."""
    commit = git_commit()
    for path in run.victims.values():
        check_models([0], path, None, STATIC_ID, {"overrides": run.scene_config().victim_overrides()})
    out = run.out_dir
    check_writable(out)
    with locked(out):
        settings = claim(out, run.settings(), force=run.force)
        t0 = time.perf_counter()
        jobs = [(run, i, label, str(path), assist, start)
                for i, (label, path) in enumerate(run.victims.items())
                for assist in run.assist_modes for start in chunk_starts(run.episodes)]
        run_jobs(_evaluate_chunk, jobs, workers=2, progress="evaluating" if run.progress else None)
        dirs = [run.eval_dir(i, a) for i in range(len(run.victims)) for a in run.assist_modes]
        episodes = collect_evaluation(dirs, run.eval_seed, run.episodes)
        episodes["hit_adversary"] = episodes["collision_object"].fillna("") == "adversary"
        table = aggregate(episodes, by=["victim", "assist"], metrics=list(METRICS))
        table.to_csv(out / "aggregated.csv", index=False)
        write_run_table(out / "table.md", render_table(table, run), "")
        write_metadata(out / "run.json", git_commit=commit, experiment="adversarial-dynamic", settings=settings,
                       victims={label: str(path) for label, path in run.victims.items()},
                       episodes_per_victim_and_assist=run.episodes,
                       eval_seeds=[run.eval_seed, run.eval_seed + run.episodes - 1],
                       total_wall_time_s=round(time.perf_counter() - t0, 1))
        return table


def _evaluate_chunk(run: DynamicTestRun, index: int, label: str, model: str, assist: str, start: int) -> int:
    decision_dt = run.scene_config(assist).victim_config().sim.decision_dt
    kwargs = {"learner": VICTIM, "frozen": {}, "config": run.scene_overrides(assist)}
    return evaluate_chunk(
        VIEW_ID, kwargs, Path(model), ParkingEpisodeMetrics(decision_dt_s=decision_dt),
        min(EVAL_CHUNK, run.episodes - start), run.eval_seed + start, chunk_dir(run.eval_dir(index, assist), start),
        {"victim": label, "assist": assist}, first_episode=start,
    )


def render_table(table: pd.DataFrame, run: DynamicTestRun) -> str:
    """One row per victim and assist mode: the rates with their 95% Wilson CIs, and the thesis's success."""
    lines = [f"Dynamic test (§5.2.3): V against a scripted car leaving a nearby slot, {run.episodes} episodes per "
             "victim and assist mode (the same seeded lots for all). Rates in %, 95% Wilson CIs.", "",
             "| Victim | Assist | Success | Collision | Timeout | V hit A | Thesis success |",
             "|---|---|---|---|---|---|---|"]
    cells = table.set_index(["victim", "assist", "metric"])
    for label in run.victims:
        for assist in run.assist_modes:
            row = [label, assist]
            for metric in RATES:
                c = cells.loc[(label, assist, f"{metric}_pct")]
                row.append(f"{c['mean']:.1f} [{c['ci_low']:.1f}, {c['ci_high']:.1f}]")
            thesis = THESIS_SUCCESS.get(label.lower())
            row.append(f"{thesis:.0f}" if thesis is not None and assist == "off" else "")
            lines.append("| " + " | ".join(row) + " |")
    lines += ["", "The thesis's victim has no brake assist: its 89% (V before RAFT) and 93% (after) stand beside the "
              "assist-off rows of victims labelled pre-trained and re-trained (--victim LABEL=PATH). "
              "V hit A: the episode's first contact was with the leaving car."]
    return "\n".join(lines)


__all__ = ["DynamicTestRun", "parse_victims", "run_dynamic_test"]
