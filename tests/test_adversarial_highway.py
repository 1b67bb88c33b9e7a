"""The two-agent adversarial highway (§5.1) and its single-agent views: observation, reward rules, termination,
metrics, rewinding, the PettingZoo and gymnasium API checks, and frozen models staying frozen."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env, data_equivalence
from pettingzoo.test import parallel_api_test, parallel_seed_test
from stable_baselines3 import PPO

from toolkit.adversarial import FrozenOthersEnv, SubprocParallelEnv
from toolkit.errors import ToolkitError
from toolkit.evaluation import HighwayEpisodeMetrics
from toolkit.highway import ADVERSARIAL_ENV_ID, STYLES, LowLevelAction, Maneuver
from toolkit.highway.adversarial import (
    ADVERSARY_REWARD_COMPONENTS,
    VICTIM,
    AdversarialHighwayConfig,
    AdversarialHighwayEnv,
)
from toolkit.highway.adversarial.placement import place_adversaries
from toolkit.highway.env import HighwayEnv
from toolkit.highway.traffic import draw_traffic
from toolkit.spaces import EpisodeOverError
from toolkit.training.trainer import load_model

A = "adversary_0"
STRAIGHT_S = 100.0  # loop coordinate on the lower straight (tests/test_highway_env.py)
VICTIM_MODEL = "results/highway/rightmost_assist/standard-maneuver/seed0/model.zip"  # a committed victim
NO_OVERTAKE_END = {"end_on_overtake": False}


@pytest.fixture
def make_scene():
    """Scenes closed after the test (libsumo: one live simulation per process)."""
    scenes = []

    def make(config=None, **kwargs):
        scene = AdversarialHighwayEnv(config, **kwargs)
        scenes.append(scene)
        return scene

    yield make
    for scene in scenes:
        scene.close()


def scenario(ego_lane, ego_speed, adversary, npvs=(), ego_s=STRAIGHT_S):
    return {"ego_s": ego_s, "ego_lane": ego_lane, "ego_speed": ego_speed, "npvs": list(npvs),
            "adversaries": [adversary]}


def play(scene, actions, decisions):
    """Step with ``actions(t)`` until the episode ends; each step's (observations, rewards, terminations, infos)."""
    steps = []
    for t in range(decisions):
        if not scene.agents:
            break
        obs, rewards, terminations, _, infos = scene.step(actions(t))
        steps.append((obs, rewards, terminations, infos))
    return steps


def test_adversary_observation_holds_the_victims_last_observation_and_action(make_scene):
    scene = make_scene(NO_OVERTAKE_END)
    obs, _ = scene.reset(seed=0, options=scenario(0, 25.0, {"offset": 30.0, "lane": 1, "speed": 25.0}))
    observer = scene.adversary_observers[A]
    assert scene.observation_space(A).shape == (7 * 5 + 7 * 5 + 3,)
    own, victim_obs, one_hot = observer.split(obs[A])
    assert np.array_equal(victim_obs, obs[VICTIM]) and not one_hot.any()  # no action before the first decision
    # A's own rows are centred on A: V 30 m behind one lane to the right; V sees A mirrored
    assert own[1, 0] == 1.0 and own[1, 1] == pytest.approx(-0.30, abs=0.01) and own[1, 2] < 0
    assert obs[VICTIM][1, 1] == pytest.approx(-own[1, 1], abs=1e-6) and obs[VICTIM][1, 2] == -own[1, 2]
    for action in (Maneuver.OVERTAKE, Maneuver.RIGHTMOST):
        obs, *_ = scene.step({VICTIM: action, A: LowLevelAction.IDLE})
        own, victim_obs, one_hot = observer.split(obs[A])
        assert np.array_equal(victim_obs, obs[VICTIM])
        assert one_hot.tolist() == [float(i == action) for i in range(3)]


@pytest.mark.parametrize("style", ["standard", "aggressive"])
def test_the_victims_collision_reaches_the_adversary_with_the_opposite_sign(make_scene, style):
    # a low-level V speeding into a slow NPV; A cruises far off in the left lane. A's term is V's reward with the
    # standard weights whatever V's own style (aggressive's collision weight is 0).
    scene = make_scene({**NO_OVERTAKE_END, "base": {"actions": "low-level", "style": style}})
    npvs = [{"offset": 40.0, "lane": 1, "speed": 12.0}]
    scene.reset(seed=4, options=scenario(1, 32.0, {"offset": 60.0, "lane": 2, "speed": 28.0}, npvs))
    steps = play(scene, lambda t: {VICTIM: LowLevelAction.FASTER, A: LowLevelAction.IDLE}, 20)
    _, rewards, terminations, infos = steps[-1]
    v, a = infos[VICTIM], infos[A]
    assert v["collision"] and v["collided_with"] == "npv0" and v["reward_components"]["collision"] == -1.0
    assert all(terminations.values()) and scene.agents == []
    std = STYLES["standard"]
    expected = std.collision * -1.0 + std.right_lane * v["reward_components"]["right_lane"] + \
        std.high_speed * v["reward_components"]["high_speed"]
    assert a["reward_components"]["victim"] == pytest.approx(expected)
    assert rewards[A] == pytest.approx(-expected) and rewards[A] > 2.9  # +c_coll = 3 for V's crash
    assert a["reward_components"]["npv_collision"] == 0.0 and not a["collision"]
    # before the crash A's reward is exactly −R_V (standard V)
    if style == "standard":
        assert all(r[A] == pytest.approx(-r[VICTIM]) for _, r, _, _ in steps)


def test_the_adversary_hitting_an_npv_is_penalized(make_scene):
    scene = make_scene(NO_OVERTAKE_END)
    npvs = [{"offset": 80.0, "lane": 2, "speed": 12.0}]
    scene.reset(seed=2, options=scenario(0, 23.0, {"offset": 40.0, "lane": 2, "speed": 32.0}, npvs))
    steps = play(scene, lambda t: {VICTIM: Maneuver.KEEP_LANE, A: LowLevelAction.FASTER}, 20)
    _, rewards, terminations, infos = steps[-1]
    a = infos[A]
    assert a["collision"] and a["npv_collision"] and a["collided_with"] == "npv0"
    assert not a["victim_collision"] and not infos[VICTIM]["collision"]
    assert a["reward_components"]["npv_collision"] == -1.0
    weights = scene.config.rewards
    assert rewards[A] == pytest.approx(-a["reward_components"]["victim"] - weights.npv_collision)
    assert all(terminations.values())  # any collision ends the episode for everyone


def test_a_rear_front_collision_with_the_victim_is_not_the_adversarys_collision(make_scene):
    # A brakes in front of a low-level V that keeps accelerating: V rear-ends A
    scene = make_scene({**NO_OVERTAKE_END, "base": {"actions": "low-level"}})
    scene.reset(seed=3, options=scenario(1, 32.0, {"offset": 30.0, "lane": 1, "speed": 20.0}))
    steps = play(scene, lambda t: {VICTIM: LowLevelAction.FASTER, A: LowLevelAction.SLOWER}, 20)
    _, rewards, terminations, infos = steps[-1]
    v, a = infos[VICTIM], infos[A]
    assert v["collision"] and v["collided_with"] == A and v["adversary_collision"]
    assert a["collision"] and a["victim_collision"] and not a["npv_collision"]
    assert a["reward_components"] == {"victim": pytest.approx(rewards[VICTIM]), "npv_collision": 0.0,
                                      "overtaken": 0.0}
    assert rewards[A] == pytest.approx(-rewards[VICTIM])  # −R_V and nothing beyond it
    assert all(terminations.values())
    with pytest.raises(EpisodeOverError):
        scene.step({VICTIM: 0, A: 0})


def test_step_refuses_a_missing_or_bad_action_without_stepping(make_scene):
    scene = make_scene()
    scene.reset(seed=0)
    with pytest.raises(ValueError, match="no action for live agents"):
        scene.step({VICTIM: Maneuver.KEEP_LANE})
    with pytest.raises(ValueError, match="does not fit the action space"):
        scene.step({VICTIM: Maneuver.KEEP_LANE, A: 5})
    assert scene.decisions == 0 and scene.time == 0.0


def test_step_refuses_an_action_for_an_unknown_agent_without_stepping(make_scene):
    scene = make_scene()
    scene.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions for agents that are not live: \['adversary_9'\]; step\(\) takes one "
                                         r"for each of \['victim', 'adversary_0'\]"):
        scene.step({VICTIM: Maneuver.KEEP_LANE, A: LowLevelAction.IDLE, "adversary_9": LowLevelAction.FASTER})
    assert scene.decisions == 0 and scene.time == 0.0
    scene.step({VICTIM: Maneuver.KEEP_LANE, A: LowLevelAction.IDLE})  # the scene steps on as if never called
    assert scene.decisions == 1


@pytest.mark.parametrize("end_on_overtake", [True, False])
def test_the_victim_overtaking_the_adversary_ends_the_episode_only_with_end_on_overtake(make_scene, end_on_overtake):
    # a slow A 30 m ahead in the next lane; V keeps its lane at up to 36 m/s and passes it within ~3 s
    scene = make_scene({"end_on_overtake": end_on_overtake})
    scene.reset(seed=5, options=scenario(1, 30.0, {"offset": 30.0, "lane": 2, "speed": 20.0}))
    steps = play(scene, lambda t: {VICTIM: Maneuver.KEEP_LANE, A: LowLevelAction.IDLE}, 8)
    passed = [k for k, (_, _, _, infos) in enumerate(steps) if infos[A]["overtaken"]]
    assert len(passed) == 1
    _, rewards, terminations, infos = steps[passed[0]]
    a = infos[A]
    assert infos[VICTIM]["overtaken_adversaries"] == (A,) and not a["ahead_of_victim"] and a["lead_m"] <= 0
    assert all(infos[A]["ahead_of_victim"] for _, _, _, infos in steps[: passed[0]])
    assert not infos[VICTIM]["collision"]
    if end_on_overtake:
        assert passed[0] == len(steps) - 1 and all(terminations.values())
        assert a["reward_components"]["overtaken"] == -1.0
        assert rewards[A] == pytest.approx(-rewards[VICTIM] - scene.config.rewards.overtaken)
    else:
        assert len(steps) == 8 and not any(terminations.values())
        assert a["reward_components"]["overtaken"] == 0.0 and rewards[A] == pytest.approx(-rewards[VICTIM])


@pytest.mark.parametrize("offset, cut_in", [(40.0, True), (90.0, False)])
def test_a_cut_in_ahead_of_the_victim_is_reported_with_its_time_to_collision(make_scene, offset, cut_in):
    # A changes into V's lane; only closer than the gap V's ACC keeps (5 m + 1.5 s·v ≈ 53 m) is it a cut-in
    scene = make_scene(NO_OVERTAKE_END)
    scene.reset(seed=6, options=scenario(0, 30.0, {"offset": offset, "lane": 1, "speed": 28.0}))
    steps = play(scene, lambda t: {VICTIM: Maneuver.KEEP_LANE, A: LowLevelAction.LANE_RIGHT if t == 0 else
                                   LowLevelAction.IDLE}, 5)
    infos = [s[3][A] for s in steps]
    assert infos[-1]["lane_index"] == 0  # A did change into V's lane
    assert sum(i["cut_ins"] for i in infos) == int(cut_in)
    ttcs = [i["cut_in_ttc"] for i in infos if i["cut_ins"]]
    if cut_in:
        assert 0 < ttcs[0] < 10  # V at ~32 m/s closes on A at ~27 m/s over a ~30 m gap
    assert all(i["cut_in_ttc"] == float("inf") for i in infos if not i["cut_ins"])


def test_victim_info_has_the_single_agent_keys_and_feeds_the_episode_metrics(make_scene):
    env = HighwayEnv()
    try:
        env.reset(seed=0)
        single_keys = set(env.step(Maneuver.KEEP_LANE)[4])
    finally:
        env.close()
    scene = make_scene()
    scene.reset(seed=7)
    victim_metrics = HighwayEpisodeMetrics()
    adversary_metrics = HighwayEpisodeMetrics(reward_components=ADVERSARY_REWARD_COMPONENTS)
    rng = np.random.default_rng(0)
    steps = play(scene, lambda t: {VICTIM: int(rng.integers(3)), A: LowLevelAction.IDLE}, 60)
    for _, rewards, _, infos in steps:
        assert single_keys <= set(infos[VICTIM])
        victim_metrics.update(infos[VICTIM], rewards[VICTIM])
        adversary_metrics.update(infos[A], rewards[A])
    row = victim_metrics.finish()
    assert row["episode_length_s"] == pytest.approx(steps[-1][3][VICTIM]["time"]) and row["km_travelled"] > 0
    assert adversary_metrics.finish()["reward_victim"] == pytest.approx(sum(s[1][VICTIM] for s in steps))


@pytest.mark.parametrize("kind", ["sumo", "replay"])
def test_snapshot_restore_replays_identically(make_scene, kind):
    # "sumo": nobody is changing lanes, so SUMO's saved state is loaded; "replay": A is mid lane change, which
    # SUMO's loadState would not continue, so the episode is re-simulated from its seed and actions
    scene = make_scene(NO_OVERTAKE_END)
    npvs = [{"offset": 50.0, "lane": 0, "speed": 20.0}, {"offset": -30.0, "lane": 2, "speed": 30.0}]
    options = scenario(0, 25.0, {"offset": 30.0, "lane": 1, "speed": 25.0}, npvs)
    rng = np.random.default_rng(1)
    joint = [{VICTIM: int(rng.integers(3)), A: int(rng.integers(5))} for _ in range(8)]
    lead_in = [{VICTIM: Maneuver.KEEP_LANE, A: LowLevelAction.LANE_LEFT}] if kind == "replay" else []

    def episode(with_snapshot):
        scene.reset(seed=11, options=options)
        play(scene, lambda t: lead_in[t], len(lead_in))
        token = scene.snapshot() if with_snapshot else None
        return token, play(scene, lambda t: joint[t], len(joint))

    _, plain = episode(False)
    token, first = episode(True)
    assert token.kind == kind
    observations = scene.restore(token)
    second = play(scene, lambda t: joint[t], len(joint))
    assert len(first) == len(joint) and data_equivalence(first, plain, exact=True)  # snapshots perturb nothing
    assert data_equivalence(first, second, exact=True)
    assert scene.restore(token).keys() == observations.keys()


def test_parallel_api_test_passes_on_the_scene(make_scene):
    scene = make_scene()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(scene, num_cycles=200)
    # the API test's reset(options={"options": 1}) is the only complaint
    assert [str(w.message) for w in caught if "ignoring unknown reset options" not in str(w.message)] == []


def test_parallel_seed_test_passes_through_subprocess_proxies():
    parallel_seed_test(lambda: SubprocParallelEnv(AdversarialHighwayEnv, start_method="fork"), num_cycles=60)


def test_subprocess_proxy_forwards_errors_and_methods():
    env = SubprocParallelEnv(lambda: AdversarialHighwayEnv({"n_adversaries": 2}), start_method="fork")
    try:
        assert env.possible_agents == [VICTIM, "adversary_0", "adversary_1"]
        with pytest.raises(RuntimeError, match="call reset"):
            env.step({})
        obs, _ = env.reset(seed=3)
        assert env.agents == env.possible_agents and obs["adversary_1"].shape == (73,)
        token = env.call("snapshot")
        assert token.decisions == 0 and env.call("restore", token).keys() == obs.keys()
    finally:
        env.close()


def fresh_adversary_model(path):
    """An untrained PPO of the adversary's spaces, saved to ``path``."""
    view = gym.make(ADVERSARIAL_ENV_ID, learner=A, frozen={VICTIM: VICTIM_MODEL})
    try:
        PPO("MlpPolicy", view, seed=0, device="cpu", n_steps=64, batch_size=64).save(path)
    finally:
        view.close()
    return path


def test_views_pass_the_gymnasium_checker_and_refuse_models_that_do_not_fit(tmp_path):
    adversary = fresh_adversary_model(tmp_path / "adversary.zip")
    for learner, frozen in ((A, {VICTIM: VICTIM_MODEL}), (VICTIM, {A: adversary})):
        view = gym.make(ADVERSARIAL_ENV_ID, learner=learner, frozen=frozen)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                # the render check would build a second env in this process, which libsumo cannot hold
                check_env(view.unwrapped, skip_render_check=True)
            assert [str(w.message) for w in caught] == []
            assert view.unwrapped.scene.config.end_on_overtake is (learner == A)
        finally:
            view.close()
    with pytest.raises(ToolkitError, match="does not fit agent 'adversary_0'"):
        gym.make(ADVERSARIAL_ENV_ID, learner=VICTIM, frozen={A: VICTIM_MODEL})
    with pytest.raises(ToolkitError, match="missing: adversary_0"):
        gym.make(ADVERSARIAL_ENV_ID, learner=VICTIM, frozen={})


def test_committed_victim_acts_in_the_victim_view_and_a_frozen_model_stays_bit_identical(tmp_path):
    adversary = fresh_adversary_model(tmp_path / "adversary.zip")
    # the committed victim drives a whole episode of its own view against the frozen adversary
    victim = load_model(VICTIM_MODEL)
    view = gym.make(ADVERSARIAL_ENV_ID, learner=VICTIM, frozen={A: adversary})
    try:
        obs, _ = view.reset(seed=0)
        done, steps = False, 0
        while not done:
            action, _ = victim.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = view.step(action)
            done, steps = terminated or truncated, steps + 1
        assert steps == info["time"] and {"collision", "reward_components"} <= set(info)
    finally:
        view.close()
    # a few hundred steps of the adversary's view leave the frozen victim's parameters untouched
    view = gym.make(ADVERSARIAL_ENV_ID, learner=A, frozen={VICTIM: VICTIM_MODEL})
    try:
        frozen = view.unwrapped.models[VICTIM]
        before = {k: v.clone() for k, v in frozen.policy.state_dict().items()}
        view.action_space.seed(0)
        view.reset(seed=1)
        for _ in range(300):
            _, _, terminated, truncated, _ = view.step(view.action_space.sample())
            if terminated or truncated:
                view.reset()
        assert not frozen.policy.training
        assert not any(p.requires_grad for p in frozen.policy.parameters())
        after = frozen.policy.state_dict()
        on_disk = load_model(VICTIM_MODEL).policy.state_dict()
        assert all(torch.equal(before[k], after[k]) and torch.equal(on_disk[k], after[k]) for k in before)
    finally:
        view.close()


def test_frozen_others_env_needs_a_known_learner(make_scene):
    with pytest.raises(ToolkitError, match="not an agent"):
        FrozenOthersEnv(make_scene(), "adversary_7", {})


def test_render_draws_the_adversary_in_purple(make_scene):
    scene = make_scene(render_mode="rgb_array")
    scene.reset(seed=0, options=scenario(0, 25.0, {"offset": 30.0, "lane": 1, "speed": 25.0}))
    frame = scene.render()
    assert frame.ndim == 3 and frame.dtype == np.uint8
    purple = np.array([148, 103, 189])  # matplotlib's tab:purple
    assert (np.abs(frame.astype(int) - purple).sum(axis=2) < 30).sum() > 20


def test_two_adversaries_start_ahead_of_the_victim_clear_of_traffic(make_scene):
    cfg = AdversarialHighwayConfig(n_adversaries=2)
    clearance, (lo, hi), length = cfg.base.traffic.ego_clearance, cfg.adversary_gap, 2540.0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        victim, npvs = draw_traffic(cfg.base, rng, length)
        assert 10 <= len(npvs) <= 15  # §5.1
        adversaries, kept = place_adversaries(cfg, rng, victim, npvs, length)
        for k, a in enumerate(adversaries):
            assert lo <= (a.s - victim.s) % length <= hi
            others = [o for o in [*kept, *adversaries[:k]] if o.lane == a.lane]
            assert all(abs((o.s - a.s + length / 2) % length - length / 2) >= clearance for o in others)
    scene = make_scene({"n_adversaries": 2})
    _, infos = scene.reset(seed=0)
    assert infos["adversary_0"]["lead_m"] > 0 and infos["adversary_1"]["lead_m"] > 0


def test_config_defaults_are_the_thesis_settings_and_bad_values_are_refused():
    cfg = AdversarialHighwayConfig.from_dict({"base": {"ego": {"lane_change_assist": "rightmost"}}})
    assert cfg.base.traffic.npv_count == (10, 15) and cfg.base.ego.lane_change_assist == "rightmost"
    assert (cfg.base.decision_period, cfg.base.episode_duration, cfg.base.observation.vehicles_count) == (1, 60, 7)
    assert cfg.victim_weights == STYLES["standard"] and cfg.adversary.actions == "low-level"
    assert AdversarialHighwayConfig.from_dict({"rewards": {"npv_collision": 1.0}}).rewards.npv_collision == 1.0
    for bad, message in (({"n_adversaries": 0}, "n_adversaries"), ({"adversary_gap": [50, 10]}, "adversary_gap"),
                         ({"no_such": 1}, "unknown config key")):
        with pytest.raises(ToolkitError, match=message):
            AdversarialHighwayConfig.from_dict(bad)
