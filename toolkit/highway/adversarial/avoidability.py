"""Was a victim collision avoidable? FREA's "unavoidable collision" idea, checked by rewinding the simulation.

FREA labels a collision unavoidable when no action of the victim could have escaped it, from an offline
reachability analysis. Here the scene itself answers (issue 32): at each V collision the scene is restored
(:meth:`AdversarialHighwayEnv.restore`) to a decision at least ``horizon`` decisions before the collision, and
each of V's actions is replayed held constant while the adversaries keep acting from their policies. The
collision is *avoidable* when one held action gets V through the collision's decision without colliding.

Which decision is restored: the last decision boundary at least ``horizon`` decision periods before the
collision time (a collision 5.2 s into the episode and ``horizon=3`` rewinds to t = 2 s and holds each action for
4 decisions; one at exactly 6.0 s rewinds to t = 3 s), never before the episode's start: a collision in the first
decisions is checked from t = 0. A held action that only postpones the crash to later in the collision's decision
does not avoid it: V acts per decision, and the replay runs to the end of the collision's decision.

SUMO's blind spot: after ``loadState`` (SUMO 1.28) a collision in the first simulation step is not detected and
the cars drive through each other (measured: V rear-ending a slow NPV 0.2 s after a restored decision goes
unseen, 0.4 s after is seen). So a replay from decision r restores decision r − 1 and first re-steps the
recorded joint actions of decision r, where the episode had no collision (it would have ended there);
a replay from t = 0 re-simulates the episode's start from its seed instead (the scene's own replay restore).

Postponing past that decision still counts as avoiding under this rule (the issue's: V "reaches the collision's
time"), though a held brake may only move the crash into the next decision. ``after`` > 0 asks the held action to
get V through that many more decisions as well; compare the shares with ``after=0`` and ``after=2`` to see how
many avoided collisions were only postponed.

Every replay outcome is one of ``avoided`` (V did not collide), ``collided``, or ``ended`` (the scene ended the
episode before, e.g. A hitting an NPV: whether V would have escaped is unknown, so it does not count as avoiding).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from toolkit.evaluation.policies import Policy, sb3_policy
from toolkit.experiments.common import EVAL_BASE_SEED
from toolkit.highway.adversarial.config import AdversarialHighwayConfig
from toolkit.highway.adversarial.scene import VICTIM, AdversarialHighwayEnv, SceneSnapshot

# Issue 32: "restore the simulation 3 s earlier"; at the scene's 1 Hz decisions (§5.1) that is 3 decisions.
REWIND_DECISIONS = 3
TIME_TOLERANCE = 1e-6  # [s] collision times are sums of 0.2 s substeps; absorbs their float error
AVOIDED, COLLIDED, ENDED = "avoided", "collided", "ended"

ROW_COLUMNS = ("seed", "decision", "time", "partner", "partner_id", "rewind_time", "avoided_by", "avoidable",
               "reproduced", "snapshot_kind")  # and one outcome_<action> column per V action
ModelFiles = str | Path | Mapping[str, str | Path]


@dataclass(frozen=True)
class CollisionCheck:
    """One V collision and what holding each of V's actions from ``rewind_time`` did to it."""

    seed: int  # the episode's reset seed
    decision: int  # the decision (1-based) during which V collided
    time: float  # [s] simulation time of the collision
    partner: str  # "adversary" or "npv"
    partner_id: str
    rewind_time: float  # [s] where the replays started
    outcomes: dict[str, str]  # V's action name -> avoided / collided / ended
    reproduced: bool  # V's own policy, replayed from rewind_time, collides again at the same time
    snapshot_kind: str  # how the scene was rewound: "sumo" (libsumo loadState) or "replay" (from the seed)

    @property
    def avoided_by(self) -> tuple[str, ...]:
        return tuple(name for name, outcome in self.outcomes.items() if outcome == AVOIDED)

    @property
    def avoidable(self) -> bool:
        return bool(self.avoided_by)

    def row(self) -> dict[str, Any]:
        """A flat DataFrame row: one ``outcome_<action>`` column per held action."""
        return {
            "seed": self.seed, "decision": self.decision, "time": self.time, "partner": self.partner,
            "partner_id": self.partner_id, "rewind_time": self.rewind_time,
            **{f"outcome_{name}": outcome for name, outcome in self.outcomes.items()},
            "avoided_by": ",".join(self.avoided_by), "avoidable": self.avoidable, "reproduced": self.reproduced,
            "snapshot_kind": self.snapshot_kind,
        }


@dataclass
class CheckedEpisode:
    """One played episode: every decision's (actions, rewards, infos) and its V collision's check, if any."""

    seed: int
    steps: list[tuple[dict[str, int], dict[str, float], dict[str, dict[str, Any]]]] = field(default_factory=list)
    collision: CollisionCheck | None = None


def scene_config(config: AdversarialHighwayConfig | Mapping[str, Any] | None) -> AdversarialHighwayConfig:
    """The evaluation scene: ``end_on_overtake`` off unless set (as the victim's view, ``make_view``, has it):
    V passing A ends only training episodes (§5.1)."""
    if isinstance(config, AdversarialHighwayConfig):
        return config
    values = dict(config or {})
    values.setdefault("end_on_overtake", False)
    return AdversarialHighwayConfig.from_dict(values)


def load_policies(scene: AdversarialHighwayEnv, victim: str | Path, adversary: ModelFiles) -> dict[str, Policy]:
    """Deterministic policies for every agent from model files (one adversary file, or one per adversary)."""
    from toolkit.adversarial.views import load_frozen

    files = dict(adversary) if isinstance(adversary, Mapping) else {a: adversary for a in scene.adversaries}
    files[VICTIM] = victim
    return {
        agent: sb3_policy(load_frozen(files[agent], scene.observation_space(agent), scene.action_space(agent), agent))
        for agent in scene.possible_agents
    }


def joint_action(policies: Mapping[str, Policy], observations: Mapping[str, np.ndarray],
                 agents: list[str], held: int | None = None) -> dict[str, int]:
    """Every live agent's action; ``held`` replaces V's."""
    actions = {agent: int(policies[agent](observations[agent])) for agent in agents if agent != VICTIM or held is None}
    if held is not None:
        actions[VICTIM] = held
    return actions


def play_checked_episode(
    scene: AdversarialHighwayEnv,
    policies: Mapping[str, Policy],
    seed: int,
    options: Mapping[str, Any] | None = None,
    horizon: int = REWIND_DECISIONS,
    after: int = 0,
    check: bool = True,
) -> CheckedEpisode:
    """Play one seeded episode, snapshotting every decision; check V's collision (``check``) when it comes.

    ``policies`` map each agent to a deterministic ``obs -> action`` callable (:func:`load_policies`). The scene is
    left as the episode ended (restored after the check), so the recorded episode and the scene's state are those
    of a run without the check.
    """
    if horizon < 0 or after < 0:
        raise ValueError(f"horizon and after must be >= 0 decisions, got {horizon} and {after}")
    for policy in policies.values():
        if hasattr(policy, "reset"):
            policy.reset(seed)
    observations, _ = scene.reset(seed=seed, options=dict(options) if options is not None else None)
    episode = CheckedEpisode(seed)
    # back to the decision before the one `horizon` periods ahead of a collision in this decision (module doc)
    snapshots: deque[SceneSnapshot] = deque(maxlen=horizon + 2)
    while scene.agents:
        if check:
            snapshots.append(scene.snapshot())
        actions = joint_action(policies, observations, scene.agents)
        observations, rewards, _, _, infos = scene.step(actions)
        episode.steps.append((actions, rewards, infos))
        if check and infos[VICTIM]["collision"]:
            end = scene.snapshot()
            episode.collision = _check(scene, policies, episode, list(snapshots), horizon, after)
            scene.restore(end)
    return episode


def _check(
    scene: AdversarialHighwayEnv,
    policies: Mapping[str, Policy],
    episode: CheckedEpisode,
    snapshots: list[SceneSnapshot],
    horizon: int,
    after: int,
) -> CollisionCheck:
    """Replay each held V action (and V's own policy) from ``horizon`` periods before V's crash, the episode's
    last step; ``snapshots`` are the last decisions' (the crash's decision's start last)."""
    victim = episode.steps[-1][2][VICTIM]
    decision, time = len(episode.steps), float(victim["time"])
    period = scene.config.base.decision_period
    # the crash's decision's start at the latest (horizon 0 with a crash on a decision boundary)
    rewind_to = min(max(0, math.floor((time + TIME_TOLERANCE) / period) - horizon), decision - 1)
    by_decision = {s.decisions: s for s in snapshots}
    recorded = [actions for actions, _, _ in episode.steps]

    def replay(held: int | None, until: int) -> tuple[str, float]:
        observations = _rewind(scene, by_decision, recorded, rewind_to)
        return _hold(scene, policies, observations, until, held)

    outcomes = {name: replay(held, decision + after)[0] for held, name in enumerate(scene.action_labels[VICTIM])}
    outcome, own_time = replay(None, decision)
    return CollisionCheck(
        seed=episode.seed, decision=decision, time=time,
        partner="adversary" if victim["adversary_collision"] else "npv", partner_id=victim["collided_with"],
        rewind_time=rewind_to * period, outcomes=outcomes, reproduced=outcome == COLLIDED and own_time == time,
        snapshot_kind=by_decision[rewind_to - 1].kind if rewind_to else "replay",
    )


def _rewind(scene: AdversarialHighwayEnv, snapshots: Mapping[int, SceneSnapshot],
            recorded: Sequence[Mapping[str, int]], decision: int) -> dict[str, np.ndarray]:
    """Put the scene at ``decision`` of the recorded episode, past SUMO's blind first step (module doc)."""
    if decision == 0:
        return scene.restore(dataclasses.replace(snapshots[0], sumo_state=None))  # re-simulated from the seed
    scene.restore(snapshots[decision - 1])
    return scene.step(dict(recorded[decision - 1]))[0]


def _hold(scene: AdversarialHighwayEnv, policies: Mapping[str, Policy], observations: Mapping[str, np.ndarray],
          until: int, held: int | None) -> tuple[str, float]:
    """Step through decision ``until`` with V's action held (None: V's policy); the outcome and when it came.
    An episode truncated on the way (its time limit, only with ``after``) counts as V getting through."""
    while scene.decisions < until and scene.agents:
        observations, _, terminations, _, infos = scene.step(
            joint_action(policies, observations, scene.agents, held))
        if infos[VICTIM]["collision"]:
            return COLLIDED, float(infos[VICTIM]["time"])
        if terminations[VICTIM]:  # another car's collision (or V passing A with end_on_overtake)
            return ENDED, scene.time
    return AVOIDED, scene.time


def avoidability(
    victim: str | Path,
    adversary: ModelFiles,
    episodes: int,
    base_seed: int = EVAL_BASE_SEED,
    config: AdversarialHighwayConfig | Mapping[str, Any] | None = None,
    horizon: int = REWIND_DECISIONS,
    after: int = 0,
    seeds: Sequence[int] | None = None,
) -> pd.DataFrame:
    """Play ``episodes`` seeded episodes (seeds ``base_seed + k``, the evaluation's own) and check every V collision.

    ``seeds``: play only these of them (e.g. the ones an evaluation table shows V colliding in: the episodes are
    deterministic, so the others hold no collision to check). One row per collision (:meth:`CollisionCheck.row`);
    ``frame.attrs["episodes"]`` holds ``episodes``, so the collision rate is ``len(frame) / frame.attrs["episodes"]``.
    """
    played = range(base_seed, base_seed + episodes) if seeds is None else seeds
    scene = AdversarialHighwayEnv(scene_config(config))
    try:
        policies = load_policies(scene, victim, adversary)
        checks = [play_checked_episode(scene, policies, seed, horizon=horizon, after=after).collision
                  for seed in played]
    finally:
        scene.close()
    rows = [c.row() for c in checks if c is not None]
    frame = pd.DataFrame(rows) if rows else pd.DataFrame(columns=ROW_COLUMNS)
    frame.attrs["episodes"] = episodes
    return frame


def avoidable_share(frame: pd.DataFrame) -> float:
    """The share of V's collisions that some held action avoids (NaN without collisions)."""
    return float(frame["avoidable"].astype(bool).mean()) if len(frame) else float("nan")
