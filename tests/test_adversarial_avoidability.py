"""Avoidability of the victim's collisions (issue 32, FREA's idea by rewinding the scene) and the figures of an
adversarial episode: scripted crashes that a lane change escapes or nothing escapes, SUMO's blind first step
after a restore, the check leaving the episode untouched, and the written PNG and GIF."""

import math

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pandas as pd
import pytest
from gymnasium.utils.env_checker import data_equivalence
from stable_baselines3 import PPO

from toolkit.experiments.common import EVAL_BASE_SEED
from toolkit.highway import ADVERSARIAL_ENV_ID, LowLevelAction, Maneuver
from toolkit.highway.adversarial import VICTIM, AdversarialHighwayEnv
from toolkit.highway.adversarial.avoidability import (
    AVOIDED,
    COLLIDED,
    ROW_COLUMNS,
    avoidability,
    avoidable_share,
    play_checked_episode,
)
from toolkit.highway.adversarial.figures import episode_figures, play_recorded, space_time_diagram

A = "adversary_0"
STRAIGHT_S = 100.0  # loop coordinate on the lower straight (tests/test_highway_env.py)
VICTIM_MODEL = "results/highway/rightmost_assist/standard-maneuver/seed0/model.zip"  # a committed victim
RIGHTMOST_ASSIST = {"ego": {"lane_change_assist": "rightmost"}}  # the rightmost-assist preset
# Overtake under "cruise" control holds max speed whatever is ahead: V in the leftmost lane, with no lane to pass
# on, rear-ends a slow leader. The NPVs' keep-right urge is off so that the slow leader stays in V's lane.
CRUISING = {"end_on_overtake": False,
            "base": {"ego": {"overtake_control": "cruise", "lane_change_assist": "rightmost"},
                     "traffic": {"npv_keep_right": 0.0}}}
OVERTAKING = {VICTIM: lambda obs: Maneuver.OVERTAKE, A: lambda obs: LowLevelAction.IDLE}
FAR_ADVERSARY = {"offset": -80.0, "lane": 0, "speed": 20.0}  # behind V, two lanes off: out of the way


@pytest.fixture
def make_scene():
    """Scenes closed after the test (libsumo: one live simulation per process)."""
    scenes = []

    def make(config=CRUISING, **kwargs):
        scene = AdversarialHighwayEnv(config, **kwargs)
        scenes.append(scene)
        return scene

    yield make
    for scene in scenes:
        scene.close()


@pytest.fixture(scope="module")
def adversary_model(tmp_path_factory):
    """An untrained PPO of the adversary's spaces, saved to a file."""
    path = tmp_path_factory.mktemp("adversary") / "adversary.zip"
    view = gym.make(ADVERSARIAL_ENV_ID, learner=A, frozen={VICTIM: VICTIM_MODEL})
    try:
        PPO("MlpPolicy", view, seed=0, device="cpu", n_steps=64, batch_size=64).save(path)
    finally:
        view.close()
    return path


def slow_leader(gap, speed=5.0, ego_lane=2, ego_speed=36.0, adversary=FAR_ADVERSARY):
    """V at ``ego_speed`` with one slow NPV ``gap`` m ahead (front to front) in its lane."""
    return {"ego_s": STRAIGHT_S, "ego_lane": ego_lane, "ego_speed": ego_speed,
            "npvs": [{"offset": float(gap), "lane": ego_lane, "speed": speed}], "adversaries": [adversary]}


def test_a_crash_that_only_a_lane_change_escapes_is_avoidable(make_scene):
    # V closes at 31 m/s on an NPV 155 m ahead and hits it at 5.2 s; from t = 2 s (3.2 s before) braking in lane
    # (keep lane's ACC at 3.5 m/s²) is too late, while rightmost's change to the free middle lane escapes
    scene = make_scene()
    for after in (0, 2):
        check = play_checked_episode(scene, OVERTAKING, 0, slow_leader(160), after=after).collision
        assert (check.decision, check.time, check.rewind_time) == (6, pytest.approx(5.2), 2.0)
        assert (check.partner, check.partner_id) == ("npv", "npv0")
        assert check.outcomes == {"keep_lane": COLLIDED, "overtake": COLLIDED, "rightmost": AVOIDED}
        assert check.avoided_by == ("rightmost",) and check.avoidable and check.reproduced
        row = check.row()
        assert set(ROW_COLUMNS) <= set(row) and row["outcome_rightmost"] == AVOIDED and row["avoidable"]


def test_braking_that_only_postpones_the_crash_avoids_it_only_within_the_collisions_decision(make_scene):
    # 20 m farther, keep lane's braking gets V through the crash's decision (5.8 s, decision 6) and hits the NPV
    # during the next one: avoided under the rule (after=0), not when V must survive 2 more decisions
    scene = make_scene()
    outcomes = {after: play_checked_episode(scene, OVERTAKING, 0, slow_leader(180), after=after).collision.outcomes
                for after in (0, 2)}
    assert outcomes[0] == {"keep_lane": AVOIDED, "overtake": COLLIDED, "rightmost": AVOIDED}
    assert outcomes[2] == {"keep_lane": COLLIDED, "overtake": COLLIDED, "rightmost": AVOIDED}


@pytest.mark.parametrize("case", ["npv_too_close", "adversary_cuts_in"])
def test_a_crash_no_maneuver_escapes_is_unavoidable(make_scene, case):
    # npv_too_close: V at 30 m/s 3 m behind an NPV at 10 m/s: it needs 57 m to match speeds at 3.5 m/s², and a
    # lane change takes 3 s. adversary_cuts_in: A, 1 m ahead in the next lane at 28 m/s, steers into V's lane
    # at once; V at 32 m/s hits it 1.4 s in, whichever maneuver it holds. Both come before 3 s: the check
    # starts at t = 0, the episode's start.
    scene = make_scene()
    if case == "npv_too_close":
        options, partner = slow_leader(8, speed=10.0, ego_lane=0, ego_speed=30.0), ("npv", "npv0")
        policies = OVERTAKING
    else:
        options = {"ego_s": STRAIGHT_S, "ego_lane": 0, "ego_speed": 32.0, "npvs": [],
                   "adversaries": [{"offset": 6.0, "lane": 1, "speed": 28.0}]}
        partner = ("adversary", A)
        policies = {VICTIM: lambda obs: Maneuver.KEEP_LANE, A: lambda obs: LowLevelAction.LANE_RIGHT}
    check = play_checked_episode(scene, policies, 0, options).collision
    assert check.rewind_time == 0.0 and check.time < 3.0 and (check.partner, check.partner_id) == partner
    assert set(check.outcomes.values()) == {COLLIDED} and not check.avoidable and check.avoided_by == ()
    assert check.reproduced and check.snapshot_kind == "replay"


def test_sumo_load_state_misses_a_collision_in_its_first_step_and_the_check_does_not(make_scene):
    # V hits the NPV at 4.2 s, in the first 0.2 s step after decision 4. Restoring decision 4 with loadState and
    # stepping, SUMO sees no collision (the cars drive through each other): why the check restores decision 3
    # and re-steps the recorded decision 4 first. If this first assertion fails, SUMO fixed it.
    scene = make_scene()
    scene.reset(seed=0, options=slow_leader(109, speed=10.0))
    tokens = []
    while scene.agents:
        tokens.append(scene.snapshot())
        *_, infos = scene.step({VICTIM: Maneuver.OVERTAKE, A: LowLevelAction.IDLE})
    assert infos[VICTIM]["collision"] and infos[VICTIM]["time"] == pytest.approx(4.2)
    assert tokens[4].kind == "sumo"
    scene.restore(tokens[4])
    *_, infos = scene.step({VICTIM: Maneuver.OVERTAKE, A: LowLevelAction.IDLE})
    assert not infos[VICTIM]["collision"]  # SUMO 1.28's blind step
    check = play_checked_episode(scene, OVERTAKING, 0, slow_leader(109, speed=10.0), horizon=0).collision
    assert check.rewind_time == 4.0 and check.reproduced and check.outcomes["overtake"] == COLLIDED


def test_the_check_leaves_the_recorded_episode_and_the_scene_as_without_it(make_scene):
    # a scripted crash, then two seeded episodes of random traffic (cruising V crashes in each, so each is checked):
    # with and without the check the recorded steps, the scene's final state and the next episodes are identical
    scene = make_scene()
    runs = {}
    for check in (False, True):
        episodes = []
        for seed, options in ((0, slow_leader(160)), (3, None), (4, None)):
            episode = play_checked_episode(scene, OVERTAKING, seed, options, check=check)
            traffic = scene.traffic
            episodes.append((episode.steps, scene.time, scene.decisions, scene.agents,
                             (traffic.ids, traffic.s, traffic.d, traffic.vx, traffic.lane)))
            assert (episode.collision is not None) == (check and episode.steps[-1][2][VICTIM]["collision"])
        runs[check] = episodes
    assert data_equivalence(runs[True], runs[False], exact=True)
    assert [e[0][-1][2][VICTIM]["collision"] for e in runs[True]] == [True, True, True]


def test_avoidability_over_episodes_plays_the_evaluation_seeds_with_the_committed_victim(adversary_model):
    # two evaluation episodes (20 s) of the committed victim against a fresh adversary, one row per V collision:
    # on evaluation seed 1000007 this victim runs into an NPV at 8.4 s, on 1000008 it drives the 20 s
    config = {"base": {**RIGHTMOST_ASSIST, "episode_duration": 20.0}}
    frame = avoidability(VICTIM_MODEL, adversary_model, episodes=2, base_seed=EVAL_BASE_SEED + 7, config=config)
    assert frame.attrs["episodes"] == 2 and set(ROW_COLUMNS) <= set(frame.columns)
    assert frame["seed"].tolist() == [EVAL_BASE_SEED + 7] and frame["partner"].tolist() == ["npv"]
    assert frame["reproduced"].all() and frame["rewind_time"].tolist() == [5.0]
    assert {f"outcome_{m.name.lower()}" for m in Maneuver} <= set(frame.columns)
    assert avoidable_share(frame) == float(frame["avoidable"].iloc[0])


def test_avoidable_share_counts_collisions_not_episodes():
    frame = pd.DataFrame({"avoidable": [True, False, False, True]})
    assert avoidable_share(frame) == 0.5
    assert math.isnan(avoidable_share(pd.DataFrame(columns=ROW_COLUMNS)))


def test_the_track_holds_every_vehicle_per_decision_and_marks_the_collision(make_scene):
    scene = make_scene()
    track, frames = play_recorded(scene, OVERTAKING, 0, slow_leader(160))
    assert frames == []  # no render mode, no frames
    assert sorted(track["decision"].unique()) == list(range(7))  # the start and 6 decisions
    assert (track.groupby("decision")["vehicle"].count() == 3).all()  # V, A and the NPV at every decision
    last = track[track["decision"] == 6].set_index("vehicle")
    assert last["collision"].to_dict() == {A: False, "ego": True, "npv0": True}
    victim = track[track["role"] == "victim"]
    assert victim["x"].iloc[0] == 0.0 and np.all(np.diff(victim["x"]) > 0) and (victim["ahead"] == 0).all()
    npv = track[track["vehicle"] == "npv0"]
    assert npv["x"].iloc[0] == pytest.approx(160.0) and npv["ahead"].iloc[-1] < 5.0  # V reached its back


def test_episode_figures_write_the_space_time_diagram_and_a_gif_frame_per_decision(tmp_path, adversary_model):
    config = {"base": {**RIGHTMOST_ASSIST, "episode_duration": 8.0}}
    figures = episode_figures(VICTIM_MODEL, adversary_model, tmp_path, seed=EVAL_BASE_SEED, config=config)
    assert figures.diagram.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figures.diagram.stat().st_size > 10_000
    gif = iio.imread(figures.gif, index=None)
    assert figures.decisions == 8 and figures.frames == gif.shape[0] == figures.decisions + 1
    assert gif.ndim == 4 and gif.shape[-1] == 3
    track = figures.track
    for role in ("victim", "adversary"):
        rows = track[track["role"] == role]
        assert rows["decision"].tolist() == list(range(9)) and rows["x"].notna().all()
    assert (track["role"] == "npv").sum() >= 9 * 10  # §5.1: 10 to 15 NPVs
    relative = space_time_diagram(track, tmp_path / "relative.png", lanes=3, margin=100.0, position="ahead")
    assert relative.stat().st_size > 10_000
