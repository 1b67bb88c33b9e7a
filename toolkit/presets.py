"""Named, layered override sets for ``--config`` and ``--ppo``, instead of a copied JSON file per combination.

The override files the committed runs were trained with (``results/highway/*.json``, ``results/parking/*.json``,
since deleted) each copied the previous one's keys and added one; a preset is that one addition, named, with why
it exists and the thesis section it comes from ("" where it is this toolkit's design choice, not the thesis's).
``--config A B C`` layers sources in order, later wins; each source is a preset name, a recipe name, a JSON file
or inline JSON. ``RETIRED_FILES`` says which chain of presets each of those files was: the committed runs'
recorded commands name the chains instead (``tests/test_presets.py`` checks that each, run by today's CLI, resolves
to the settings its run recorded), and naming a retired file says which chain replaces it.

Formats: parking env overrides are dotted ``ParkingEnvConfig`` keys (``"lidar.range_m"``), highway's nested
``HighwayConfig`` objects (``{"ego": {"initial_speed": 25.0}}``). A source in the other form is converted (a
nested parking object is flattened, a dotted highway key expanded), so ``--set a.b=v`` means the same to both.
PPO overrides are ``PPOConfig`` fields.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from toolkit.errors import ToolkitError

HIGHWAY, PARKING, PPO = "highway", "parking", "ppo"  # the three override namespaces
# The env namespace of each command taking --config (the adversarial scenes take their victim's env overrides).
COMMAND_KIND = {"highway": HIGHWAY, "adversarial highway": HIGHWAY, "parking": PARKING,
                "adversarial parking": PARKING}
SET_PPO_PREFIX = "ppo."  # --set ppo.<field>=V sets a PPO field; any other key is an env key


@dataclass(frozen=True)
class Preset:
    """One named override set: ``values`` on top of the presets in ``layers`` (applied first, in order)."""

    name: str
    values: Mapping[str, Any]
    why: str
    section: str = ""  # the thesis section whose setting it follows or changes; "" where none applies
    layers: tuple[str, ...] = ()


@dataclass(frozen=True)
class Recipe:
    """Presets that together train or evaluate one committed result: ``--config NAME`` takes its ``config``
    presets, ``--ppo NAME`` its ``ppo`` ones."""

    name: str
    command: str  # the env namespace: HIGHWAY or PARKING
    config: tuple[str, ...]
    why: str
    ppo: tuple[str, ...] = ()
    section: str = ""


# 10 km/h in m/s (10 / 3.6, rounded as the committed runs recorded it).
TEN_KMH_MPS = 2.78

_PARKING_PRESETS = (
    Preset("low-speed", {"vehicle.max_speed_mps": TEN_KMH_MPS, "vehicle.max_reverse_speed_mps": TEN_KMH_MPS},
           "a 10 km/h limit both ways (parking-assist speed) instead of 5 m/s; every recipe since builds on it"),
    Preset("terminal-contacts", {"phases.2.collision_penalty": 1.0, "phases.2.collision_terminal": True},
           "contacts with NPVs end the episode from curriculum phase 2 on, not only in phase 3", "4.2.1"),
    Preset("lidar10", {"lidar.range_m": 10.0}, "a 10 m lidar: finer readings where parking happens"),
    Preset("lidar20", {"lidar.range_m": 20.0}, "a 20 m lidar (a pilot beside lidar10)"),
    Preset("lot-pose", {"obs.lot_pose": True}, "the ego's pose in the lot in the observation (a pilot)"),
    Preset("clearance", {"reward.clearance_weight": 0.1}, "a dense penalty near obstacles (a pilot)"),
    Preset("collision10", {"phases.2.collision_penalty": 10.0, "phases.2.collision_terminal": True,
                           "phases.3.collision_penalty": 10.0},
           "a 10x collision penalty from phase 2 on (a fine-tune pilot)", "4.2.1"),
    Preset("no-early-exit", {"reward.charge_dense_after_failure": True},
           "a crash no longer ends the dense charges early, so crashing cannot be a shortcut"),
    Preset("dense", {"phases.3.npv_range": [10, 20]},
           "fine-tune in lots of 10-20 parked cars (the recipe's 0-20): more of the hard spawns"),
    Preset("dense15", {"phases.3.npv_range": [15, 20]}, "lots of 15-20 parked cars (a pilot beside dense)"),
    Preset("near-start", {"phases.1.max_start_distance_m": 10.0}, "phase 1 spawns within 10 m of the slot",
           "4.2.1"),
    Preset("near-target", {"obs.near_target_m": 2.5}, "a fine copy of the target offset within 2.5 m"),
    Preset("path-reward", {"reward.guidance": "free_space_path"},
           "the dense and heading terms along the free-space route to the target, reward only"),
    Preset("route", {"obs.path_ahead": True}, "the route in the observation too (obs.path_ahead)",
           layers=("path-reward",)),
    Preset("narrow-route", {"reward.guidance_narrow_weight": 20.0},
           "the route kept to the aisles round one-slot gaps"),
    Preset("brake-assist", {"assist.enabled": True},
           "a brake assist that stops a decision about to collide (parking.assist)"),
    Preset("steer-assist", {"assist.steer_fallback": True},
           "the assist steers before it brakes: the nearest steering the check lets through",
           layers=("brake-assist",)),
    Preset("assist-hold", {"obs.assist_hold": True}, "the observation says when the assist held the car"),
    Preset("brake-penalty", {"assist.brake_penalty": 0.1}, "each decision the assist braked is charged 0.1"),
    Preset("replay", {"replay.failed_probability": 0.25}, "a quarter of the episodes replay a failed one's seed"),
    Preset("ego-frame", {"obs.mode": "ego_frame"},
           "the target pose in the ego frame, for `toolkit adversarial parking` whose --config carries the "
           "victim's obs.mode (`toolkit parking` takes --observation ego_frame instead)"),
)

_HIGHWAY_PRESETS = (
    Preset("rightmost-assist", {"ego": {"lane_change_assist": "rightmost"}},
           "overtake's lane changes unchecked, only 'rightmost' assisted, as the thesis's behavior executor",
           "3.1.3"),
    # highway-env's traffic: 10 NPVs 47.5 m apart in a column ahead, every lane at 22.5 +- 0.9 m/s (highway-env:
    # U(21, 24); 0.04 = 0.9 / 22.5), no keep-right pull, the ego starting at highway-env's 25 m/s.
    Preset("traffic-column", {"traffic": {"placement": "column", "lane_speeds": [22.5, 22.5, 22.5],
                                          "speed_factor_std": 0.04, "npv_keep_right": 0},
                              "ego": {"initial_speed": 25.0}},
           "highway-env's traffic (a column ahead of the ego), the thesis's simulator before SUMO", "3.2"),
)

# ln 0.5, rounded to 6 decimals as the committed runs recorded it.
LN_HALF = -0.693147

_PPO_PRESETS = (
    Preset("anneal-lr", {"learning_rate_end": 0.0},
           "the learning rate falls linearly to 0 over the run (CleanRL's anneal_lr); fine-tunes settle"),
    Preset("ent01", {"ent_coef": 0.01},
           "entropy bonus 0.01: highway, the thesis's 0.1 (§3.2) tried lower; parking, keeps a held policy "
           "exploring", "3.2"),
    Preset("ent02", {"ent_coef": 0.02}, "entropy bonus 0.02 (parking's headline fine-tune)"),
    Preset("ent03", {"ent_coef": 0.03}, "entropy bonus 0.03 (a pilot beside ent02)"),
    Preset("std1", {"log_std_max": 0.0},
           "the policy's sigma capped at 1: the bonus otherwise widens it without bound on a clipped action"),
    Preset("std05", {"log_std_max": LN_HALF}, "sigma capped at 0.5 (a pilot beside std1)"),
    Preset("gamma0999", {"gamma": 0.999}, "a discount of 0.999 (a fine-tune pilot)"),
    Preset("lr1e-4", {"learning_rate": 1e-4}, "a learning rate of 1e-4 (a pilot)"),
)

PRESETS: dict[str, dict[str, Preset]] = {
    PARKING: {p.name: p for p in _PARKING_PRESETS},
    HIGHWAY: {p.name: p for p in _HIGHWAY_PRESETS},
    PPO: {p.name: p for p in _PPO_PRESETS},
}

_ROUTE = ("low-speed", "terminal-contacts", "lidar10", "route")
_HEADLINE_PPO = ("anneal-lr", "ent02", "std1")
RECIPES: dict[str, Recipe] = {r.name: r for r in (
    Recipe("perpendicular-route", PARKING, _ROUTE,
           "the route stage: 6M steps from scratch that the headline fine-tunes start from", section="4.2.1"),
    Recipe("perpendicular-headline", PARKING, (*_ROUTE, "dense", "steer-assist", "brake-penalty"),
           "the fine-tune behind Table 4.13's perpendicular agents (4M steps in dense lots after the route stage)",
           _HEADLINE_PPO, "4.3"),
    Recipe("headline-eval", PARKING, (*_ROUTE, "steer-assist"),
           "the headline agents evaluated: the standard 0-20 lots, the steering assist on, no penalty", section="4.3"),
    Recipe("odd-finetune", PARKING, (*_ROUTE, "steer-assist", "brake-penalty"),
           "skewed and parallel fine-tuned from a headline agent (Table 4.13's fine-tuned column), own lots",
           _HEADLINE_PPO, "4.3.2"),
    Recipe("raft-victim", PARKING, ("ego-frame", *_ROUTE, "steer-assist"),
           "the RAFT victim's env (parking.adversarial.VICTIM_RECIPE), for `toolkit adversarial parking`",
           section="5.2"),
    Recipe("column-ent01", HIGHWAY, ("traffic-column",),
           "Tables 3.4/3.5 in highway-env's traffic with entropy bonus 0.01", ("ent01",), "3.2"),
)}

# Each retired override file (the committed runs were trained with them) as the preset chain it was.
RETIRED_FILES: dict[str, tuple[str, ...]] = {
    "results/highway/rightmost_assist.json": ("rightmost-assist",),
    "results/highway/traffic_column.json": ("traffic-column",),
    "results/highway/traffic_column_rightmost_assist.json": ("traffic-column", "rightmost-assist"),
    "results/highway/ppo_ent_coef_0.01.json": ("ent01",),
    "results/parking/low_speed.json": ("low-speed",),
    "results/parking/low_speed_clearance.json": ("low-speed", "clearance"),
    "results/parking/low_speed_collision10.json": ("low-speed", "collision10"),
    "results/parking/low_speed_terminal_contacts.json": ("low-speed", "terminal-contacts"),
    "results/parking/low_speed_terminal_lot_pose.json": ("low-speed", "terminal-contacts", "lot-pose"),
    "results/parking/low_speed_terminal_lidar20.json": ("low-speed", "terminal-contacts", "lidar20"),
    "results/parking/no_early_exit.json": ("no-early-exit",),
    "results/parking/ppo_anneal_lr.json": ("anneal-lr",),
    "results/parking/ppo_anneal_lr_ent.json": ("anneal-lr", "ent01"),
    "results/parking/ppo_anneal_lr_ent02.json": ("anneal-lr", "ent02"),
    "results/parking/ppo_anneal_lr_ent03.json": ("anneal-lr", "ent03"),
    "results/parking/ppo_anneal_lr_ent02_std1.json": ("anneal-lr", "ent02", "std1"),
    "results/parking/ppo_anneal_lr_ent02_std05.json": ("anneal-lr", "ent02", "std05"),
    "results/parking/ppo_gamma_0.999.json": ("gamma0999",),
    "results/parking/ppo_lr_1e-4.json": ("lr1e-4",),
}
_LIDAR10 = ("low-speed", "terminal-contacts", "lidar10")
for _suffix, _extra in {
    "": (), "_dense": ("dense",), "_dense15": ("dense15",), "_near_start": ("near-start",),
    "_near_target": ("near-target",), "_dense_path": ("dense", "path-reward"), "_path": ("route",),
    "_path_assist": ("route", "brake-assist"), "_path_assist_hold": ("route", "brake-assist", "assist-hold"),
    "_path_assist_steer": ("route", "steer-assist"),
    "_path_assist_penalty_steer": ("route", "steer-assist", "brake-penalty"),
    "_path_dense": ("route", "dense"), "_path_dense_assist": ("route", "dense", "brake-assist"),
    "_path_dense_assist_penalty": ("route", "dense", "brake-assist", "brake-penalty"),
    "_path_dense_assist_hold_penalty": ("route", "dense", "brake-assist", "brake-penalty", "assist-hold"),
    "_path_dense_assist_penalty_replay": ("route", "dense", "brake-assist", "brake-penalty", "replay"),
    "_path_dense_assist_penalty_steer": ("route", "dense", "steer-assist", "brake-penalty"),
    "_path_narrow": ("route", "narrow-route"), "_path_narrow_dense": ("route", "dense", "narrow-route"),
}.items():
    RETIRED_FILES[f"results/parking/low_speed_terminal_lidar10{_suffix}.json"] = (*_LIDAR10, *_extra)


def preset_values(kind: str, name: str) -> dict[str, Any]:
    """A preset's overrides with its layers applied first."""
    preset = PRESETS[kind][name]
    values: dict[str, Any] = {}
    for layer in preset.layers:
        values = merge(kind, values, preset_values(kind, layer))
    return merge(kind, values, dict(preset.values))


def names(kind: str) -> list[str]:
    """The preset and recipe names a ``--config`` (env ``kind``) or ``--ppo`` (``PPO``) source may be."""
    recipes = [r.name for r in RECIPES.values() if kind == PPO and r.ppo or r.command == kind]
    return sorted(PRESETS[kind]) + sorted(recipes)


def normalise(kind: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` in the namespace's form: parking and PPO flat (nested objects as dotted keys; PPO fields
    have no dots), highway nested (dotted keys expanded)."""
    if kind == HIGHWAY:
        nested: dict[str, Any] = {}
        for key, value in values.items():
            *parents, leaf = key.split(".")
            value = normalise(kind, value) if isinstance(value, Mapping) else value
            nested = merge(kind, nested, _nest(parents, leaf, value))
        return nested
    if kind == PARKING:
        flat: dict[str, Any] = {}
        for key, value in values.items():
            if isinstance(value, Mapping):
                flat.update({f"{key}.{k}": v for k, v in normalise(kind, value).items()})
            else:
                flat[key] = value
        return flat
    return dict(values)


def merge(kind: str, base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` on top of ``base``: highway's nested objects merge key by key, a flat namespace's keys replace."""
    merged = dict(base)
    for key, value in over.items():
        if kind == HIGHWAY and isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = merge(kind, merged[key], value)
        else:
            merged[key] = value
    return merged


def read_json(source: str | Path) -> dict[str, Any]:
    """A JSON object from inline text (starting with ``{``) or from the file named."""
    text = str(source)
    inline = text.lstrip().startswith("{")
    what = "inline JSON" if inline else f"config file {text}"
    if not inline:
        path = Path(text)
        if not path.is_file():
            if (chain := RETIRED_FILES.get(path.as_posix())) is not None:
                raise ToolkitError(f"config file {path} was retired; it was the presets {' '.join(chain)}")
            raise ToolkitError(f"config file not found: {path}")
        text = path.read_text()
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ToolkitError(f"{what} is not valid JSON: {exc}") from None
    if not isinstance(value, dict):
        raise ToolkitError(f"{what} must hold a JSON object of config keys")
    return value


def source_values(kind: str, source: str) -> dict[str, Any]:
    """One ``--config``/``--ppo`` source: a preset or recipe name (names win over a file of the same name in
    the working directory), inline JSON, or a JSON file."""
    text = str(source)
    if text in PRESETS[kind]:
        return preset_values(kind, text)
    recipe = RECIPES.get(text)
    if recipe is not None:
        if kind != PPO and recipe.command != kind:
            raise ToolkitError(f"recipe {text!r} is for {recipe.command}, not {kind}")
        values: dict[str, Any] = {}
        for name in recipe.ppo if kind == PPO else recipe.config:
            values = merge(kind, values, preset_values(kind, name))
        return values
    looks_like_name = not text.lstrip().startswith("{") and "/" not in text and not text.endswith(".json")
    if looks_like_name and not Path(text).is_file():
        option = "--ppo" if kind == PPO else "--config"
        raise ToolkitError(f"unknown {kind} preset {text!r} for {option}; known: {', '.join(names(kind))} "
                           "(or a JSON file, or inline JSON)")
    return normalise(kind, read_json(text))


def resolve(kind: str, sources: Sequence[str] | None, base: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The sources layered in order, later wins; none given: ``base`` (a command's default overrides)."""
    if not sources:
        return dict(base or {})
    values: dict[str, Any] = {}
    for source in sources:
        values = merge(kind, values, source_values(kind, source))
    return values


def parse_set(item: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--set``: VALUE parsed as JSON (``true``, ``10``, ``[10, 20]``), else taken as a string."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")) or any(c.isspace() for c in key):
        raise ToolkitError(f"--set takes KEY=VALUE with a dotted KEY, e.g. --set lidar.range_m=10, got {item!r}")
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        value = text
    return key, value


@dataclass(frozen=True)
class Overrides:
    """What ``--config``, ``--ppo`` and ``--set`` resolve to for one command."""

    env: dict[str, Any] = field(default_factory=dict)
    ppo: dict[str, Any] = field(default_factory=dict)


def resolve_command(command: str, config: Sequence[str] | None, ppo: Sequence[str] | None,
                    sets: Sequence[str] | None, env_base: Mapping[str, Any] | None = None) -> Overrides:
    """A command's env and PPO overrides: ``--config`` sources (``env_base`` without any), ``--ppo`` sources,
    then each ``--set`` (``ppo.<field>`` to PPO, any other key to the env) on top of both, in order."""
    kind = COMMAND_KIND[command]
    env, ppo_values = resolve(kind, config, env_base), resolve(PPO, ppo)
    for item in sets or ():
        key, value = parse_set(item)
        if key.startswith(SET_PPO_PREFIX):
            ppo_values = merge(PPO, ppo_values, {key[len(SET_PPO_PREFIX):]: value})
        else:
            env = merge(kind, env, normalise(kind, {key: value}))
    return Overrides(env, ppo_values)


def describe() -> str:
    """Every preset and recipe with its why, as `toolkit COMMAND --help` points to (markdown lines)."""
    lines = []
    for kind, presets in PRESETS.items():
        lines.append(f"{kind}:")
        for p in presets.values():
            section = f" (§{p.section})" if p.section else ""
            lines.append(f"  {p.name}: {json.dumps(preset_values(kind, p.name))} - {p.why}{section}")
    lines.append("recipes:")
    for r in RECIPES.values():
        ppo = f" --ppo {' '.join(r.ppo)}" if r.ppo else ""
        lines.append(f"  {r.name} ({r.command}): --config {' '.join(r.config)}{ppo} - {r.why}")
    return "\n".join(lines)


def _nest(parents: Sequence[str], leaf: str, value: Any) -> dict[str, Any]:
    nested: dict[str, Any] = {leaf: value}
    for parent in reversed(parents):
        nested = {parent: nested}
    return nested
