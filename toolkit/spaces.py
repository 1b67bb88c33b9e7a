"""Actions checked against an env's action space before they reach a simulator.

A bad action (wrong shape, wrong dtype, NaN or ±inf) used to be flattened, clamped or cast and then
simulated, so a diverged policy or a caller's bug gave plausible but wrong numbers, and a NaN steering
poisoned the parking simulation until the next reset. Both envs call :func:`check_action` first thing in
``step()``, so a refused action changes nothing and the env steps on as if the call never happened; the
two-agent scenes check their joint action's agents first (:func:`check_agents`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NoReturn

import numpy as np
from gymnasium import spaces

# Real numbers: signed and unsigned integers, floats. Not bools, complex, objects, strings or dates.
_REAL_KINDS = "iuf"


class EpisodeOverError(RuntimeError):
    """``step()`` after ``terminated`` or ``truncated``: the next step would belong to no episode.

    Stepping on would add steps, rewards and (parking) failure replays after an episode's verdict. SB3's
    VecEnvs and the evaluation recorder reset at the end of every episode, so they never see this error.
    """

    def __init__(self) -> None:
        super().__init__("step() after the episode ended (terminated or truncated): call reset() first")


def check_action(space: spaces.Space, action: Any) -> Any:
    """``action`` as the env uses it (an ``int`` for ``Discrete``, a float64 array for ``Box``), or a
    ``ValueError`` naming the action and the space.

    Finite values outside a ``Box``'s bounds are accepted: a Gaussian policy's samples leave the bounds
    routinely (SB3 clips them), and the envs clamp them as before. Other spaces are checked with
    ``space.contains``.
    """
    if isinstance(space, spaces.Discrete):
        return _check_discrete(space, action)
    if isinstance(space, spaces.Box):
        return _check_box(space, action)
    if not space.contains(action):
        _refuse(space, action, "it is not in the space")
    return action


def check_agents(actions: Mapping[str, Any], live: Sequence[str]) -> None:
    """A parallel env's joint action names each live agent and no other, else a ``ValueError`` naming them.

    An action for an agent the scene does not have (a typo, another scene's id, the adversary of a scene whose
    other car is scripted) would be dropped without a word, the caller believing it drove that agent.
    """
    missing = [agent for agent in live if agent not in actions]
    if missing:
        raise ValueError(f"no action for live agents {missing}; step() needs one for each of {list(live)}")
    unknown = [agent for agent in actions if agent not in live]
    if unknown:
        raise ValueError(f"actions for agents that are not live: {unknown}; step() takes one for each of {list(live)}")


def _check_discrete(space: spaces.Discrete, action: Any) -> int:
    # Python ints (IntEnums such as Maneuver included), numpy integer scalars (what SB3's VecEnvs pass
    # from their int64 action batch) and 0-d integer arrays (what ``model.predict`` gives for one
    # observation). Nothing here passes shape (1,), so that is refused as a wrong shape.
    # Bools are refused although Python counts them as ints: ``step(True)`` meaning action 1 is a caller's
    # bug (a done flag or a mask passed by mistake), never a choice of maneuver.
    if isinstance(action, bool | np.bool_):
        _refuse(space, action, "a bool is not an action index")
    if isinstance(action, int):
        value = int(action)
    else:
        array = _as_array(space, action)
        if array.dtype.kind not in "iu":
            _refuse(space, action, f"dtype {array.dtype} is not an integer")
        if array.shape != ():
            _refuse(space, action, f"shape {array.shape}, expected a single integer (shape ())")
        value = int(array)
    start = int(space.start)
    if not start <= value < start + int(space.n):
        _refuse(space, action, f"{value} is outside [{start}, {start + int(space.n) - 1}]")
    return value


def _check_box(space: spaces.Box, action: Any) -> np.ndarray:
    array = _as_array(space, action)
    if array.dtype.kind not in _REAL_KINDS:
        _refuse(space, action, f"dtype {array.dtype} is not a real number")
    if array.shape != space.shape:
        _refuse(space, action, f"shape {array.shape}, expected {space.shape}")
    finite = np.isfinite(array)
    if not finite.all():
        bad = np.flatnonzero(~finite).tolist()
        _refuse(space, action, f"NaN or ±inf at flat index {bad}")
    # float64 holds every float32 and the caller's float64 exactly: the simulator sees the numbers it got
    # before this check existed.
    return array.astype(np.float64, copy=False)


def _as_array(space: spaces.Space, action: Any) -> np.ndarray:
    try:
        return np.asarray(action)
    except (TypeError, ValueError) as exc:  # e.g. a ragged list
        _refuse(space, action, f"it is not an array ({exc})")


def _refuse(space: spaces.Space, action: Any, why: str) -> NoReturn:
    shown = " ".join(repr(action).split())  # one line: a (2, 2) array's repr spans two
    raise ValueError(f"action {shown} does not fit the action space {space}: {why}")
