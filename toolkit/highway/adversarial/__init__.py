"""The adversarial highway of thesis §5.1: the ch. 3 victim and trained adversary cars on one SUMO simulation."""

from toolkit.highway.adversarial.config import AdversarialHighwayConfig, AdversaryRewardWeights
from toolkit.highway.adversarial.rewards import ADVERSARY_REWARD_COMPONENTS
from toolkit.highway.adversarial.scene import VICTIM, AdversarialHighwayEnv, SceneSnapshot, adversary_ids, parallel_env

__all__ = [
    "ADVERSARY_REWARD_COMPONENTS",
    "VICTIM",
    "AdversarialHighwayConfig",
    "AdversarialHighwayEnv",
    "AdversaryRewardWeights",
    "SceneSnapshot",
    "adversary_ids",
    "parallel_env",
]
