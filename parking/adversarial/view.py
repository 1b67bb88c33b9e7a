"""The registered gymnasium view of RAFT's scene (``parking/AdversarialPerpendicular-v0``): one side learns, the
other acts from its frozen model, so ``toolkit.training.train`` trains either phase of Fig. 5.4."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from parking.adversarial.config import AdversarialParkingConfig
from parking.adversarial.scene import AdversarialParkingEnv
from toolkit.adversarial.views import FrozenOthersEnv


def make_view(
    learner: str = "adversary_0",
    frozen: Mapping[str, str | Path] | None = None,
    config: AdversarialParkingConfig | Mapping[str, Any] | None = None,
    deterministic: bool = True,
    others_info: bool = False,
    render_mode: str | None = None,
) -> FrozenOthersEnv:
    """The scene seen by ``learner`` ("victim" or "adversary_0"); ``frozen`` maps the other agent to its model file.

    ``config`` is a dict of :class:`AdversarialParkingConfig` fields (or a config); ``deterministic``: the frozen
    agent's most likely action; ``others_info`` adds the frozen agent's info as ``info["others"]``.
    """
    scene = AdversarialParkingEnv(config, render_mode=render_mode)
    try:
        return FrozenOthersEnv(scene, learner, frozen or {}, deterministic=deterministic, others_info=others_info)
    except Exception:
        scene.close()
        raise
