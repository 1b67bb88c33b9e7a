"""Low-speed parking on a pymunk rigid-body simulator (thesis ch. 4.2-4.3).

Importing the package registers the Gymnasium ids ``parking/Perpendicular-v0``, ``parking/Skewed-v0`` and
``parking/Parallel-v0`` (and §5.2's ``parking/AdversarialPerpendicular-v0``, ``parking.adversarial``), and §4.1's
Unity scenes ``parking/Garage-v0`` and ``parking/Obstacles-v0`` (``parking.scenes``, ``SCENE_ENV_IDS``).
``gymnasium.make(id)`` gives the thesis's evaluation conditions (final curriculum phase: NPVs present,
collisions terminal); pass ``phase=1`` / ``phase=2`` or a ``config`` for training.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import gymnasium as gym

from parking.config import (
    LAYOUT_NAMES,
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

ENV_IDS: dict[str, str] = {
    "perpendicular": "parking/Perpendicular-v0",
    "skewed": "parking/Skewed-v0",
    "parallel": "parking/Parallel-v0",
}
# §5.2's single-agent views of the two-car perpendicular scene (kwargs: learner, frozen, config; see
# parking.adversarial.view.make_view): RAFT's victim and adversary.
ADVERSARIAL_ENV_ID = "parking/AdversarialPerpendicular-v0"
# §4.1's garage and random-obstacles scenes (parking.scenes.SceneEnv; kwargs: level, phase, config, ...).
SCENE_ENV_IDS: dict[str, str] = {
    "garage": "parking/Garage-v0",
    "obstacles": "parking/Obstacles-v0",
}


def _register() -> None:
    for layout, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            # No max_episode_steps here: the env truncates itself at SimConfig.max_episode_steps (240).
            gym.register(id=env_id, entry_point="parking.env:ParkingEnv", kwargs={"layout": layout})
    for scene, env_id in SCENE_ENV_IDS.items():
        if env_id not in gym.registry:  # the env truncates itself at SimConfig.max_episode_steps, as above
            gym.register(id=env_id, entry_point="parking.scenes:SceneEnv", kwargs={"scene": scene})
    if ADVERSARIAL_ENV_ID not in gym.registry:
        gym.register(id=ADVERSARIAL_ENV_ID, entry_point="parking.adversarial.view:make_view")


_register()


def resolve_layout(layout_or_id: str) -> str:
    """Layout name from a layout name or a registered env id; refuses unknown names."""
    if layout_or_id in ENV_IDS:
        return layout_or_id
    for layout, env_id in ENV_IDS.items():
        if layout_or_id in (env_id, f"parking:{env_id}"):
            return layout
    valid = ", ".join(list(ENV_IDS) + list(ENV_IDS.values()))
    raise ParkingConfigError(f"unknown parking layout or env id {layout_or_id!r}; valid options: {valid}")


def make_env(layout_or_id: str, **kwargs: Any) -> gym.Env:
    """``gymnasium.make`` for a layout name or env id (kwargs as for :class:`parking.env.ParkingEnv`)."""
    return gym.make(ENV_IDS[resolve_layout(layout_or_id)], **kwargs)


def env_id_of(layout: str) -> str:
    """The registered id of a lot (``ENV_IDS``) or a §4.1 scene (``SCENE_ENV_IDS``)."""
    if layout in SCENE_ENV_IDS:
        return SCENE_ENV_IDS[layout]
    return ENV_IDS[resolve_layout(layout)]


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
    "LAYOUT_NAMES",
    "THESIS_PHASES",
    "BrakeAssistConfig",
    "CurriculumPhase",
    "LayoutRules",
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
    "make_env",
    "resolve_layout",
]
