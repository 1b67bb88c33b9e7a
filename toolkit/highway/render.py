"""Bird's-eye rendering of the ego's surroundings, in road coordinates (the loop unrolled)."""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from toolkit.highway.config import HighwayConfig  # noqa: E402
from toolkit.highway.observation import TrafficState  # noqa: E402
from toolkit.highway.simulation import LoopGeometry  # noqa: E402

VIEW_BEHIND, VIEW_AHEAD = 60.0, 140.0  # [m] shown around the ego
CAR_LENGTH, CAR_WIDTH = 5.0, 1.8  # sumo_nets/highway.vtypes.xml


class BirdsEyeRenderer:
    """Draws lanes and vehicles (ego green) into an RGB array; one figure reused across frames.

    ``colors`` (vehicle id -> matplotlib colour) marks other cars, e.g. the adversary purple as in Fig. 5.1.
    """

    def __init__(self, config: HighwayConfig, lane_width: float) -> None:
        self.lanes = config.lanes
        self.lane_width = lane_width
        self.fig, self.ax = plt.subplots(figsize=(10, 2.0), dpi=80)

    def draw(
        self, traffic: TrafficState, geometry: LoopGeometry, time: float, colors: Mapping[str, str] | None = None
    ) -> np.ndarray:
        ax = self.ax
        ax.clear()
        width = self.lanes * self.lane_width
        ax.add_patch(Rectangle((-VIEW_BEHIND, -self.lane_width / 2), VIEW_BEHIND + VIEW_AHEAD, width,
                               color="0.35"))
        for k in range(1, self.lanes):
            y = -self.lane_width / 2 + k * self.lane_width
            ax.plot([-VIEW_BEHIND, VIEW_AHEAD], [y, y], color="white", lw=1, ls=(0, (6, 6)))
        e = traffic.ego
        dx = geometry.wrap(traffic.s - traffic.s[e])
        for i in range(len(traffic.ids)):
            if not -VIEW_BEHIND - CAR_LENGTH <= dx[i] <= VIEW_AHEAD:
                continue
            color = "tab:green" if i == e else (colors or {}).get(traffic.ids[i], "tab:blue")
            ax.add_patch(Rectangle((dx[i] - CAR_LENGTH, traffic.d[i] - CAR_WIDTH / 2), CAR_LENGTH, CAR_WIDTH,
                                   color=color))
            if i != e:
                ax.text(dx[i] - CAR_LENGTH / 2, traffic.d[i], f"{traffic.vx[i]:.0f}", fontsize=6,
                        ha="center", va="center", color="white")
        ax.set_xlim(-VIEW_BEHIND, VIEW_AHEAD)
        ax.set_ylim(-self.lane_width / 2 - 1, width - self.lane_width / 2 + 1)
        ax.set_title(f"t = {time:4.1f} s   ego {traffic.vx[e]:.1f} m/s, lane {traffic.lane[e]}", fontsize=8)
        ax.set_yticks([])
        ax.tick_params(labelsize=6)
        self.fig.tight_layout()
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        plt.close(self.fig)


def save_video(frames: list[np.ndarray], path: str, fps: int = 5) -> None:
    """Write frames as a GIF (or MP4 when imageio-ffmpeg is installed and the path ends in .mp4)."""
    import imageio.v2 as imageio

    if path.endswith(".gif"):
        imageio.mimsave(path, frames, duration=1000.0 / fps)  # Pillow's GIF writer takes milliseconds
    else:
        imageio.mimsave(path, frames, fps=fps)
