"""Fig. 5.5: the trajectories of V and A in one RAFT episode, and a GIF of the same episode.

Fig. 5.5 shows what Tables 5.3-5.4 cannot: whether A blocks the target or drives into V (the baseline, -R_V) or
pulls out of a slot and brakes (RAFT). One seeded episode is replayed exactly as the evaluation played it (the
registered view, V's and A's most likely actions) and drawn on its lot: slots, parked cars (E, red as in
Fig. 5.3), walls, Ar_T and the target (the green dot), V's path green and A's orange, each coloured by time.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.cm import ScalarMappable
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from parking.adversarial.scene import ADVERSARY, VICTIM, AdversarialParkingEnv
from parking.adversarial.view import make_view
from parking.geometry import rect_corners

logger = logging.getLogger(__name__)
GIF_MAX_BYTES = 2_000_000  # keep committed GIFs small
GIF_FRAME_STEP = 2  # every 2nd decision: 2.5 frames per simulated second
GIF_SCALE = 0.5  # of the renderer's ~600 px frame
VIEW_MARGIN_M = 6.0  # the axes show the paths and the target with this much lot around them (a car length+)
TRACK_COLUMNS = ("decision", "time", "vx", "vy", "vyaw", "ax", "ay", "ayaw")


def play_episode(victim_model: str | Path, adversary_model: str | Path | None, config: Mapping[str, Any],
                 seed: int) -> tuple[pd.DataFrame, list[np.ndarray], dict[str, Any], AdversarialParkingEnv]:
    """Replay one seeded episode as the evaluation plays it; V's and A's poses per decision (decision 0 the
    start), the renderer's frames, V's last info and the scene (left at the episode's end, for drawing).

    ``adversary_model`` None: the scene's scripted A (``scripted_adversary`` in ``config``).
    """
    from toolkit.evaluation import sb3_policy
    from toolkit.training.trainer import load_model

    frozen = {} if adversary_model is None else {ADVERSARY: adversary_model}
    env = make_view(VICTIM, frozen, dict(config), render_mode="rgb_array")
    scene: AdversarialParkingEnv = env.scene
    policy = sb3_policy(load_model(victim_model))
    if callable(getattr(policy, "reset", None)):
        policy.reset(seed)
    obs, info = env.reset(seed=seed)
    rows: list[tuple[float, ...]] = []
    frames: list[np.ndarray] = []

    def record() -> None:
        rows.append((scene.decisions, scene.decisions * scene._decision_dt, *scene.sim.pose, *scene.sim.other.pose))
        frames.append(scene.render())

    record()
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        record()
        done = terminated or truncated
    return pd.DataFrame(rows, columns=list(TRACK_COLUMNS)), frames, info, scene


def trajectory_figure(scene: AdversarialParkingEnv, track: pd.DataFrame, path: Path, title: str,
                      collided: bool = False) -> Path:
    """Fig. 5.5's panel: the lot around the episode, V's and A's paths coloured by time, start (o) and end
    (square; x where V's episode ended in a contact) markers, the cars' outlines at start and end."""
    env, geometry, vehicle = scene.victim_env, scene.geometry, scene.vehicle
    fig = Figure(figsize=(6.4, 5.6), dpi=120)
    ax = fig.add_subplot(1, 1, 1)
    for wall in geometry.walls:
        ax.add_patch(Polygon(wall, closed=True, color="0.15"))
    for slot in geometry.slots:
        ax.add_patch(Polygon(slot.corners, closed=True, fill=False, ec="0.6", lw=0.6))
    for poly in env.npv_polygons:
        ax.add_patch(Polygon(poly, closed=True, color="tab:red", alpha=0.8))  # E (Fig. 5.3: red)
    if scene.script is None:
        ax.add_patch(Polygon(scene.region.corners, closed=True, fill=False, ec="tab:green", lw=1.5, ls="--",
                             label="Ar_T"))
    target = env.target
    ax.add_patch(Polygon(target.corners, closed=True, fill=False, ec="tab:green", lw=1.2))
    ax.plot(target.cx, target.cy, "o", color="tab:green", ms=9, label="target")
    times = track["time"].to_numpy()
    norm = Normalize(0.0, max(float(times[-1]), 1e-9))
    for prefix, cmap, label in (("v", "Greens", "V"), ("a", "Oranges", "A")):
        xy = track[[f"{prefix}x", f"{prefix}y"]].to_numpy()
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        lines = LineCollection(segments, cmap=cmap, norm=Normalize(-0.4 * norm.vmax, norm.vmax), lw=2.4)
        lines.set_array(times[1:])
        ax.add_collection(lines)
        start, end = track.iloc[0], track.iloc[-1]
        color = "tab:green" if prefix == "v" else "tab:orange"
        for pose, filled in ((start, False), (end, True)):
            corners = rect_corners(pose[f"{prefix}x"], pose[f"{prefix}y"], pose[f"{prefix}yaw"], vehicle.length_m,
                                   vehicle.width_m)
            ax.add_patch(Polygon(corners, closed=True, fill=filled, fc=color, ec=color, alpha=0.35 if filled else 0.9,
                                 ls="-" if filled else ":"))
        ax.plot(*xy[0], "o", color=color, mec="k", ms=6, label=f"{label} start")
        ax.plot(*xy[-1], "X" if collided and prefix == "v" else "s", color=color, mec="k", ms=7, label=f"{label} end")
    shade = ScalarMappable(norm=Normalize(-0.4 * norm.vmax, norm.vmax), cmap="Greys")
    bar = fig.colorbar(shade, ax=ax, fraction=0.04, pad=0.02, label="time [s]: light early, dark late")
    bar.ax.set_ylim(0.0, norm.vmax)
    xs = np.concatenate([track["vx"], track["ax"], [target.cx]])
    ys = np.concatenate([track["vy"], track["ay"], [target.cy]])
    ax.set_xlim(max(xs.min() - VIEW_MARGIN_M, -1.0), min(xs.max() + VIEW_MARGIN_M, geometry.width_m + 1.0))
    ax.set_ylim(max(ys.min() - VIEW_MARGIN_M, -1.0), min(ys.max() + VIEW_MARGIN_M, geometry.height_m + 1.0))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right", fontsize=6, ncols=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def save_gif(frames: list[np.ndarray], path: Path, decision_dt: float) -> Path:
    """Every ``GIF_FRAME_STEP``-th frame, downscaled, in real time; halved again until under ``GIF_MAX_BYTES``."""
    from PIL import Image

    chosen = frames[::GIF_FRAME_STEP]
    if frames and (len(frames) - 1) % GIF_FRAME_STEP:
        chosen.append(frames[-1])  # the end is the point of the episode
    scale = GIF_SCALE
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:
        images = [Image.fromarray(f).resize((max(1, int(f.shape[1] * scale)), max(1, int(f.shape[0] * scale))),
                                            Image.Resampling.LANCZOS) for f in chosen]
        images[0].save(path, save_all=True, append_images=images[1:], loop=0, optimize=True,
                       duration=round(1000 * decision_dt * GIF_FRAME_STEP))
        if path.stat().st_size < GIF_MAX_BYTES or scale < 0.1:
            return path
        scale *= 0.5


def episode_figures(victim_model: str | Path, adversary_model: str | Path | None, config: Mapping[str, Any],
                    seed: int, out_dir: str | Path, name: str = "episode",
                    expected_success: bool | None = None) -> list[Path]:
    """Replay episode ``seed`` of V against A in the scene ``config`` (AdversarialParkingConfig fields) and
    write ``<name>.png`` (the trajectories) and ``<name>.gif`` into ``out_dir``; their paths.

    ``expected_success``: the evaluation's outcome of that episode; a replay that differs is logged (the
    figure then is not the evaluated episode, e.g. the model files changed since).
    """
    out_dir = Path(out_dir)
    track, frames, info, scene = play_episode(victim_model, adversary_model, config, seed)
    try:
        reason = info.get("termination_reason", "")
        if expected_success is not None and (reason == "success") != bool(expected_success):
            logger.warning("episode %d replayed as %r, evaluated as %s", seed, reason,
                           "success" if expected_success else "a failure")
        who = "the scripted A" if adversary_model is None else "A"
        title = (f"{name}: V vs {who}, episode seed {seed}\n{reason or 'ended'} after {track['time'].iloc[-1]:.1f} s"
                 + (f" ({info.get('collision_object')})" if info.get("collision_object") else ""))
        png = trajectory_figure(scene, track, out_dir / f"{name}.png", title, bool(info.get("collision")))
        gif = save_gif(frames, out_dir / f"{name}.gif", scene._decision_dt)
    finally:
        scene.close()
    return [png, gif]


__all__ = ["episode_figures", "play_episode", "save_gif", "trajectory_figure"]
