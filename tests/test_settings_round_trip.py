"""Every experiment's recorded settings load back: the configs a run writes into its run.json (claim, the path
every run records through) build again with from_dict into configs equal to the run's own, and the envs built
from them reset and step."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from parking.adversarial import AdversarialParkingEnv
from parking.adversarial.config import AdversarialParkingConfig
from parking.config import ParkingEnvConfig
from parking.env import ParkingEnv
from parking.planning import HybridAStarConfig
from parking.scenes import SceneEnv, SceneEnvConfig
from toolkit.experiments.adversarial_dynamic import DynamicTestRun
from toolkit.experiments.adversarial_highway import AdversarialHighwayRun
from toolkit.experiments.adversarial_parking import AdversarialParkingRun
from toolkit.experiments.highway import HighwayRun
from toolkit.experiments.parking import ParkingRun
from toolkit.experiments.plan import PlanRun
from toolkit.experiments.rundir import claim, differences, resolved
from toolkit.highway import HighwayConfig, Maneuver
from toolkit.highway.adversarial import AdversarialHighwayConfig, AdversarialHighwayEnv
from toolkit.highway.env import HighwayEnv

REPO = Path(__file__).resolve().parents[1]
STAND = np.array([0.0, 0.0, 1.0, -1.0], dtype=np.float32)  # full brake, forward gear
# Overrides with a tuple field, a nested section and a non-default executor, as --config gives them (JSON lists).
HIGHWAY_OVERRIDES = {"traffic": {"npv_count": [12, 14], "lane_speeds": [22.0, 26.0, 30.0]},
                     "ego": {"lane_change_assist": "rightmost"}, "observation": {"vehicles_count": 5}}
PARKING_OVERRIDES = {"lidar.range_m": 10.0, "rules.slot_margin_m": 0.3, "phases.3.npv_range": [0, 2],
                     "phases.2.collision_terminal": True, "assist.enabled": True}


def recorded(run: Any, tmp_path: Path) -> dict[str, Any]:
    """The settings of ``run`` as its run folder's run.json holds them."""
    out = tmp_path / "run"
    claim(out, run.settings())
    return json.loads((out / "run.json").read_text())["settings"]


@pytest.fixture
def model_file(tmp_path: Path) -> Path:
    """A file standing for a model: the settings record only its sha256."""
    path = tmp_path / "model.zip"
    path.write_bytes(b"a model")
    return path


def test_highway(tmp_path):
    run = HighwayRun(style="aggressive", actions="low-level", env_overrides=HIGHWAY_OVERRIDES)
    loaded = HighwayConfig.from_dict(recorded(run, tmp_path)["env"])
    assert loaded == HighwayConfig.from_dict(run.env_kwargs)
    assert loaded.net_file.is_file() and all(p.is_file() for p in loaded.additional_files)
    env = HighwayEnv(config=loaded)
    try:
        env.reset(seed=0)
        env.step(0)
    finally:
        env.close()


def test_adversarial_highway(tmp_path, model_file):
    run = AdversarialHighwayRun(victim=model_file, victim_config=HIGHWAY_OVERRIDES)
    loaded = AdversarialHighwayConfig.from_dict(recorded(run, tmp_path)["scene"])
    assert loaded == run.scene_config()
    scene = AdversarialHighwayEnv(loaded)
    try:
        scene.reset(seed=0)
        scene.step({agent: Maneuver.KEEP_LANE for agent in scene.agents})
    finally:
        scene.close()


@pytest.mark.parametrize("layout", ["skewed", "parallel"])
def test_parking(tmp_path, layout):
    run = ParkingRun(layout=layout, observation_mode="ego_frame", env_overrides=PARKING_OVERRIDES)
    loaded = ParkingEnvConfig.from_dict(recorded(run, tmp_path)["env"])
    assert loaded == run.env_config()
    env = ParkingEnv(config=loaded)
    env.reset(seed=0)
    env.step(STAND)


@pytest.mark.parametrize("layout, level, observation", [("garage", None, "camera"), ("obstacles", 3, "thesis")])
def test_parking_scene(tmp_path, layout, level, observation):
    run = ParkingRun(layout=layout, level=level, observation_mode=observation, env_overrides={"reward.c3": -1.0})
    loaded = SceneEnvConfig.from_dict(recorded(run, tmp_path)["env"])
    assert loaded == run.env_config()
    env = SceneEnv(config=loaded)
    env.reset(seed=0)
    env.step(env.action_space.sample() * 0)


def test_adversarial_parking(tmp_path, model_file):
    run = AdversarialParkingRun(victim=model_file, victim_config={**PARKING_OVERRIDES, "rules.npv_range": (0, 1)},
                                reward="region", omega=0.5)
    loaded = AdversarialParkingConfig.from_dict(recorded(run, tmp_path)["scene"])
    assert loaded == run.scene_config()
    scene = AdversarialParkingEnv(loaded)
    scene.reset(seed=0)
    scene.step({agent: STAND for agent in scene.agents})


def test_dynamic(tmp_path, model_file):
    run = DynamicTestRun(victims={"V0": model_file}, script={"delay_s": [1.0, 2.0], "yield_gap_m": None})
    loaded = AdversarialParkingConfig.from_dict(recorded(run, tmp_path)["scene"])
    assert loaded == run.scene_config()
    scene = AdversarialParkingEnv(loaded)
    scene.reset(seed=0)
    scene.step({agent: STAND for agent in scene.agents})


@pytest.mark.parametrize("layout", ["parallel", "garage"])
def test_plan(tmp_path, layout):
    run = PlanRun(layout=layout, cell=0.25)
    settings = recorded(run, tmp_path)
    assert HybridAStarConfig.from_dict(settings["planner"]) == run.planner_config()
    config_type = SceneEnvConfig if layout == "garage" else ParkingEnvConfig
    loaded = config_type.from_dict(settings["env"])
    assert loaded == run.env_config()
    env = SceneEnv(config=loaded) if layout == "garage" else ParkingEnv(config=loaded)
    env.reset(seed=0)


# The committed run folders that record a config (the parking and highway ones predate recorded settings): the
# config type of each recorded section.
RECORDED = {"adversarial-highway": {"scene": AdversarialHighwayConfig},
            "adversarial-parking": {"scene": AdversarialParkingConfig},
            "adversarial-dynamic": {"scene": AdversarialParkingConfig},
            "plan": {"planner": HybridAStarConfig, "env": ParkingEnvConfig}}
COMMITTED = sorted(p for p in REPO.glob("results/**/run.json")
                   if json.loads(p.read_text()).get("settings", {}).get("experiment") in RECORDED)


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: str(p.parent.relative_to(REPO / "results")))
def test_each_committed_record_loads_back_into_the_same_settings(path):
    """Recorded again, each loaded config is the record (a field added since, at its default, is no difference:
    the run folder accepts it, ``rundir.differences``)."""
    record = json.loads(path.read_text())
    settings = record["settings"]
    for key, config_type in RECORDED[settings["experiment"]].items():
        if "scene" in settings[key] and config_type is ParkingEnvConfig:  # toolkit plan in a §4.1 scene
            config_type = SceneEnvConfig
        again = resolved(config_type.from_dict(settings[key]))
        assert differences(record, {**settings, key: again}) == []
        assert {k: v for k, v in again.items() if k in settings[key]} == settings[key]


def test_the_committed_table_5_1_scene_runs():
    """The issue's case: the Table 5.1 run's recorded scene built, then reset (its net file was a string)."""
    settings = json.loads((REPO / "results/adversarial/table_5_1/run.json").read_text())["settings"]
    scene = AdversarialHighwayEnv(AdversarialHighwayConfig.from_dict(settings["scene"]))
    try:
        scene.reset(seed=0)
    finally:
        scene.close()
    assert len(COMMITTED) >= 40  # the RAFT, Table 5.1 and Hybrid A* runs: the test above is not vacuous
