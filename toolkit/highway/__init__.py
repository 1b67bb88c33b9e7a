"""Highway tactical decision making on SUMO via libsumo (thesis ch. 3)."""

from gymnasium.envs.registration import register, registry

from toolkit.highway.config import STYLES, HighwayConfig, RewardWeights
from toolkit.highway.maneuvers import LowLevelAction, Maneuver

ENV_ID = "toolkit/Highway-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="toolkit.highway.env:HighwayEnv")

__all__ = ["ENV_ID", "STYLES", "HighwayConfig", "LowLevelAction", "Maneuver", "RewardWeights"]
