"""The SUMO highway env: API conventions, observation, executor behaviours, collisions, determinism."""

import gymnasium as gym
import libsumo
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import SubprocVecEnv

from toolkit.errors import ToolkitError
from toolkit.highway import ENV_ID, HighwayConfig, LowLevelAction, Maneuver
from toolkit.highway.env import LANE_WIDTH, HighwayEnv
from toolkit.highway.render import save_video
from toolkit.highway.simulation import EGO_ID

STRAIGHT_S = 100.0  # loop coordinate on the lower straight (s in [-400, 400] m runs along +x at y = -400)


def run(env, action, decisions, **reset_kwargs):
    env.reset(**reset_kwargs)
    return run_on(env, action, decisions)


def run_on(env, action, decisions):
    """Step an already reset env with one action; the infos up to the end of the episode."""
    infos = []
    for _ in range(decisions):
        _, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    return infos


def test_gymnasium_and_sb3_checkers_pass(make_highway):
    env = make_highway()
    gym_check_env(env.unwrapped, skip_render_check=True)
    env.close()
    env = HighwayEnv()
    try:
        sb3_check_env(env, warn=True)
    finally:
        env.close()


def test_defaults_are_the_thesis_settings(make_highway):
    env = make_highway().unwrapped
    cfg = env.config
    assert (cfg.lanes, cfg.ego.max_speed, cfg.traffic.npv_count) == (3, 36.0, (10, 10))  # §3.1.1, Table 3.2
    assert (cfg.step_length, cfg.decision_period, cfg.episode_duration, cfg.max_decisions) == (0.2, 1.0, 60.0, 60)
    assert env.observation_space.shape == (7, 5)
    assert env.action_space.n == 3
    _, info = env.reset(seed=3)
    assert info["npv_count"] == 10


def test_observation_matches_sumo_states_across_the_seam(make_highway):
    env = make_highway().unwrapped
    length = 0.0
    env.reset(seed=0)
    length = env.sim.geometry.length
    # ego 10 m before the lap seam; one NPV 30 m ahead (past the seam), one 20 m behind in the next lane
    npvs = [{"offset": 30.0, "lane": 1, "speed": 25.0}, {"offset": -20.0, "lane": 2, "speed": 30.0}]
    obs, _ = env.reset(seed=0, options={"ego_s": length - 10.0, "ego_lane": 1, "ego_speed": 25.0, "npvs": npvs})
    ego_xy = np.array(libsumo.vehicle.getPosition(EGO_ID))
    rows = obs[1:3]
    assert rows[:, 0].tolist() == [1.0, 1.0]
    assert np.all(obs[3:] == 0.0)  # zero rows when fewer vehicles are seen
    for row in rows:
        # the seam lies on a straight along +x, so road-frame offsets equal world offsets there
        match = [
            v for v in ("npv0", "npv1")
            if abs((libsumo.vehicle.getPosition(v)[0] - ego_xy[0]) / 100 - row[1]) < 5e-3
        ]
        assert len(match) == 1, row
        v = match[0]
        world = np.array(libsumo.vehicle.getPosition(v)) - ego_xy
        # SUMO scales lane positions to the edge length, so inner lanes read up to ~1% short
        assert row[1] == pytest.approx(world[0] / 100, rel=1e-2)
        assert row[2] == pytest.approx(world[1] / 100, abs=1e-3)  # heading +x, so left is +y
        assert row[3] == pytest.approx(
            (libsumo.vehicle.getSpeed(v) - libsumo.vehicle.getSpeed(EGO_ID)) / 20, abs=1e-4
        )
    assert rows[0, 1] == pytest.approx(-0.20, abs=2e-3)  # nearest first: 20 m behind,
    assert rows[1, 1] == pytest.approx(0.30, abs=2e-3)  # then 30 m ahead, across the seam
    assert obs[0, 2] == pytest.approx(LANE_WIDTH / 100, abs=1e-4)  # ego row is absolute: lane 1 centre


def test_keep_lane_behind_slower_leader_holds_a_safe_gap(make_highway):
    env = make_highway().unwrapped
    npvs = [{"offset": 60.0, "lane": 0, "speed": 15.0}]
    env.reset(seed=1, options={"ego_s": STRAIGHT_S, "ego_lane": 0, "ego_speed": 30.0, "npvs": npvs})
    libsumo.vehicle.setLaneChangeMode("npv0", 0)  # the leader would otherwise move left to go faster
    gaps = []
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(Maneuver.KEEP_LANE)
        leader, gap = libsumo.vehicle.getLeader(EGO_ID, 200.0)
        assert not info["collision"]
        gaps.append(gap + libsumo.vehicle.getMinGap(EGO_ID))
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert leader == "npv0"
    assert min(gaps) > 5.0
    speed = info["speed"]
    assert speed == pytest.approx(15.0, abs=0.5)  # settles at the leader's speed...
    assert gaps[-1] == pytest.approx(5.0 + 1.5 * speed, abs=2.0)  # ...at the 1.5 s time headway


def test_overtake_changes_to_the_left_lane(make_highway):
    env = make_highway().unwrapped
    npvs = [{"offset": 70.0, "lane": 0, "speed": 18.0}]
    infos = run(env, Maneuver.OVERTAKE, 8, seed=2,
                options={"ego_s": STRAIGHT_S, "ego_lane": 0, "ego_speed": 30.0, "npvs": npvs})
    assert sum(i["lane_changes_left"] for i in infos) == 1
    assert infos[-1]["lane_index"] == 1
    assert not any(i["collision"] for i in infos)
    assert libsumo.vehicle.getLateralLanePosition(EGO_ID) == pytest.approx(0.0, abs=0.05)  # change completed


def test_overtake_without_leader_is_cruise_control(make_highway):
    env = make_highway().unwrapped
    infos = run(env, Maneuver.OVERTAKE, 15, seed=2, options={"ego_lane": 0, "ego_speed": 25.0, "npvs": []})
    assert all(i["lane_index"] == 0 for i in infos)
    assert infos[-1]["speed"] > 35.0


def test_rightmost_reaches_lane_zero_one_change_at_a_time(make_highway):
    env = make_highway().unwrapped
    infos = run(env, Maneuver.RIGHTMOST, 15, seed=3, options={"ego_lane": 2, "ego_speed": 30.0, "npvs": []})
    lanes = [i["lane_index"] for i in infos]
    assert lanes[-1] == 0
    assert sum(i["lane_changes_right"] for i in infos) == 2
    first, second = lanes.index(1), lanes.index(0)
    # each change takes 3 s and the next starts 1 s after the previous ends
    assert second - first >= 4


def test_low_level_faster_into_a_leader_collides_and_terminates(make_highway):
    env = make_highway(actions="low-level").unwrapped
    assert env.action_space.n == 5
    npvs = [{"offset": 40.0, "lane": 1, "speed": 12.0}]
    infos = run(env, LowLevelAction.FASTER, 20, seed=4,
                options={"ego_s": STRAIGHT_S, "ego_lane": 1, "ego_speed": 32.0, "npvs": npvs})
    last = infos[-1]
    assert last["collision"] and last["collided_with"] == "npv0"
    assert last["reward_components"]["collision"] == -1.0
    assert len(infos) < 20  # terminated early


def test_low_level_lane_change_into_a_neighbour_is_a_side_collision(make_highway):
    env = make_highway(actions="low-level").unwrapped
    npvs = [{"offset": 0.0, "lane": 1, "speed": 25.0}]  # alongside, one lane to the left
    infos = run(env, LowLevelAction.LANE_LEFT, 6, seed=5,
                options={"ego_s": STRAIGHT_S, "ego_lane": 0, "ego_speed": 25.0, "npvs": npvs})
    assert infos[-1]["collision"] and infos[-1]["collided_with"] == "npv0"


@pytest.mark.parametrize("control, collides", [("cruise", True), ("acc", False), (None, False)])
def test_overtake_in_the_leftmost_lane_follows_the_leader_unless_cruise_is_chosen(control, collides):
    # with no lane to the left, "cruise" holds max speed into the slow leader; ACC (every style's) follows it
    env = HighwayEnv(config={"style": "aggressive", "ego": {"overtake_control": control, "overtake_sides": "left"}})
    npvs = [{"offset": 60.0, "lane": 2, "speed": 15.0}]
    try:
        infos = run(env, Maneuver.OVERTAKE, 20, seed=9,
                    options={"ego_s": STRAIGHT_S, "ego_lane": 2, "ego_speed": 30.0, "npvs": npvs})
        assert infos[-1]["collision"] is collides
        assert all(i["lane_index"] == 2 for i in infos)
    finally:
        env.close()


@pytest.mark.parametrize("style, sides, right_lane_leader, lanes", [
    ("aggressive", "left", None, [2, 2, 2, 2, 2]),
    ("aggressive", "both", None, [2, 1, 1, 1, 1]),  # undertakes: the right lane is free
    ("aggressive", "both", 30.0, [2, 2, 2, 2, 2]),  # the right lane's leader is nearer than this lane's
    ("aggressive", None, None, [2, 1, 1, 1, 1]),  # the styles' executors (STYLE_EXECUTORS)
    ("standard", None, None, [2, 2, 2, 2, 2]),
])
def test_overtake_on_both_sides_passes_on_the_right_only_into_a_freer_lane(style, sides, right_lane_leader, lanes):
    env = HighwayEnv(config={"style": style, "ego": {"overtake_sides": sides}})
    npvs = [{"offset": 60.0, "lane": 2, "speed": 15.0}]
    if right_lane_leader is not None:
        npvs.append({"offset": right_lane_leader, "lane": 1, "speed": 15.0})
    try:
        infos = run(env, Maneuver.OVERTAKE, 5, seed=9,
                    options={"ego_s": STRAIGHT_S, "ego_lane": 2, "ego_speed": 30.0, "npvs": npvs})
        assert [i["lane_index"] for i in infos] == lanes
        assert not any(i["collision"] for i in infos)
    finally:
        env.close()


def overtake_starts_a_change(ego_speed: float, neighbour: dict, config: dict | None = None) -> bool:
    """Behind a slow leader in lane 0, with ``neighbour`` (npv1) in lane 1 holding its lane: does one overtake
    decision start the change to lane 1?"""
    env = HighwayEnv(config=config)
    npvs = [{"offset": 60.0, "lane": 0, "speed": 15.0}, {**neighbour, "lane": 1}]
    try:
        env.reset(seed=8, options={"ego_s": STRAIGHT_S, "ego_lane": 0, "ego_speed": ego_speed, "npvs": npvs})
        libsumo.vehicle.setLaneChangeMode("npv1", 0)
        env.step(Maneuver.OVERTAKE)
        return env.executor.lane_change_target == 1
    finally:
        env.close()


@pytest.mark.parametrize("follower_speed, follower_safety, starts_change", [
    (20.0, True, True), (27.0, True, False),
    (27.0, False, True),  # the selfish assist guards only the ego's own front
])
def test_lane_change_assist_refuses_a_fast_follower_that_could_not_brake_in_time(
        follower_speed, follower_safety, starts_change):
    # a 7 m bumper gap to the follower in the target lane: closing at 7 m/s needs 7²/(2·4) = 6.1 m + 5 m
    config = {"ego": {"lane_change_follower_safety": follower_safety}}
    assert overtake_starts_a_change(20.0, {"offset": -12.0, "speed": follower_speed}, config) is starts_change


@pytest.mark.parametrize("emergency_decel, collides", [(9.0, False), (4.5, True)])
def test_selfish_cut_in_is_hit_by_a_follower_that_cannot_brake_hard_enough(emergency_decel, collides):
    # a 7 m bumper gap to a 30 m/s follower, the ego at 20 m/s: 10²/(2·7) ≈ 7 m/s² avoids it, 4.5 does not
    env = HighwayEnv(config={
        "style": "aggressive",
        "traffic": {"npv_emergency_decel": emergency_decel, "lane_speeds": [23.0, 32.0, 36.0]},
        "ego": {"lane_change_safe_decel": 4.0, "lane_change_follower_safety": False},
    })
    npvs = [{"offset": 60.0, "lane": 0, "speed": 15.0}, {"offset": -12.0, "lane": 1, "speed": 30.0}]
    try:
        env.reset(seed=8, options={"ego_s": STRAIGHT_S, "ego_lane": 0, "ego_speed": 20.0, "npvs": npvs})
        libsumo.vehicle.setLaneChangeMode("npv1", 0)
        assert libsumo.vehicletype.getEmergencyDecel("npv") == emergency_decel
        infos = run_on(env, Maneuver.OVERTAKE, 6)
        assert infos[-1]["collision"] is collides
        if collides:
            assert infos[-1]["collided_with"] == "npv1"
    finally:
        env.close()


def test_maneuver_overtake_waits_for_a_free_left_lane(make_highway):
    env = make_highway().unwrapped
    npvs = [{"offset": 60.0, "lane": 0, "speed": 15.0}, {"offset": 0.0, "lane": 1, "speed": 20.0}]
    infos = run(env, Maneuver.OVERTAKE, 1, seed=5,
                options={"ego_s": STRAIGHT_S, "ego_lane": 0, "ego_speed": 20.0, "npvs": npvs})
    assert infos[0]["lane_changes_left"] == 0 and not infos[0]["collision"]


@pytest.mark.parametrize(
    "maneuver, assist, collides",
    [
        (Maneuver.OVERTAKE, None, False),
        (Maneuver.OVERTAKE, False, True),
        (Maneuver.OVERTAKE, "rightmost", True),
        (Maneuver.RIGHTMOST, "rightmost", False),
        (Maneuver.RIGHTMOST, False, True),
    ],
)
def test_without_the_assist_a_lane_change_goes_into_a_car_alongside(maneuver, assist, collides):
    # the thesis's BE issues highway-env's unchecked "lane left" / "lane right": the change starts into the
    # neighbour abreast; a slow leader (npv0) holds the ego back beside npv1 in the target lane
    left = maneuver == Maneuver.OVERTAKE
    ego_lane, target = (0, 1) if left else (1, 0)
    env = HighwayEnv(config={"ego": {"lane_change_assist": assist}})
    npvs = [{"offset": 40.0, "lane": ego_lane, "speed": 15.0}, {"offset": 0.0, "lane": target, "speed": 20.0}]
    try:
        env.reset(seed=5, options={"ego_s": STRAIGHT_S, "ego_lane": ego_lane, "ego_speed": 20.0, "npvs": npvs})
        libsumo.vehicle.setLaneChangeMode("npv1", 0)
        infos = run_on(env, maneuver, 4)
        assert infos[-1]["collision"] is collides
        if collides:
            assert infos[-1]["collided_with"] == "npv1" and len(infos) < 4
        else:
            assert sum(i["lane_changes_left" if left else "lane_changes_right"] for i in infos) == 0
    finally:
        env.close()


def test_reward_components_and_weights(make_highway):
    env = make_highway(style="aggressive").unwrapped
    env.reset(seed=6, options={"ego_lane": 0, "ego_speed": 36.0, "npvs": []})
    _, reward, _, _, info = env.step(Maneuver.KEEP_LANE)
    c = info["reward_components"]
    assert c["right_lane"] == pytest.approx(0.1)  # rightmost lane: maximum
    assert c["high_speed"] == pytest.approx(0.1, abs=1e-3)  # 36 m/s: top of the 30–36 range
    assert reward == pytest.approx(0.8 * c["high_speed"])  # aggressive: 0 / 0.8 / 0 (Table 3.3)
    env.reset(seed=6, options={"ego_lane": 2, "ego_speed": 33.0, "npvs": []})
    _, _, _, _, info = env.step(Maneuver.KEEP_LANE)
    assert info["reward_components"]["right_lane"] == 0.0  # leftmost lane: 0


def test_same_seed_same_trajectory_other_seed_differs(make_highway):
    env = make_highway().unwrapped
    actions = np.random.default_rng(0).integers(3, size=60)

    def trajectory(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in actions:
            obs, _, terminated, truncated, _ = env.step(int(a))
            out.append(obs)
            if terminated or truncated:
                break
        return np.array(out)

    a, c, b = trajectory(11), trajectory(12), trajectory(11)  # another episode in between changes nothing
    assert a.shape == b.shape and np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_second_env_in_one_process_is_refused(make_highway):
    env = make_highway()
    env.reset(seed=0)
    other = HighwayEnv()
    with pytest.raises(RuntimeError, match="SubprocVecEnv"):
        other.reset(seed=0)


def test_subproc_vec_env_steps_independently():
    venv = SubprocVecEnv([lambda: gym.make(ENV_ID) for _ in range(2)], start_method="fork")
    try:
        venv.seed(100)
        obs = venv.reset()
        assert obs.shape == (2, 7, 5)
        assert not np.array_equal(obs[0], obs[1])
        for _ in range(5):
            obs, _, _, infos = venv.step(np.array([Maneuver.KEEP_LANE, Maneuver.RIGHTMOST]))
        assert infos[0]["maneuver_name"] == "keep_lane" and infos[1]["maneuver_name"] == "rightmost"
        assert infos[0]["time"] == pytest.approx(5.0) and infos[1]["time"] == pytest.approx(5.0)
    finally:
        venv.close()


def test_render_gives_an_rgb_image_and_an_episode_gif(make_highway, tmp_path):
    env = make_highway(render_mode="rgb_array")
    env.reset(seed=0)
    frames = []
    for _ in range(3):
        env.step(Maneuver.KEEP_LANE)
        frames.append(env.render())
    frame = frames[0]
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 5  # not blank
    assert not np.array_equal(frames[0], frames[-1])  # the scene moves
    gif = tmp_path / "episode.gif"
    save_video(frames, str(gif))
    assert gif.stat().st_size > 1000


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"style": "reckless"}, "unknown style"),
        ({"actions": "continuous"}, "unknown action space"),
        ({"config": {"lanes": 3, "no_such_key": 1}}, "unknown config key"),
        ({"config": {"episode_duration": -5}}, "must be positive"),
        ({"config": {"ego": {"lane_change_safe_decel": -1}}}, "lane_change_safe_decel must be >= 0"),
        ({"config": {"traffic": {"npv_emergency_decel": 0}}}, "npv_emergency_decel must be positive"),
        ({"config": {"traffic": {"npv_keep_right": -1}}}, "npv_keep_right must be >= 0"),
        ({"config": {"traffic": {"placement": "grid"}}}, "traffic.placement must be 'window' or 'column'"),
        ({"config": {"traffic": {"placement": "column", "column_gap": 5}}}, "column_gap must be >= 10 m"),
        ({"config": {"ego": {"overtake_sides": "right"}}}, "overtake_sides must be 'left' or 'both'"),
        ({"config": {"ego": {"lane_change_assist": "off"}}}, "lane_change_assist must be true, false or \"rightmost\""),
    ],
)
def test_bad_config_is_refused_with_a_clear_message(kwargs, message):
    with pytest.raises(ToolkitError, match=message):
        HighwayEnv(**kwargs)


def test_config_from_dict_builds_nested_values():
    cfg = HighwayConfig.from_dict({"style": "comfort", "traffic": {"npv_count": [5, 6]}})
    assert cfg.reward_weights.collision == 30.0 and cfg.traffic.npv_count == (5, 6)


@pytest.mark.parametrize("config, starts_change", [
    ({"ego": {"lane_change_safe_decel": 0.0}}, True),
    ({"ego": {"lane_change_safe_decel": 4.0}}, False),
    ({"style": "comfort"}, False),  # the styles' executors (STYLE_EXECUTORS): b_safe = 4 m/s²
    ({"style": "standard"}, False),
    ({"style": "aggressive"}, True),  # blind-spot check only
    ({"style": "aggressive", "ego": {"lane_change_safe_decel": 4.0}}, False),  # an explicit setting wins
])
def test_mobil_safety_refuses_a_gap_the_ego_could_not_brake_for(config, starts_change):
    # a slow car 30 m ahead in the target lane: following it from 30 m/s needs 15²/(2·4) = 28 m + 5 m
    assert overtake_starts_a_change(30.0, {"offset": 30.0, "speed": 15.0}, config) is starts_change
