"""Bird's-eye rendering of a parking episode: RGB frames (pygame, headless), GIF/MP4, trajectory plots.

Frames are drawn with pygame on an off-screen Surface (no display needed; SDL_VIDEODRIVER=dummy is set in
case a backend wants one), because matplotlib is ~10x slower per frame. The static trajectory figure in the
style of thesis Fig. 4.16 uses matplotlib with the Agg backend. pygame, imageio and matplotlib are imported on
first use: ``parking.env`` imports this module for ``render``, and matplotlib alone costs every env process ~1 s.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from parking.geometry import rect_corners

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_COLORS = {
    "ground": (70, 72, 76),
    "wall": (25, 25, 28),
    "slot": (225, 225, 225),
    "target": (220, 40, 40),
    "npv": (60, 110, 200),
    "ego": (40, 190, 90),
    "ego_front": (250, 250, 250),
    "ray_hit": (255, 150, 30),
    "ray_free": (120, 110, 90),
    "traj_fwd": (250, 220, 60),
    "traj_rev": (230, 80, 230),
}


def _pygame() -> Any:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import pygame

    return pygame


def _unwrap(env: Any) -> Any:
    """The ego-car env (``parking.env.EgoCarEnv``) beneath any wrappers; typed loosely, as this module is
    imported by that one."""
    return env.unwrapped if hasattr(env, "unwrapped") else env


def render_frame(env: Any, px_per_m: float | None = None, show_lidar: bool = True,
                 show_trajectory: bool = True,
                 overlays: Sequence[tuple[tuple[int, int, int], np.ndarray, int]] = ()) -> np.ndarray:
    """RGB array (H, W, 3) uint8 of the current state; longest side ~600 px unless ``px_per_m`` is given.

    ``overlays``: more polygons ``(rgb, corners (K, 2) in metres, line width in px; 0 = filled)``, drawn over
    the parked cars and under the ego (e.g. a second car and a region, ``parking.adversarial``).
    """
    pg = _pygame()
    e = _unwrap(env)
    g = e.geometry
    scale = px_per_m or 600.0 / max(g.width_m, g.height_m)
    pad = 0.6  # metres of border so the walls are visible
    w_px = int(math.ceil((g.width_m + 2 * pad) * scale))
    h_px = int(math.ceil((g.height_m + 2 * pad) * scale))

    def to_px(pts: np.ndarray) -> list[tuple[float, float]]:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        return [((px + pad) * scale, (g.height_m + pad - py) * scale) for px, py in pts]

    surf = pg.Surface((w_px, h_px))
    surf.fill(_COLORS["ground"])
    for wall in g.walls:
        pg.draw.polygon(surf, _COLORS["wall"], to_px(wall))
    for slot in g.slots:
        pg.draw.polygon(surf, _COLORS["slot"], to_px(slot.corners), width=1)
    if e.scenario is not None:
        pg.draw.polygon(surf, _COLORS["target"], to_px(e.target.corners), width=max(2, int(scale / 6)))
        for poly in e.npv_polygons:
            pg.draw.polygon(surf, _COLORS["npv"], to_px(poly))
        for color, poly, width in overlays:
            pg.draw.polygon(surf, color, to_px(poly), width=width)
        if show_trajectory and len(e.trajectory) > 1:
            pts = to_px(np.array([(p[0], p[1]) for p in e.trajectory]))
            for i in range(1, len(pts)):
                col = _COLORS["traj_rev"] if e.trajectory[i][3] else _COLORS["traj_fwd"]
                pg.draw.line(surf, col, pts[i - 1], pts[i], 2)
        x, y, yaw = e.sim.pose
        if show_lidar:
            dist = e.last_lidar
            ang = e.lidar.angles + yaw
            ends = np.stack([x + dist * np.cos(ang), y + dist * np.sin(ang)], axis=1)
            c = to_px(np.array([[x, y]]))[0]
            for end, d in zip(to_px(ends), dist, strict=True):
                col = _COLORS["ray_hit"] if d < e.lidar.range_m else _COLORS["ray_free"]
                pg.draw.line(surf, col, c, end, 1)
        v = e.config.vehicle
        pg.draw.polygon(surf, _COLORS["ego"], to_px(rect_corners(x, y, yaw, v.length_m, v.width_m)))
        front = rect_corners(x + 0.4 * v.length_m * math.cos(yaw), y + 0.4 * v.length_m * math.sin(yaw), yaw,
                             0.2 * v.length_m, 0.8 * v.width_m)
        pg.draw.polygon(surf, _COLORS["ego_front"], to_px(front))
    return np.ascontiguousarray(pg.surfarray.array3d(surf).transpose(1, 0, 2))


def _act(policy: Any, obs: np.ndarray) -> np.ndarray:
    if hasattr(policy, "predict"):
        action, _ = policy.predict(obs, deterministic=True)
        return action
    return policy(obs)


def run_episode(env: Any, policy: Callable[[np.ndarray], np.ndarray] | Any, seed: int | None = None,
                options: dict[str, Any] | None = None, frames: bool = False,
                max_steps: int | None = None) -> tuple[dict[str, Any], list[np.ndarray]]:
    """Roll out one episode with ``policy`` (a callable or an SB3 model); returns final info and frames."""
    obs, _ = env.reset(seed=seed, options=options)
    out = [render_frame(env)] if frames else []
    info: dict[str, Any] = {}
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(_act(policy, obs))
        steps += 1
        if frames:
            out.append(render_frame(env))
        if terminated or truncated or (max_steps is not None and steps >= max_steps):
            return info, out


def save_video(frames: list[np.ndarray], path: str | Path, fps: float = 5.0) -> Path:
    """Write frames as GIF (Pillow, always available) or MP4 (needs ``imageio-ffmpeg``)."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        iio.imwrite(path, np.stack(frames), duration=1000.0 / fps, loop=0)
    elif path.suffix.lower() == ".mp4":
        try:
            iio.imwrite(path, np.stack(frames), fps=fps, codec="libx264", plugin="FFMPEG")
        except (ImportError, ValueError, RuntimeError) as exc:
            raise RuntimeError(f"MP4 needs the ffmpeg plugin (pip install imageio-ffmpeg): {exc}") from exc
    else:
        raise ValueError(f"unknown video format {path.suffix!r}; valid options: .gif, .mp4")
    return path


def record_episode(env: Any, policy: Any, path: str | Path, seed: int | None = None,
                   options: dict[str, Any] | None = None, fps: float = 5.0) -> dict[str, Any]:
    """Roll out one episode and save it as a GIF/MP4; returns the final step's info."""
    info, frames = run_episode(env, policy, seed=seed, options=options, frames=True)
    save_video(frames, path, fps=fps)
    return info


def plot_trajectory(env: Any, path: str | Path | None = None, title: str | None = None,
                    footprint_every: int = 10, planned: Sequence[Sequence[Sequence[float]]] = ()) -> Figure:
    """Matplotlib figure of the episode so far (layout, NPVs, target, path, car footprints), like Fig. 4.16.

    Forward driving is drawn solid, reverse dashed; every ``footprint_every``-th pose shows the car outline.
    ``planned``: paths of rear-axle poses (x, y, yaw, ...), a planner's, drawn thin and dotted beneath the driven
    path (moved to the car's centre, which the driven path traces).
    """
    from matplotlib.figure import Figure  # no pyplot: the figure renders with Agg, no backend switch
    from matplotlib.patches import Polygon

    e = _unwrap(env)
    g = e.geometry
    fig = Figure(figsize=(6.0, 6.0 * g.height_m / g.width_m + 0.6))
    ax = fig.add_subplot(1, 1, 1)
    for wall in g.walls:
        ax.add_patch(Polygon(wall, closed=True, color="0.15"))
    for slot in g.slots:
        ax.add_patch(Polygon(slot.corners, closed=True, fill=False, ec="0.6", lw=0.6))
    if e.scenario is not None:
        ax.add_patch(Polygon(e.target.corners, closed=True, fill=True, fc=(1, 0, 0, 0.25), ec="red", lw=1.5))
        for poly in e.npv_polygons:
            ax.add_patch(Polygon(poly, closed=True, color="tab:blue", alpha=0.8))
        traj = np.array([(p[0], p[1]) for p in e.trajectory])
        rev = np.array([p[3] for p in e.trajectory])
        v = e.config.vehicle
        for k, poses in enumerate(planned):
            pts = np.asarray([p[:3] for p in poses], dtype=float).reshape(-1, 3)
            cx = pts[:, 0] + v.rear_axle_to_cg_m * np.cos(pts[:, 2])
            cy = pts[:, 1] + v.rear_axle_to_cg_m * np.sin(pts[:, 2])
            ax.plot(cx, cy, color="k", ls=":", lw=1.0, label="planned" if k == 0 else None)
        for i in range(1, len(traj)):
            ax.plot(traj[i - 1:i + 1, 0], traj[i - 1:i + 1, 1], color="tab:purple" if rev[i] else "tab:orange",
                    ls="--" if rev[i] else "-", lw=1.6)
        for i, (x, y, yaw, _) in enumerate(e.trajectory):
            last = i == len(e.trajectory) - 1
            if i % max(1, footprint_every) == 0 or last:
                ax.add_patch(Polygon(rect_corners(x, y, yaw, v.length_m, v.width_m), closed=True,
                                     fill=last, fc="tab:green", ec="tab:green", alpha=0.9 if last else 0.35))
        ax.plot(*traj[0], "k^", ms=6, label="start")
    ax.set_xlim(-1, g.width_m + 1)
    ax.set_ylim(-1, g.height_m + 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or f"{g.name} parking")
    fig.tight_layout()
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120)
    return fig
