"""Low-speed parking on a pymunk rigid-body simulator (thesis ch. 4.2-4.3).

Importing the package registers the Gymnasium ids ``parking/Perpendicular-v0``, ``parking/Skewed-v0`` and
``parking/Parallel-v0`` (one per lot in ``LAYOUTS``: :class:`parking.layouts.Layout`, ``layout(name)``), §5.2's
``parking/AdversarialPerpendicular-v0`` (``parking.adversarial``), and §4.1's Unity scenes ``parking/Garage-v0``
and ``parking/Obstacles-v0`` (``parking.scenes``, ``SCENE_ENV_IDS``). ``gymnasium.make(id)`` gives the thesis's
evaluation conditions (final curriculum phase: NPVs present, collisions terminal); pass ``phase=1`` /
``phase=2`` or a ``config`` for training.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import gymnasium as gym

from parking.config import (
    THESIS_PHASES,
    BrakeAssistConfig,
    CurriculumPhase,
    LayoutRules,
    LidarConfig,
    ObservationConfig,
    ParkingEnvConfig,
    ReplayConfig,
    RewardConfig,
    SimConfig,
    VehicleConfig,
    default_rules,
)
from parking.errors import ParkingConfigError
from parking.layouts import LAYOUT_NAMES, LAYOUTS, Layout, layout

# Each lot's env id, a view of the registry (parking.layouts.LAYOUTS) for the code that looks ids up by name.
ENV_IDS: dict[str, str] = {name: lot.env_id for name, lot in LAYOUTS.items()}
# §5.2's single-agent views of the two-car perpendicular scene (kwargs: learner, frozen, config; see
# parking.adversarial.view.make_view): RAFT's victim and adversary.
ADVERSARIAL_ENV_ID = "parking/AdversarialPerpendicular-v0"
# §4.1's garage and random-obstacles scenes (parking.scenes.SceneEnv; kwargs: level, phase, config, ...).
SCENE_ENV_IDS: dict[str, str] = {
    "garage": "parking/Garage-v0",
    "obstacles": "parking/Obstacles-v0",
}


def _register() -> None:
    for name, lot in LAYOUTS.items():
        if lot.env_id not in gym.registry:
            # No max_episode_steps here: the env truncates itself at SimConfig.max_episode_steps (240).
            gym.register(id=lot.env_id, entry_point="parking.env:ParkingEnv", kwargs={"layout": name})
    for scene, env_id in SCENE_ENV_IDS.items():
        if env_id not in gym.registry:  # the env truncates itself at SimConfig.max_episode_steps, as above
            gym.register(id=env_id, entry_point="parking.scenes:SceneEnv", kwargs={"scene": scene})
    if ADVERSARIAL_ENV_ID not in gym.registry:
        gym.register(id=ADVERSARIAL_ENV_ID, entry_point="parking.adversarial.view:make_view")


_register()


def resolve_layout(layout_or_id: str) -> str:
    """Layout name from a layout name or a registered env id; refuses unknown names."""
    if layout_or_id in LAYOUTS:
        return layout_or_id
    for name, lot in LAYOUTS.items():
        if layout_or_id in (lot.env_id, f"parking:{lot.env_id}"):
            return name
    valid = ", ".join(list(LAYOUTS) + [lot.env_id for lot in LAYOUTS.values()])
    raise ParkingConfigError(f"unknown parking layout or env id {layout_or_id!r}; valid options: {valid}")


def make_env(layout_or_id: str, **kwargs: Any) -> gym.Env:
    """``gymnasium.make`` for a layout name or env id (kwargs as for :class:`parking.env.ParkingEnv`)."""
    return gym.make(LAYOUTS[resolve_layout(layout_or_id)].env_id, **kwargs)


def env_id_of(layout: str) -> str:
    """The registered id of a lot (``LAYOUTS``) or a §4.1 scene (``SCENE_ENV_IDS``)."""
    if layout in SCENE_ENV_IDS:
        return SCENE_ENV_IDS[layout]
    return LAYOUTS[resolve_layout(layout)].env_id


def _build(env_id: str, kwargs: dict[str, Any]) -> gym.Env:
    return gym.make(env_id, **kwargs)


def env_fn(layout_or_id: str, **kwargs: Any) -> Callable[[], gym.Env]:
    """A picklable env factory for ``SubprocVecEnv`` / ``DummyVecEnv``.

    It lives in this package, so a worker process that unpickles it imports ``parking`` (and thereby
    registers the ids) - a bare ``gym.make("parking/...")`` closure fails in a fresh forkserver worker.
    """
    env_id = layout_or_id if layout_or_id in SCENE_ENV_IDS.values() else env_id_of(layout_or_id)
    return functools.partial(_build, env_id, dict(kwargs))


__all__ = [
    "ADVERSARIAL_ENV_ID",
    "ENV_IDS",
    "LAYOUTS",
    "LAYOUT_NAMES",
    "THESIS_PHASES",
    "BrakeAssistConfig",
    "CurriculumPhase",
    "LayoutRules",
    "Layout",
    "LidarConfig",
    "ObservationConfig",
    "ParkingConfigError",
    "ParkingEnvConfig",
    "ReplayConfig",
    "RewardConfig",
    "SCENE_ENV_IDS",
    "SimConfig",
    "VehicleConfig",
    "default_rules",
    "env_fn",
    "env_id_of",
    "layout",
    "make_env",
    "resolve_layout",
]
