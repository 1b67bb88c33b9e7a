"""The registered gymnasium view of the adversarial highway (``toolkit/AdversarialHighway-v0``): one side learns,
the other acts from its frozen model, so ``toolkit.training.train`` trains either phase of §5.1."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from toolkit.adversarial.views import FrozenOthersEnv
from toolkit.highway.adversarial.config import AdversarialHighwayConfig
from toolkit.highway.adversarial.scene import VICTIM, AdversarialHighwayEnv


def make_view(
    learner: str = "adversary_0",
    frozen: Mapping[str, str | Path] | None = None,
    config: AdversarialHighwayConfig | dict[str, Any] | None = None,
    deterministic: bool = True,
    render_mode: str | None = None,
    others_info: bool = False,
) -> FrozenOthersEnv:
    """The scene seen by ``learner`` ("victim" or "adversary_k"); ``frozen`` maps the other agents to model files.

    ``config`` is a dict of AdversarialHighwayConfig overrides (or a config, used as it is). Unless the dict sets
    ``end_on_overtake``, it is on for an adversary learner (§5.1 phase 1) and off for the victim (phase 2: the
    episode runs on after V passes A, V's reward unchanged).
    """
    if not isinstance(config, AdversarialHighwayConfig):
        values = dict(config or {})
        values.setdefault("end_on_overtake", learner != VICTIM)
        config = AdversarialHighwayConfig.from_dict(values)
    scene = AdversarialHighwayEnv(config, render_mode=render_mode)
    try:
        return FrozenOthersEnv(scene, learner, frozen or {}, deterministic=deterministic, others_info=others_info)
    except Exception:
        scene.close()
        raise
