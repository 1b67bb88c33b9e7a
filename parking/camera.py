"""A top-down camera for the §4.1 scenes: §4.1.1's subexperiment 2 replaces the lidar with a camera.

Table 4.1 gives the input as "an 84×84 RGB image" beside the 2D state values, processed by two convolutional
layers; the thesis does not say where its Unity camera looked from. Here it is a fixed camera above the scene,
rendered from the geometry (no 3D renderer): the whole scene fitted into the image with square pixels, centred,
row 0 at the top (the largest y). Channels:

* 0 (red): the walls and the episode's boxes (the garage's closed lots' doors, the field's obstacles);
* 1 (green): the target (the open lot's rectangle, or the target disc of the obstacle field);
* 2 (blue): the ego car, its front half at 255 and its rear half at 128, so the image shows the heading.

A pixel is lit when its centre is inside a shape. The static layer is drawn once per episode (``set_scene``);
a frame copies it and draws the car over its bounding box only, so a frame costs a few thousand point tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from parking.errors import ParkingConfigError
from parking.geometry import rect_corners

# Two convolutions of kernel 8 stride 4 and kernel 4 stride 2 (Table 4.1) need at least 16 pixels a side.
MIN_PIXELS = 16
OBSTACLE, TARGET, EGO = 0, 1, 2  # channels
EGO_FRONT, EGO_REAR = 255, 128


@dataclass(frozen=True)
class CameraConfig:
    """The scenes' camera (``SceneEnv(observation_mode="camera")``); the image is ``pixels`` x ``pixels`` x 3."""

    pixels: int = 84  # Table 4.1: 84×84×3

    def validate(self) -> None:
        if not isinstance(self.pixels, int) or self.pixels < MIN_PIXELS:
            raise ParkingConfigError(f"camera.pixels must be an integer >= {MIN_PIXELS} (two convolutions, Table "
                                     f"4.1), got {self.pixels!r}")


def _inside_convex(px: np.ndarray, py: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Whether points (px, py) lie in the convex polygon ``poly`` (K, 2), either winding, boundary included."""
    sign = np.zeros(px.shape, dtype=np.int8)
    inside = np.ones(px.shape, dtype=bool)
    for k in range(len(poly)):
        (ax, ay), (bx, by) = poly[k], poly[(k + 1) % len(poly)]
        cross = np.sign((bx - ax) * (py - ay) - (by - ay) * (px - ax)).astype(np.int8)
        inside &= (cross == 0) | (sign == 0) | (cross == sign)
        sign = np.where(sign == 0, cross, sign)
    return inside


class TopDownCamera:
    """Renders a ``width_m`` x ``height_m`` scene (origin at its lower-left corner) into uint8 images."""

    def __init__(self, width_m: float, height_m: float, config: CameraConfig | None = None) -> None:
        self.config = config or CameraConfig()
        self.config.validate()
        n = self.config.pixels
        self.metres_per_pixel = max(width_m, height_m) / n
        # the scene centred in the image: the world coordinates of pixel (row, col)'s centre
        self._x0 = 0.5 * width_m - 0.5 * n * self.metres_per_pixel
        self._y1 = 0.5 * height_m + 0.5 * n * self.metres_per_pixel
        centres = (np.arange(n) + 0.5) * self.metres_per_pixel
        self._xs = self._x0 + centres  # by column
        self._ys = self._y1 - centres  # by row
        self._static = np.zeros((n, n, 3), dtype=np.uint8)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self._static.shape  # type: ignore[return-value]

    def _window(self, points: np.ndarray) -> tuple[slice, slice]:
        """The rows and columns of the pixels whose centres may lie inside the shape spanning ``points``."""
        n, m = self.config.pixels, self.metres_per_pixel
        c0 = max(int(math.floor((points[:, 0].min() - self._x0) / m)), 0)
        c1 = min(int(math.ceil((points[:, 0].max() - self._x0) / m)), n)
        r0 = max(int(math.floor((self._y1 - points[:, 1].max()) / m)), 0)
        r1 = min(int(math.ceil((self._y1 - points[:, 1].min()) / m)), n)
        return slice(r0, max(r0, r1)), slice(c0, max(c0, c1))

    def _pixels(self, points: np.ndarray) -> tuple[slice, slice, np.ndarray, np.ndarray]:
        """``_window``'s rows and columns, and the world coordinates (x, y) of their pixels' centres."""
        rows, cols = self._window(points)
        px, py = np.meshgrid(self._xs[cols], self._ys[rows])
        return rows, cols, px, py

    def _fill(self, image: np.ndarray, poly: np.ndarray, channel: int, value: int) -> None:
        rows, cols, px, py = self._pixels(poly)
        image[rows, cols, channel][_inside_convex(px, py, poly)] = value

    def set_scene(self, obstacles: np.ndarray, target: np.ndarray | None = None,
                  target_disc: tuple[float, float, float] | None = None) -> None:
        """Draw the episode's static layer: ``obstacles`` (N, 4, 2) convex quads, and the target as a convex
        polygon (K, 2) or a disc (x, y, radius)."""
        self._static[:] = 0
        for poly in obstacles:
            self._fill(self._static, poly, OBSTACLE, 255)
        if target is not None:
            self._fill(self._static, target, TARGET, 255)
        if target_disc is not None:
            x, y, r = target_disc
            rows, cols, px, py = self._pixels(np.array([[x - r, y - r], [x + r, y + r]]))
            self._static[rows, cols, TARGET][(px - x) ** 2 + (py - y) ** 2 <= r * r] = 255

    def frame(self, x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
        """The image with the car (centre x, y, heading yaw, length x width) drawn over the static layer."""
        image = self._static.copy()
        c, s = math.cos(yaw), math.sin(yaw)
        quarter = 0.25 * length
        self._fill(image, rect_corners(x - quarter * c, y - quarter * s, yaw, 0.5 * length, width), EGO, EGO_REAR)
        self._fill(image, rect_corners(x + quarter * c, y + quarter * s, yaw, 0.5 * length, width), EGO, EGO_FRONT)
        return image

    def pixel_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, column) of the pixel holding world point (x, y)."""
        m = self.metres_per_pixel
        return int((self._y1 - y) // m), int((x - self._x0) // m)


__all__ = ["EGO", "EGO_FRONT", "EGO_REAR", "MIN_PIXELS", "OBSTACLE", "TARGET", "CameraConfig", "TopDownCamera"]
