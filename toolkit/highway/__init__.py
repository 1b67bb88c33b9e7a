"""Highway tactical decision making on SUMO via libsumo (thesis ch. 3)."""

from gymnasium.envs.registration import register, registry

from toolkit.highway.config import STYLES, HighwayConfig, RewardWeights
from toolkit.highway.maneuvers import LowLevelAction, Maneuver

ENV_ID = "toolkit/Highway-v0"
# §5.1's single-agent views of the two-agent scene (kwargs: learner, frozen, config; see its make_view). Its
# namespace maps to this package in toolkit.training.trainer.ENV_PACKAGES, so SubprocVecEnv workers find it.
ADVERSARIAL_ENV_ID = "toolkit/AdversarialHighway-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="toolkit.highway.env:HighwayEnv")
if ADVERSARIAL_ENV_ID not in registry:
    register(id=ADVERSARIAL_ENV_ID, entry_point="toolkit.highway.adversarial.view:make_view")

__all__ = ["ADVERSARIAL_ENV_ID", "ENV_ID", "STYLES", "HighwayConfig", "LowLevelAction", "Maneuver", "RewardWeights"]
