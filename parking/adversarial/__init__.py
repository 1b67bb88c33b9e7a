"""RAFT's two-car parking scene (thesis §5.2): the victim V, the adversary A, their rewards and views.

``parking/AdversarialPerpendicular-v0`` (registered by ``parking``) is the single-agent view of either side
(``parking.adversarial.view.make_view``); the cycle of Fig. 5.4 is ``toolkit.adversarial.loop``.
"""

from parking.adversarial.config import REWARD_VARIANTS, VICTIM_RECIPE, AdversarialParkingConfig
from parking.adversarial.rewards import ADVERSARY_REWARD_COMPONENTS, AdversaryReward, TargetRegion
from parking.adversarial.scene import ADVERSARY, VICTIM, AdversarialParkingEnv, parallel_env

__all__ = [
    "ADVERSARY",
    "ADVERSARY_REWARD_COMPONENTS",
    "REWARD_VARIANTS",
    "VICTIM",
    "VICTIM_RECIPE",
    "AdversarialParkingConfig",
    "AdversarialParkingEnv",
    "AdversaryReward",
    "TargetRegion",
    "parallel_env",
]
