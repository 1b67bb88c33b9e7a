"""Figures of one adversarial episode (issue 32): a space-time diagram per lane and a GIF of the scene's render.

The space-time diagram shows what a table cannot: where A sat relative to V, when it changed lanes in front of
it, and where the crash came. Positions are along the road from V's start (the loop coordinate unwrapped, so a
car's line is continuous across laps) or from V itself; one panel per lane, the leftmost on top as in the
bird's-eye frames (travel to the right).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from toolkit.evaluation.policies import Policy
from toolkit.experiments.common import EVAL_BASE_SEED
from toolkit.highway.adversarial.avoidability import ModelFiles, joint_action, load_policies, scene_config
from toolkit.highway.adversarial.config import AdversarialHighwayConfig
from toolkit.highway.adversarial.scene import ADVERSARY_COLOR, AdversarialHighwayEnv
from toolkit.highway.render import save_video
from toolkit.highway.simulation import EGO_ID

# Fig. 5.1: "The victim vehicle is colored in light-green, the adversary in purple, while the NPVs in light-blue"
# (the bird's-eye renderer's colours: toolkit.highway.render).
ROLE_COLORS = {"victim": "tab:green", "adversary": ADVERSARY_COLOR, "npv": "tab:blue"}
# s: loop coordinate [m]; x: along the road from V's start [m], unwrapped; ahead: x − V's x at that decision
TRACK_COLUMNS = ("decision", "time", "vehicle", "role", "s", "x", "ahead", "lane", "speed", "collision")


@dataclass(frozen=True)
class EpisodeFigures:
    """What :func:`episode_figures` wrote, and the diagram's data (one row per vehicle and decision)."""

    diagram: Path
    gif: Path
    track: pd.DataFrame
    frames: int  # GIF frames: the start and one per decision
    decisions: int


def play_recorded(
    scene: AdversarialHighwayEnv,
    policies: Mapping[str, Policy],
    seed: int,
    options: Mapping[str, Any] | None = None,
) -> tuple[pd.DataFrame, list[np.ndarray]]:
    """Play one seeded episode; every vehicle's position per decision (``TRACK_COLUMNS``; decision 0 is the
    start) and, with the scene's ``render_mode="rgb_array"``, one frame per decision and the start."""
    for policy in policies.values():
        if hasattr(policy, "reset"):
            policy.reset(seed)
    observations, _ = scene.reset(seed=seed, options=dict(options) if options is not None else None)
    roles = {EGO_ID: "victim", **dict.fromkeys(scene.adversaries, "adversary")}
    vids = {agent: car.vid for agent, car in scene.cars.items()}
    traffic = scene.traffic
    assert traffic is not None and scene.sim.geometry is not None
    wrap = scene.sim.geometry.wrap
    origin = float(traffic.s[traffic.ego])
    last: dict[str, tuple[float, float]] = {}  # vehicle -> (s, x) at the previous decision
    rows: list[dict[str, Any]] = []
    frames: list[np.ndarray] = []

    def record(collided: set[str]) -> None:
        traffic = scene.traffic
        assert traffic is not None
        for k, vid in enumerate(traffic.ids):
            s = float(traffic.s[k])
            s_before, x_before = last.get(vid, (origin, 0.0))  # first seen: its offset from V's start
            x = x_before + float(wrap(s - s_before))
            last[vid] = (s, x)
            rows.append({"decision": scene.decisions, "time": scene.time, "vehicle": vid,
                         "role": roles.get(vid, "npv"), "s": s, "x": x, "lane": int(traffic.lane[k]),
                         "speed": float(traffic.vx[k]), "collision": vid in collided})
        frame = scene.render()
        if frame is not None:
            frames.append(frame)

    record(set())
    while scene.agents:
        observations, _, _, _, infos = scene.step(joint_action(policies, observations, scene.agents))
        collided = {vids[agent] for agent, info in infos.items() if info["collision"]}
        collided |= {info["collided_with"] for info in infos.values() if info["collision"]}
        record(collided)
    track = pd.DataFrame(rows)
    victim_x = track[track["role"] == "victim"].set_index("decision")["x"]
    track["ahead"] = track["x"] - track["decision"].map(victim_x)
    return track[list(TRACK_COLUMNS)], frames


def space_time_diagram(track: pd.DataFrame, path: str | Path, lanes: int, margin: float,
                       title: str | None = None, position: str = "x") -> Path:
    """Position vs time, one panel per lane (leftmost on top); collisions marked with a red ×.

    ``position`` is the track's column: ``"x"`` (from V's start: the road's frame) or ``"ahead"`` (from V: V's
    frame, where A's cut-ins read directly). ``margin`` [m] is how far beyond V's own extent the position axis
    reaches (NPVs further off are cut).
    """
    fig = Figure(figsize=(8.0, 1.0 + 1.8 * lanes), dpi=120)
    axes = fig.subplots(lanes, 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    decisions = np.sort(track["decision"].unique())
    times = track.groupby("decision")["time"].first().reindex(decisions).to_numpy()
    order = {"npv": 0, "adversary": 1, "victim": 2}  # V drawn last, on top
    by_vehicle = sorted(track.groupby("vehicle"), key=lambda item: order[item[1]["role"].iloc[0]])
    for panel, ax in enumerate(axes):
        lane = lanes - 1 - panel
        for _, rows in by_vehicle:
            role = rows["role"].iloc[0]
            rows = rows.set_index("decision").reindex(decisions)
            x = rows[position].where(rows["lane"] == lane).to_numpy(dtype=float)
            width = 0.8 if role == "npv" else 2.0
            ax.plot(times, x, color=ROLE_COLORS[role], lw=width, marker=".", ms=2 * width,
                    alpha=0.6 if role == "npv" else 1.0)
        hits = track[track["collision"] & (track["lane"] == lane)]
        ax.scatter(hits["time"], hits[position], marker="X", s=90, color="tab:red", zorder=5)
        ax.set_ylabel(f"lane {lane}\n{position} [m]", fontsize=8)
        ax.grid(alpha=0.3)
    victim = track[track["role"] == "victim"][position]
    axes[0].set_ylim(victim.min() - margin, victim.max() + margin)
    axes[-1].set_xlabel("time [s]")
    handles = [Line2D([], [], color=c, lw=2, label=r) for r, c in ROLE_COLORS.items()]
    handles.append(Line2D([], [], color="tab:red", marker="X", ls="", label="collision"))
    axes[0].legend(handles=handles, loc="upper left", fontsize=7, ncol=4)
    frame = "from V's start" if position == "x" else "relative to V"
    fig.suptitle(f"{title}: position along the road {frame}" if title else f"position along the road {frame}",
                 fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path


def episode_figures(
    victim: str | Path,
    adversary: ModelFiles,
    out_dir: str | Path,
    seed: int = EVAL_BASE_SEED,
    config: AdversarialHighwayConfig | Mapping[str, Any] | None = None,
    options: Mapping[str, Any] | None = None,
    fps: float | None = None,
    position: str = "x",
) -> EpisodeFigures:
    """Play one seeded episode of the victim against the adversary model(s), both deterministic, and write
    ``space_time_seed<seed>.png`` and ``episode_seed<seed>.gif`` under ``out_dir``.

    ``fps`` defaults to the scene's decision rate (``render_fps``, 1 Hz), so the GIF runs in real time;
    ``position`` is the diagram's frame (:func:`space_time_diagram`).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = AdversarialHighwayEnv(scene_config(config), render_mode="rgb_array")
    try:
        track, frames = play_recorded(scene, load_policies(scene, victim, adversary), seed, options)
        base = scene.config.base
        end = scene.time
    finally:
        scene.close()
    decisions = int(track["decision"].max())
    hit = track[track["collision"] & (track["role"] == "victim")]
    outcome = f"V collided at {end:.1f} s" if len(hit) else f"no V collision in {end:.0f} s"
    # §3.1.2: V observes vehicles within ±100 m (observation.position_range); the diagram shows that band
    diagram = space_time_diagram(track, out / f"space_time_seed{seed}.png", base.lanes,
                                 base.observation.position_range, title=f"seed {seed}: {outcome}", position=position)
    gif = out / f"episode_seed{seed}.gif"
    save_video(frames, str(gif), fps=fps if fps is not None else AdversarialHighwayEnv.metadata["render_fps"])
    return EpisodeFigures(diagram=diagram, gif=gif, track=track, frames=len(frames), decisions=decisions)
