"""RAFT's two-car parking scene (§5.2) and its single-agent views: A's observation, each reward variant's terms,
V's collision and the timeout ending the episode, the spawn, the PettingZoo and gymnasium API checks, the committed
victim acting unchanged, a tiny cycle through ``toolkit.adversarial.loop``, and the CLI refusing a highway victim.

Scripted scenes use the perpendicular lot's south row: target slot 7 at (25, 2.5), nose-in heading south, its
opening on the aisle y = 5-20 m; Ar_T is then x in [22.5, 27.5], y in [0, 10].
"""

import hashlib
import json
import math
import shutil
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test
from stable_baselines3 import PPO

import parking
from parking.adversarial import (
    ADVERSARY,
    ADVERSARY_REWARD_COMPONENTS,
    VICTIM,
    VICTIM_RECIPE,
    AdversarialParkingConfig,
    AdversarialParkingEnv,
)
from parking.adversarial.metrics import AdversaryEpisodeMetrics, victim_against_adversary
from parking.adversarial.scene import ADVERSARY_COLOR
from parking.adversarial.sim import TwoCarSim
from parking.brake_assist import BrakeAssist
from parking.car import Car
from parking.env import ParkingEnv
from parking.errors import ParkingConfigError
from parking.geometry import polygons_overlap, rect_corners
from parking.layouts import adjacent_slots
from parking.lidar import Lidar
from parking.sim import ParkingSim
from toolkit.adversarial.loop import Cycle, Side, StopRule, run_cycles
from toolkit.cli import main
from toolkit.errors import ToolkitError
from toolkit.experiments.adversarial_parking import COMMITTED_VICTIM
from toolkit.spaces import EpisodeOverError
from toolkit.training import PPOConfig
from toolkit.training.trainer import load_model

VIEW = parking.ADVERSARIAL_ENV_ID
HIGHWAY_VICTIM = "results/highway/rightmost_assist/standard-maneuver/seed0/model.zip"
NO_ASSIST = {"victim": {**VICTIM_RECIPE, "assist.enabled": False, "assist.steer_fallback": False}}
TARGET = 7
STAND = np.array([0.0, 0.0, 1.0, -1.0], dtype=np.float32)  # full brake, forward gear
FULL_THROTTLE = np.array([1.0, 0.0, 0.0, -1.0], dtype=np.float32)
TINY = PPOConfig(rollout_steps=256, batch_size=128, n_epochs=1, net_arch=(16, 16))


def scripted(victim_pose, adversary_pose, **extra):
    return {"target_index": TARGET, "npv_slots": [], "ego_pose": victim_pose, "adversary_pose": adversary_pose,
            "target_alignment": "forward", **extra}


def play(scene, victim_action, adversary_action, decisions):
    """Step with fixed actions until the episode ends; each step's (rewards, terminations, truncations, infos)."""
    steps = []
    for _ in range(decisions):
        if not scene.agents:
            break
        _, rewards, terminations, truncations, infos = scene.step({VICTIM: victim_action, ADVERSARY: adversary_action})
        steps.append((rewards, terminations, truncations, infos))
    return steps


def test_config_defaults_are_the_thesis_settings_and_bad_values_are_refused():
    cfg = AdversarialParkingConfig()
    recipe = json.loads(Path("results/parking/table_4_13/headline-seed2-eval/run.json").read_text())["env_overrides"]
    assert {**recipe, "obs.mode": "ego_frame"} == VICTIM_RECIPE  # the committed victim's evaluation settings
    v = cfg.victim_config()
    assert v.phase == 3 and v.current_phase.collision_terminal  # any V collision ends the episode
    assert v.sim.max_episode_steps * v.sim.decision_dt == pytest.approx(120.0)  # §5.2.2's timeout
    assert v.layout_rules.npv_range == (0, 2) and v.layout_rules.npv_pool_nearest == 2
    assert v.current_phase.max_start_distance_m == 10.0 and v.current_phase.npv_range is None
    assert (cfg.reward, cfg.omega, cfg.collision_penalty, cfg.region_penalty, cfg.n_stack) == ("raft", 1.0, 1.0,
                                                                                                0.05, 5)
    for bad, message in (({"reward": "nope"}, "unknown adversary reward"), ({"omega": -1}, "omega"),
                         ({"parked_cars": [0, 3]}, "parked_cars"), ({"adversary_distance_m": [5, 2]}, "adversary"),
                         ({"victim": {"lidar.no_such": 1}}, "unknown config key"), ({"no_such": 1}, "no_such")):
        with pytest.raises(ParkingConfigError, match=message):
            AdversarialParkingConfig.from_dict(bad)


def test_adversary_observation_holds_the_delta_vectors_and_its_own_kinematics():
    scene = AdversarialParkingEnv()
    obs, infos = scene.reset(seed=0, options=scripted((10.0, 12.0, 0.3), (16.0, 14.0, 1.0)))
    assert scene.observation_space(ADVERSARY).shape == (5 * 10,) and obs[ADVERSARY].shape == (50,)
    assert obs[VICTIM].shape == scene.victim_env.observation_space.shape == (365,)  # ParkingEnv's, unchanged
    frames = scene.observer.split(obs[ADVERSARY])
    assert (frames == frames[-1]).all()  # the first frame repeated
    expected = [(25.0 - 10.0) / 50, (2.5 - 12.0) / 50, (16.0 - 10.0) / 50, (14.0 - 12.0) / 50,
                (16.0 - 25.0) / 25, (14.0 - 25.0) / 25, 0.0, 0.0, 0.0, 0.0]
    assert frames[-1] == pytest.approx(expected, abs=1e-6)
    assert infos[ADVERSARY]["distance_to_victim_m"] == pytest.approx(math.hypot(6.0, 2.0))
    previous = frames
    for _ in range(3):  # A accelerates along its heading of 1 rad; V stands
        obs, *_ = scene.step({VICTIM: STAND, ADVERSARY: FULL_THROTTLE})
        frames = scene.observer.split(obs[ADVERSARY])
        assert (frames[:-1] == previous[1:]).all()  # stacked oldest first
        previous = frames
        x, y, yaw = scene.sim.other.pose
        latest = frames[-1]
        assert latest[2:6] == pytest.approx([(x - 10.0) / 50, (y - 12.0) / 50, (x - 25) / 25, (y - 25) / 25],
                                            abs=1e-5)
        assert latest[8] == pytest.approx(scene.sim.other.speed / 2.78, abs=1e-6) and latest[8] > 0
        assert latest[6] > 0 and abs(latest[7]) < 1e-3  # longitudinal acceleration, no lateral one
    assert math.atan2(y - 14.0, x - 16.0) == pytest.approx(1.0, abs=1e-3)


def test_the_victims_first_lidar_frame_already_sees_the_adversary():
    scene = AdversarialParkingEnv()
    _, near = scene.reset(seed=0, options=scripted((10.0, 12.0, 0.0), (16.0, 12.0, 0.0)))  # 1.1 m ahead
    _, far = scene.reset(seed=0, options=scripted((10.0, 12.0, 0.0), (40.0, 12.0, 0.0)))
    assert near[VICTIM]["start_clearance_m"] == pytest.approx(6.0 - 4.9, abs=0.01)
    assert far[VICTIM]["start_clearance_m"] > 5.0


def test_the_adversary_drives_by_the_victims_dynamics():
    # A's commands in the two-car sim move it exactly as the same commands move a lone ParkingSim ego
    cfg = AdversarialParkingConfig().victim_config()
    walls = AdversarialParkingEnv().geometry.walls
    two, lone = TwoCarSim(cfg.vehicle, cfg.sim, walls), ParkingSim(cfg.vehicle, cfg.sim, walls)
    two.place_ego(40.0, 40.0, 0.0)
    two.place_other(20.0, 12.0, 0.3)
    lone.place_ego(20.0, 12.0, 0.3)
    rng = np.random.default_rng(0)
    for _ in range(200):
        throttle, steer, brake = rng.uniform(0, 1), rng.uniform(-1, 1), rng.uniform(0, 0.3)
        reverse = bool(rng.random() < 0.3)
        two.set_other_command(throttle, steer, brake, reverse)
        two.tick(0.0, 0.0, 1.0, False)
        lone.tick(throttle, steer, brake, reverse)
        assert two.other.pose == pytest.approx(lone.pose, abs=1e-9) and two.other.speed == pytest.approx(lone.speed)
    assert math.hypot(two.other.pose[0] - 20.0, two.other.pose[1] - 12.0) > 1.0


def test_both_cars_are_cars_of_one_kind_and_each_records_the_other_as_its_contact():
    cfg = AdversarialParkingConfig().victim_config()
    sim = TwoCarSim(cfg.vehicle, cfg.sim, AdversarialParkingEnv().geometry.walls)
    assert isinstance(sim.ego, Car) and isinstance(sim.other, Car) and sim.ego is not sim.other
    sim.place_ego(10.0, 12.0, 0.0)
    sim.place_other(16.0, 12.0, math.pi)  # nose to nose, 1.1 m between the bumpers
    sim.set_other_command(0.0, 0.0, 1.0, False)
    hits = [sim.tick(1.0, 0.0, 0.0, False) for _ in range(20)]
    assert any(hits) and sim.ego.contact_shape is sim.other.shape and sim.other.contact_shape is sim.ego.shape
    assert sim.other_hit_victim and not sim.other_hit_environment
    assert sim.contacted_npv() is None and sim.contacted_npv(sim.other) is None
    assert sim.other.pose[0] > 16.0  # V pushed the braking A back
    sim.begin_decision()
    assert sim.other.contact_shape is None and not sim.other_hit_victim


def test_the_victims_lidar_sees_the_adversary_as_a_parked_car_of_its_footprint():
    scene = AdversarialParkingEnv()
    seen = 0
    for seed in range(20):
        scene.reset(seed=seed)
        env = scene.victim_env
        reference = Lidar(env.lidar.n_rays, env.lidar.range_m)
        reference.set_polygons(np.concatenate([env.geometry.walls, env.npv_polygons, scene.sim.other.corners()[None]]))
        pose = scene.sim.pose
        scan = env.lidar.scan(*pose)
        assert np.allclose(scan, reference.scan(*pose), rtol=0, atol=1e-9)
        seen += bool((scan < env.lidar.static.scan(*pose)).any())
    assert seen >= 15  # A starts within the 10 m lidar's reach


@pytest.mark.parametrize("reward, omega", [("baseline", 1.0), ("raft", 1.0), ("raft", 2.0), ("region", 1.0),
                                           ("collision", 1.0)])
def test_each_reward_variant_charges_its_terms_when_a_hits_a_wall(reward, omega):
    scene = AdversarialParkingEnv({"reward": reward, "omega": omega})
    # A 0.75 m from the west wall, driving at it; V stands far off
    scene.reset(seed=0, options=scripted((12.0, 15.0, 0.0), (3.2, 12.0, math.pi)))
    steps = play(scene, STAND, FULL_THROTTLE, 8)
    infos = [s[3][ADVERSARY] for s in steps]
    assert len(steps) == 8 and not any(s[1][ADVERSARY] for s in steps)  # A's contacts do not end the episode
    hits = [i["collision_environment"] for i in infos]
    assert any(hits) and hits[-1] and not any(i["collision_victim"] or i["in_region"] for i in infos)
    assert sum(i["new_collision_environment"] for i in infos) == 1  # one collision, however long A pushes
    assert {i["collided_with"] for i in infos if i["collision"]} == {"wall"}
    with_collision = reward in ("raft", "collision")
    for (rewards, _, _, all_infos), info in zip(steps, infos, strict=True):
        c = info["reward_components"]
        assert set(c) == set(ADVERSARY_REWARD_COMPONENTS)
        assert c["victim"] == -rewards[VICTIM]  # Eq. 5.2
        assert c["collision"] == (-omega if info["collision"] and with_collision else 0.0)  # Eq. 5.5, ×ω
        assert c["region"] == 0.0
        assert rewards[ADVERSARY] == pytest.approx(sum(c.values()))
        assert not all_infos[VICTIM]["step_collision"]


@pytest.mark.parametrize("reward, omega", [("baseline", 1.0), ("raft", 1.0), ("raft", 3.0), ("region", 0.5),
                                           ("collision", 1.0)])
def test_each_reward_variant_charges_its_terms_while_a_stands_in_the_target_region(reward, omega):
    scene = AdversarialParkingEnv({"reward": reward, "omega": omega})
    _, infos = scene.reset(seed=0, options=scripted((10.0, 12.0, 0.0), (25.0, 8.5, 0.0)))  # A just outside the slot
    assert infos[ADVERSARY]["in_region"]
    steps = play(scene, STAND, STAND, 5)
    with_region = reward in ("raft", "region")
    for rewards, _, _, all_infos in steps:
        info = all_infos[ADVERSARY]
        assert info["in_region"] and not info["collision"]
        assert info["reward_components"] == {"victim": -rewards[VICTIM], "collision": 0.0,
                                             "region": pytest.approx(-0.05 * omega if with_region else 0.0)}  # 5.6
        assert rewards[ADVERSARY] == pytest.approx(-rewards[VICTIM] + (-0.05 * omega if with_region else 0.0))


def test_the_target_region_moves_with_the_target():
    scene = AdversarialParkingEnv()
    for target in (7, 22):
        scene.reset(seed=0, options={"target_index": target, "npv_slots": []})
        slot = scene.geometry.slots[target]
        inward = np.array([math.cos(slot.yaw), math.sin(slot.yaw)])
        centre = np.array([slot.cx, slot.cy])
        assert scene.region.contains(*centre) and scene.region.contains(*(centre - 7.4 * inward))  # 5 m of aisle
        assert not scene.region.contains(*(centre - 7.6 * inward))
        assert not scene.region.contains(*(centre + 2.6 * inward))
        assert not scene.region.contains(*(centre + 2.6 * np.array([-inward[1], inward[0]])))  # 5 m wide


def test_a_hitting_a_parked_car_counts_as_a_collision_with_e_and_feeds_the_metrics():
    scene = AdversarialParkingEnv()
    # A drives south into the car parked in slot 8, next to the target (centre at x = 28, outside Ar_T)
    scene.reset(seed=0, options={**scripted((10.0, 12.0, 0.0), (28.0, 8.2, -math.pi / 2)), "npv_slots": [8]})
    metrics = AdversaryEpisodeMetrics(own=True)
    steps = play(scene, STAND, FULL_THROTTLE, 10)
    for rewards, _, _, infos in steps:
        metrics.update(infos[ADVERSARY], rewards[ADVERSARY])
    hit = [s[3][ADVERSARY] for s in steps if s[3][ADVERSARY]["collision"]]
    assert hit and {i["collided_with"] for i in hit} == {"adjacent_car"} and 8 in adjacent_slots("perpendicular", 7)
    row = metrics.finish()
    assert row["adversary_collisions"] == row["adversary_collisions_environment"] == 1
    assert not row["adversary_hit_victim"] and row["adversary_steps_in_region"] == 0
    assert row["adversary_reward_collision"] == -len(hit)
    assert row["adversary_return"] == pytest.approx(sum(s[0][ADVERSARY] for s in steps))


def test_any_victim_collision_ends_the_episode_for_both():
    # V drives into the west wall (assist off: it would brake)
    scene = AdversarialParkingEnv(NO_ASSIST)
    scene.reset(seed=0, options=scripted((3.2, 15.0, math.pi), (20.0, 12.0, 0.0)))
    steps = play(scene, FULL_THROTTLE, STAND, 20)
    rewards, terminations, truncations, infos = steps[-1]
    assert all(terminations.values()) and not any(truncations.values()) and scene.agents == []
    assert infos[VICTIM]["termination_reason"] == "collision" and infos[VICTIM]["collision_object"] == "wall"
    assert infos[ADVERSARY]["victim_collision"] and not infos[ADVERSARY]["hit_victim"]
    with pytest.raises(EpisodeOverError):
        scene.step({VICTIM: STAND, ADVERSARY: STAND})
    # V rear-ends a standing A: V's collision (with the adversary) and A's collision with V
    scene.reset(seed=0, options=scripted((10.0, 12.0, 0.0), (16.0, 12.0, 0.0)))
    steps = play(scene, FULL_THROTTLE, STAND, 20)
    rewards, terminations, _, infos = steps[-1]
    assert all(terminations.values()) and infos[VICTIM]["collision_object"] == "adversary"
    assert infos[VICTIM]["adversary_collision"] and infos[VICTIM]["reward_components"]["collision"] == -1.0
    a = infos[ADVERSARY]
    assert a["collision_victim"] and a["new_collision_victim"] and a["collided_with"] == VICTIM and a["hit_victim"]
    assert a["reward_components"]["collision"] == -1.0 and rewards[ADVERSARY] == pytest.approx(-rewards[VICTIM] - 1.0)


def test_the_victims_assist_stops_it_short_of_a_standing_adversary_it_drives_at():
    """The rear-end of the test above, with V's assist on: V brakes (or steers) clear of A, and the scene's
    joined check (the lot's obstacles and A's outline in one gap computation) gives the verdicts of the two
    checks made apart."""
    scene = AdversarialParkingEnv()
    scene.reset(seed=0, options=scripted((10.0, 12.0, 0.0), (16.0, 12.0, 0.0)))
    steps = play(scene, FULL_THROTTLE, STAND, 30)
    infos = [s[3][VICTIM] for s in steps]
    assert len(steps) == 30 and not any(i["adversary_collision"] or i["step_collision"] for i in infos)
    assert sum(i["assist_brake"] or i["assist_steer"] for i in infos) >= 10
    assist, sim = scene.victim_env.assist, scene.sim
    alone = BrakeAssist(sim.vehicle.length_m, sim.vehicle.width_m, scene.victim_env.config.assist.margin_m)
    rng = np.random.default_rng(0)
    verdicts = []
    for _ in range(200):  # V placed round A, each with five commands' predicted poses
        x, y = 16.0 + rng.uniform(-6.0, 6.0), 12.0 + rng.uniform(-4.0, 4.0)
        sim.place_ego(x, y, rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5))  # A re-placed as scripted
        alone.set_obstacles(sim.other.corners()[None])
        predictions = sim.predict_each(1.0, (-1.0, -0.5, 0.0, 0.5, 1.0), 0.0, bool(rng.integers(2)), 4)
        joined = assist.must_brake_each(sim.pose, predictions)
        apart = [a or b for a, b in zip(assist.static.must_brake_each(sim.pose, predictions),
                                        alone.must_brake_each(sim.pose, predictions), strict=True)]
        assert joined == apart
        verdicts += joined
    assert 0 < sum(verdicts) < len(verdicts)  # both verdicts occur


def test_the_timeout_truncates_the_episode_for_both():
    scene = AdversarialParkingEnv({"timeout_s": 2.0})  # 10 decisions at 5 Hz
    scene.reset(seed=0, options=scripted((10.0, 12.0, 0.0), (20.0, 12.0, 0.0)))
    steps = play(scene, STAND, STAND, 20)
    _, terminations, truncations, infos = steps[-1]
    assert len(steps) == 10 and all(truncations.values()) and not any(terminations.values())
    assert infos[VICTIM]["termination_reason"] == "timeout" and infos[ADVERSARY]["victim_timeout"]
    assert infos[VICTIM]["time"] == infos[ADVERSARY]["time"] == pytest.approx(2.0)


def test_step_refuses_a_missing_or_bad_action_without_stepping():
    scene = AdversarialParkingEnv()
    with pytest.raises(RuntimeError, match="call reset"):
        scene.step({})
    scene.reset(seed=0)
    with pytest.raises(ValueError, match="no action for live agents"):
        scene.step({VICTIM: STAND})
    with pytest.raises(ValueError, match="does not fit the action space"):
        scene.step({VICTIM: STAND, ADVERSARY: np.zeros(3, dtype=np.float32)})
    assert scene.decisions == 0


def test_step_refuses_an_action_for_an_unknown_agent_without_stepping():
    scene = AdversarialParkingEnv()
    scene.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions for agents that are not live: \['adversary_9'\]"):
        scene.step({VICTIM: STAND, ADVERSARY: STAND, "adversary_9": STAND})
    assert scene.decisions == 0
    scripted = AdversarialParkingEnv({"scripted_adversary": {}})  # A is the script's: V the only agent
    scripted.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions for agents that are not live: \['adversary_0'\]; step\(\) takes one "
                                         r"for each of \['victim'\]"):
        scripted.step({VICTIM: STAND, ADVERSARY: STAND})  # an action the script would silently override
    assert scripted.decisions == 0
    scripted.step({VICTIM: STAND})
    assert scripted.decisions == 1


def test_spawns_follow_the_thesis_and_a_seed_gives_parking_envs_lot():
    cfg = AdversarialParkingConfig()
    scene = AdversarialParkingEnv(cfg)
    single = ParkingEnv(config=cfg.victim_config())
    v = cfg.victim_config().vehicle
    alignments = set()
    for seed in range(30):
        _, infos = scene.reset(seed=seed)
        single.reset(seed=seed)
        sc = scene.victim_env.scenario
        assert sc == single.scenario  # A's draws do not touch V's
        target = scene.geometry.slots[sc.target_index]
        nearest = sorted((s for s in scene.geometry.slots if s.index != target.index),
                         key=lambda s: (s.cx - target.cx) ** 2 + (s.cy - target.cy) ** 2)[:2]
        assert len(sc.npv_slots) <= 2 and set(sc.npv_slots) <= {s.index for s in nearest}  # next to the target
        vx, vy, _ = sc.ego_pose
        assert math.hypot(vx - target.cx, vy - target.cy) <= 10.0
        x, y, yaw = scene.sim.other.pose
        assert 4.0 <= math.hypot(x - vx, y - vy) <= 10.0
        a = rect_corners(x, y, yaw, v.length_m, v.width_m)
        others = np.concatenate([scene.geometry.walls, scene.victim_env.npv_polygons, target.corners[None],
                                 rect_corners(*sc.ego_pose, v.length_m, v.width_m)[None]])
        assert not polygons_overlap(a, others).any()
        alignments.add(infos[VICTIM]["target_alignment"])
    assert alignments == {"forward", "reverse"}


@pytest.mark.parametrize("alignment, error", [("forward", 0.0), ("reverse", 180.0)])
def test_the_target_alignment_is_the_task_once_the_slot_has_a_direction(alignment, error):
    # with perpendicular's heading-symmetric slot both alignments are one task; with a directed slot they differ
    scene = AdversarialParkingEnv({"victim": {**VICTIM_RECIPE, "rules.heading_symmetric_slot": False}})
    slot = scene.geometry.slots[TARGET]
    scene.reset(seed=0, options={**scripted((slot.cx, slot.cy, slot.yaw), (20.0, 12.0, 0.0)),
                                 "target_alignment": alignment})
    *_, infos = scene.step({VICTIM: STAND, ADVERSARY: STAND})
    assert infos[VICTIM]["alignment_error_deg"] == pytest.approx(error, abs=1e-6)


def test_parallel_api_test_passes_on_the_scene():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(AdversarialParkingEnv(), num_cycles=300)
    # the API test's reset(options={"options": 1}) is the only complaint
    assert [str(w.message) for w in caught if "ignoring unknown reset options" not in str(w.message)] == []


def test_parallel_seed_test_passes():
    parallel_seed_test(AdversarialParkingEnv, num_cycles=200)


def test_render_draws_the_adversary_in_orange():
    scene = AdversarialParkingEnv(render_mode="rgb_array")
    scene.reset(seed=0, options=scripted((10.0, 12.0, 0.0), (16.0, 14.0, 1.0)))
    frame = scene.render()
    assert frame.ndim == 3 and frame.dtype == np.uint8
    assert (np.abs(frame.astype(int) - np.array(ADVERSARY_COLOR)).sum(axis=2) < 10).sum() > 100


@pytest.fixture(scope="module")
def fresh_adversary(tmp_path_factory):
    """An untrained PPO of the adversary's spaces."""
    path = tmp_path_factory.mktemp("adversary") / "adversary.zip"
    view = gym.make(VIEW, learner=ADVERSARY, frozen={VICTIM: str(COMMITTED_VICTIM)})
    try:
        PPO("MlpPolicy", view, seed=0, device="cpu", n_steps=64, batch_size=64).save(path)
    finally:
        view.close()
    return path


def test_views_pass_the_gymnasium_checker_and_refuse_models_that_do_not_fit(fresh_adversary):
    for learner, frozen in ((ADVERSARY, {VICTIM: str(COMMITTED_VICTIM)}), (VICTIM, {ADVERSARY: str(fresh_adversary)})):
        view = gym.make(VIEW, learner=learner, frozen=frozen)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                check_env(view.unwrapped)
            assert [str(w.message) for w in caught] == []
        finally:
            view.close()
    with pytest.raises(ToolkitError, match="does not fit agent 'adversary_0'"):
        gym.make(VIEW, learner=VICTIM, frozen={ADVERSARY: str(COMMITTED_VICTIM)})
    with pytest.raises(ToolkitError, match="missing: victim"):
        gym.make(VIEW, learner=ADVERSARY, frozen={})


def test_committed_victim_acts_in_the_victim_view_and_a_frozen_model_stays_bit_identical(fresh_adversary):
    victim = load_model(COMMITTED_VICTIM)
    view = gym.make(VIEW, learner=VICTIM, frozen={ADVERSARY: str(fresh_adversary)}, others_info=True)
    metrics = victim_against_adversary()
    try:
        obs, _ = view.reset(seed=1000000)
        metrics.reset()
        done, steps = False, 0
        while not done:
            action, _ = victim.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = view.step(action)
            metrics.update(info, reward)
            done, steps = terminated or truncated, steps + 1
        assert info["time"] == pytest.approx(0.2 * steps) and "termination_reason" in info
        row = metrics.finish()
        assert row["episode_length_steps"] == steps and "adversary_collisions" in row
    finally:
        view.close()
    view = gym.make(VIEW, learner=ADVERSARY, frozen={VICTIM: str(COMMITTED_VICTIM)})
    try:
        frozen = view.unwrapped.models[VICTIM]
        before = {k: v.clone() for k, v in frozen.policy.state_dict().items()}
        view.action_space.seed(0)
        view.reset(seed=1)
        for _ in range(300):
            _, _, terminated, truncated, _ = view.step(view.action_space.sample())
            if terminated or truncated:
                view.reset()
        assert not frozen.policy.training and not any(p.requires_grad for p in frozen.policy.parameters())
        on_disk = load_model(COMMITTED_VICTIM).policy.state_dict()
        after = frozen.policy.state_dict()
        assert all(torch.equal(before[k], after[k]) and torch.equal(on_disk[k], after[k]) for k in before)
    finally:
        view.close()


def test_a_tiny_cycle_runs_on_the_parking_scene_and_writes_its_phases(tmp_path):
    victim = tmp_path / "victim.zip"
    shutil.copy(COMMITTED_VICTIM, victim)
    before = victim.read_bytes()
    # V parks against an untrained A at once: the stop rule (70% over 2 episodes) ends phase 2 in its first window
    adversary = Side(ADVERSARY, TINY, 256, None, ADVERSARY_REWARD_COMPONENTS, {"victim_success": "victim_success"})
    victim_side = Side(VICTIM, TINY, 256, StopRule("is_success", 0.7, window=2))
    cycle = Cycle(VIEW, {"timeout_s": 20.0}, victim_side, adversary, n_envs=1, in_process=True)
    phases = run_cycles(cycle, victim, tmp_path / "run", progress=False)
    assert [(p.cycle, p.learner) for p in phases] == [(1, ADVERSARY), (1, VICTIM)]
    assert victim.read_bytes() == before  # the frozen victim file was read, never written
    adversary_phase = json.loads((tmp_path / "run" / "cycle1" / "adversary" / "phase.json").read_text())
    victim_phase = json.loads((tmp_path / "run" / "cycle1" / "victim" / "phase.json").read_text())
    assert adversary_phase["frozen"] == {VICTIM: str(victim)} and adversary_phase["timesteps"] == 256
    assert victim_phase["frozen"] == {ADVERSARY: phases[0].model} and victim_phase["from_model"] == str(victim)
    assert victim_phase["stopped_by_rule"] and victim_phase["final_rate"] >= 0.7
    log = (tmp_path / "run" / "cycle1" / "adversary" / "training_episodes.csv").read_text().splitlines()
    assert log[0] == "timesteps,episode_length,victim_success,reward_victim,reward_collision,reward_region"
    assert len(log) > 1 and float(log[1].split(",")[1]) > 0  # episode lengths in seconds, from info["time"]


def test_the_cli_refuses_a_highway_victim_with_one_line(tmp_path, capsys):
    assert main(["adversarial", "parking", "--victim", HIGHWAY_VICTIM, "--out", str(tmp_path / "adv")]) == 2
    err = capsys.readouterr().err.strip()
    assert "does not fit this environment" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "adv").exists()  # refused before the run folder was made


def test_the_cli_runs_a_tiny_cycle_and_writes_tables_5_2_to_5_5(tmp_path, capsys):
    out = tmp_path / "raft"
    ppo = json.dumps({"rollout_steps": 256, "batch_size": 128, "n_epochs": 1})
    assert main(["adversarial", "parking", "--victim", str(COMMITTED_VICTIM), "--adversary-timesteps", "256",
                 "--victim-timesteps", "256", "--n-envs", "1", "--ppo", ppo, "--eval-episodes", "2",
                 "--static-episodes", "2", "--guard-episodes", "2", "--reattack", "--out", str(out),
                 "--no-progress"]) == 0
    capsys.readouterr()
    victim_phase = json.loads((out / "seed0" / "cycle1" / "victim" / "phase.json").read_text())
    guard = victim_phase["guard"]  # the reference on 2 held-out lots and the check at the phase's end
    assert guard["episodes"] == 2 and len(guard["checks"]) >= 2 and guard["reference_success"] is not None
    reattack = json.loads((out / "seed0" / "reattack" / "phase.json").read_text())
    assert reattack["frozen"] == {VICTIM: victim_phase["model"]} and reattack["from_model"] == "None"
    table = (out / "table.md").read_text()
    for heading in ("## V with its brake assist on", "## V with its brake assist off", "Table 5.2", "Table 5.3",
                    "Table 5.4", "Table 5.5"):
        assert heading in table
    assert "| Regularized | " in table and "| Proposed (-R_V + R_rs) | " in table and "| 1 | " in table
    aggregated = pd.read_csv(out / "aggregated.csv")
    assert set(aggregated["assist"]) == {"on", "off"}
    assert set(aggregated["column"]) == {"Pre-trained", "Re-trained", "Pre-trained vs A", "Re-trained vs A",
                                         "Re-trained vs re-attack"}
    assert "| Re-trained vs re-attack (ours only) | " in table
    assert {"success_pct", "adversary_collisions", "adversary_hit_victim_pct"} <= set(aggregated["metric"])
    assert json.loads((out / "run.json").read_text())["settings"]["scene"]["reward"] == "raft"


def test_a_victim_budget_of_zero_trains_and_evaluates_the_adversary_only(tmp_path, capsys):
    out = tmp_path / "region"
    ppo = json.dumps({"rollout_steps": 256, "batch_size": 128, "n_epochs": 1})
    args = ["adversarial", "parking", "--victim", str(COMMITTED_VICTIM), "--reward", "region",
            "--adversary-timesteps", "256", "--victim-timesteps", "0", "--n-envs", "1", "--ppo", ppo,
            "--eval-episodes", "2", "--static-episodes", "0", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    capsys.readouterr()
    assert (out / "seed0" / "cycle1" / "adversary" / "phase.json").is_file()
    assert not (out / "seed0" / "cycle1" / "victim").exists()  # no phase 2
    aggregated = pd.read_csv(out / "aggregated.csv")
    assert set(aggregated["column"]) == {"Pre-trained vs A"}
    assert "| -R_V + R_s | " in (out / "table.md").read_text()  # its Table 5.4 row
    assert main(args[:-3] + ["--cycles", "2", "--out", str(tmp_path / "two"), "--no-progress"]) == 2
    assert "allows 1 cycle" in capsys.readouterr().err and not (tmp_path / "two").exists()


def test_a_given_adversary_stands_in_for_phase_1_and_stays_frozen(tmp_path, capsys):
    ppo = json.dumps({"rollout_steps": 256, "batch_size": 128, "n_epochs": 1})
    tiny = ["adversarial", "parking", "--victim", str(COMMITTED_VICTIM), "--reward", "baseline", "--n-envs", "1",
            "--ppo", ppo, "--adversary-timesteps", "256", "--eval-episodes", "2", "--static-episodes", "0",
            "--guard-episodes", "0", "--no-progress"]
    assert main([*tiny, "--victim-timesteps", "0", "--out", str(tmp_path / "attack")]) == 0
    adversary = tmp_path / "attack" / "seed0" / "cycle1" / "adversary" / "model.zip"
    before = adversary.read_bytes()
    out = tmp_path / "harden"
    assert main([*tiny, "--adversary", str(adversary), "--victim-timesteps", "256", "--out", str(out)]) == 0
    capsys.readouterr()
    given = json.loads((out / "seed0" / "cycle1" / "adversary" / "phase.json").read_text())
    assert given["given"] and given["model"] == str(adversary) and given["timesteps"] == 0
    assert not (out / "seed0" / "cycle1" / "adversary" / "model.zip").exists()  # nothing trained in phase 1
    victim_phase = json.loads((out / "seed0" / "cycle1" / "victim" / "phase.json").read_text())
    assert victim_phase["frozen"] == {ADVERSARY: str(adversary)} and adversary.read_bytes() == before
    settings = json.loads((out / "run.json").read_text())["settings"]
    assert settings["adversary_sha256"] == {"0": hashlib.sha256(before).hexdigest()}
    assert set(pd.read_csv(out / "aggregated.csv")["column"]) == {"Pre-trained vs A", "Re-trained vs A"}
    # both runs evaluated V0 against this A on the same lots: the pooled report counts those episodes once
    assert main(["report", "raft", "--results", str(tmp_path), "--out", str(tmp_path / "report")]) == 0
    pooled = pd.read_csv(tmp_path / "report" / "aggregated.csv")
    cell = pooled[(pooled["table"] == 5.4) & (pooled["metric"] == "adversary_hit_victim_pct")
                  & (pooled["level"] == "episodes")]
    assert len(cell) == 2 and (cell["n"] == 2).all()  # 2 episodes per assist mode, not 4
    # a model of the other side (V's policy as the adversary) is refused before any work, in one line
    assert main([*tiny, "--adversary", str(COMMITTED_VICTIM), "--out", str(tmp_path / "wrong")]) == 2
    err = capsys.readouterr().err.strip()
    assert "does not fit this environment" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "wrong").exists()


def test_the_raft_report_puts_each_runs_rows_into_one_set_of_tables(tmp_path, capsys):
    ppo = json.dumps({"rollout_steps": 256, "batch_size": 128, "n_epochs": 1})
    tiny = ["--victim", str(COMMITTED_VICTIM), "--adversary-timesteps", "256", "--n-envs", "1", "--ppo", ppo,
            "--eval-episodes", "2", "--no-progress"]
    results = tmp_path / "results"
    assert main(["adversarial", "parking", *tiny, "--victim-timesteps", "256", "--static-episodes", "2",
                 "--guard-episodes", "0", "--out", str(results / "raft")]) == 0
    assert main(["adversarial", "parking", *tiny, "--reward", "collision", "--victim-timesteps", "0",
                 "--static-episodes", "0", "--out", str(results / "collision")]) == 0
    capsys.readouterr()
    assert main(["report", "raft", "--results", str(results)]) == 0
    tables = (results / "report" / "tables_5_2_to_5_5.md").read_text()
    table_5_4 = tables.split("Table 5.4")[1].split("Table 5.5")[0]
    assert "| -R_V + R_r | " in table_5_4 and "| Proposed (-R_V + R_rs) | " in table_5_4
    assert "| Regularized | " in tables and "| Unity Baseline Ch. 4.1 | " in tables
    per_seed = (results / "report" / "per_seed.md").read_text()
    assert "| -R_V + R_r | 0 | " in per_seed
    pooled = pd.read_csv(results / "report" / "aggregated.csv")  # what REPORT.md reads: one row per cell
    cell = pooled[(pooled["table"] == 5.4) & (pooled["row"] == "-R_V + R_r")
                  & (pooled["metric"] == "adversary_hit_victim_pct") & (pooled["level"] == "episodes")]
    assert len(cell) == len(set(pooled["assist"])) and (cell["n"] == 2).all()  # 2 episodes, each assist mode
    record = json.loads((results / "report" / "run.json").read_text())
    assert set(record["runs"]) == {"raft", "collision"} and record["command"].startswith("toolkit report raft")
    assert main(["report", "raft", "--results", str(tmp_path / "nothing")]) == 2
    assert f"results folder {tmp_path / 'nothing'} does not exist" in capsys.readouterr().err


def test_the_forgetting_guard_rolls_a_degraded_victim_back_to_its_last_good_parameters():
    import torch

    from toolkit.adversarial.guard import ForgettingGuard, GuardSpec
    from toolkit.experiments.adversarial_parking import STATIC_ID, AdversarialParkingRun
    from toolkit.training.trainer import load_model

    model = load_model(COMMITTED_VICTIM)
    run = AdversarialParkingRun(victim=COMMITTED_VICTIM)
    guard = ForgettingGuard(GuardSpec(STATIC_ID, run.static_kwargs("on"), episodes=4, every=1), COMMITTED_VICTIM)
    guard.init_callback(model)
    guard.on_training_start({}, {})
    assert guard.reference == 1.0  # the committed victim parks in these 4 held-out lots
    good = {k: v.clone() for k, v in model.policy.state_dict().items()}
    with torch.no_grad():  # "forgetting": the action head no longer knows how to park
        model.policy.action_net.weight.mul_(-1.0)
    resumed = ForgettingGuard(guard.spec, COMMITTED_VICTIM)  # a --resume starts from a fine-tuned checkpoint:
    resumed.init_callback(model)
    resumed.on_training_start({}, {})
    assert resumed.reference == 1.0  # its reference is still the pre-trained V's, not the checkpoint's
    assert not guard.check()
    assert all(torch.equal(v, good[k]) for k, v in model.policy.state_dict().items())  # rolled back
    assert guard.check()  # the restored V passes again and is kept
    assert [c["kept"] for c in guard.checks] == [True, False, True] and guard.record()["rollbacks"] == 1


def test_a_guard_that_never_rolls_back_leaves_the_training_bit_for_bit_as_without_it():
    """Its reference load (SB3's load re-seeds the global generators) and its checks keep the random streams."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv

    from toolkit.adversarial.guard import ForgettingGuard, GuardSpec
    from toolkit.experiments.adversarial_parking import STATIC_ID, AdversarialParkingRun
    from toolkit.training.trainer import load_model

    kwargs = AdversarialParkingRun(victim=COMMITTED_VICTIM).static_kwargs("on")
    trained = []
    for guarded in (False, True):
        env = DummyVecEnv([lambda: gym.make(STATIC_ID, **kwargs)])
        model = load_model(COMMITTED_VICTIM, env=env, n_steps=64, batch_size=64, n_epochs=1, seed=0)
        guard = ForgettingGuard(GuardSpec(STATIC_ID, kwargs, episodes=1, every=1, tolerance=0.99), COMMITTED_VICTIM)
        model.learn(128, callback=guard if guarded else None)
        trained.append(model.policy.state_dict())
        if guarded:
            assert len(guard.checks) == 3 and guard.record()["rollbacks"] == 0  # the start, two rollouts
        env.close()
    assert all(torch.equal(v, trained[1][k]) for k, v in trained[0].items())
    assert not all(torch.equal(v, w) for v, w in zip(trained[0].values(), load_model(COMMITTED_VICTIM).policy
                                                     .state_dict().values(), strict=True))  # it did train


def test_a_resumed_guard_keeps_the_checks_made_before_the_kill(tmp_path):
    from toolkit.adversarial.guard import ForgettingGuard, GuardSpec
    from toolkit.experiments.adversarial_parking import STATIC_ID, AdversarialParkingRun
    from toolkit.training.trainer import load_model

    model = load_model(COMMITTED_VICTIM)
    spec = GuardSpec(STATIC_ID, AdversarialParkingRun(victim=COMMITTED_VICTIM).static_kwargs("on"), episodes=2,
                     every=1)
    log = tmp_path / "guard.json"
    first = ForgettingGuard(spec, COMMITTED_VICTIM, log)
    first.init_callback(model)
    first.on_training_start({}, {})
    assert first.check()
    assert len(json.loads(log.read_text())["checks"]) == 2  # on disk as made: a kill now loses none
    resumed = ForgettingGuard(spec, COMMITTED_VICTIM, log, resume=True)
    resumed.init_callback(model)
    resumed.on_training_start({}, {})
    record = json.loads(log.read_text())
    assert len(record["checks"]) == 3 and record["starts"] == 2 and record["checks"][:2] == first.checks
    fresh = ForgettingGuard(spec, COMMITTED_VICTIM, log)  # a new phase (no --resume) starts its own record
    assert fresh.checks == []


def _static_episodes(rates: dict[str, list[float]], n: int = 100) -> pd.DataFrame:
    """Re-trained victims' static-ODD episodes: ``rates[reward][k]`` is seed k's success rate (plus V0's)."""
    rows = []
    for reward, per_seed in rates.items():
        for seed, rate in enumerate(per_seed):
            for column in ("Pre-trained", "Re-trained"):
                for i in range(n):
                    rows.append({"reward": reward, "omega": 1.0, "column": column, "run": f"{reward}-seed{seed}",
                                 "training_seed": seed, "assist": "on", "seed": 1_000_000 + i, "pair_id": "x",
                                 "success": i < round(rate * n)})
    return pd.DataFrame(rows)


def test_table_5_2s_claim_is_tested_over_the_phase_2_seeds():
    from toolkit.evaluation.thesis import TABLE_5_2
    from toolkit.experiments.raft_report import claims_table, label_rows

    def claims(rates):
        return claims_table(label_rows(_static_episodes(rates))[TABLE_5_2.number])

    def verdict(rates):
        table = claims(rates)
        return None if table is None else table.strip().splitlines()[-1].split(" | ")[7]

    assert verdict({"raft": [0.98, 0.97, 0.99], "baseline": [0.90, 0.91, 0.89]}) == "holds"
    assert verdict({"raft": [0.90, 0.91, 0.89], "baseline": [0.98, 0.97, 0.99]}) == "reversed"
    assert verdict({"raft": [0.95, 0.90, 0.99], "baseline": [0.94, 0.93, 0.92]}) == "same direction, not significant"
    assert verdict({"raft": [0.98], "baseline": [0.90]}) == "inconclusive: fewer than 2 values a side"
    assert verdict({"raft": [0.98, 0.97]}) is None  # no victim re-trained against -R_V: nothing to compare
    table = claims({"raft": [0.98, 0.97, 0.99], "baseline": [0.90, 0.91, 0.89]})
    assert "| 98.00 (3) | 90.00 (3) | +8.00 [+6.26, ∞) |" in table and "| 97.15 vs 93.36 |" in table
